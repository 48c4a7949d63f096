//! dome-metrics: arriving with its issue.
