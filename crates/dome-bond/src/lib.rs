//! dome-bond: arriving with its issue.
