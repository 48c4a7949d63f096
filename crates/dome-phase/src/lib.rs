//! dome-phase: arriving with its issue.
