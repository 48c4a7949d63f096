//! dome-conduit: arriving with its issue.
