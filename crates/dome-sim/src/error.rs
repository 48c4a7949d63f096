//! Errors of the facade.

use dome_bond::BondError;
use dome_contact::{ContactError, StepError};

/// An invalid scene.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// The TOML does not parse, or has an unknown or missing field.
    #[error("scene does not parse: {0}")]
    Parse(String),
    /// A value is out of its allowed range.
    #[error("{field} = {value} is invalid: allowed {allowed}")]
    InvalidValue {
        /// The field, as a path in the scene.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A choice that the rest of the scene rules out.
    #[error("{field} = {value:?} is invalid: {reason}")]
    Conflict {
        /// The field, as a path in the scene.
        field: &'static str,
        /// The choice given.
        value: &'static str,
        /// What rules it out.
        reason: &'static str,
    },
    /// The flow history is invalid.
    #[error("feeding: {0}")]
    Feeding(String),
    /// No built-in scene has this name.
    #[error("no built-in scene is called {0:?}")]
    UnknownScene(String),
    /// A `path = value` setting ([`crate::Scene::set`]) has an empty path
    /// or goes through a value (`particles.radius.x`). Unknown fields are
    /// [`SceneError::Parse`], as in a scene file.
    #[error("setting {path} = {value:?}: {reason}")]
    BadSetting {
        /// The dotted path, e.g. `particles.radius`.
        path: String,
        /// The value as given.
        value: String,
        /// Why it was refused.
        reason: String,
    },
}

/// Why a simulation could not be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The engine refused a value.
    #[error(transparent)]
    Contact(#[from] ContactError),
    /// A bond value or step is invalid.
    #[error(transparent)]
    Bond(#[from] BondError),
    /// A step failed (refused, or blew up).
    #[error(transparent)]
    Step(#[from] StepError),
    /// The dome could not be measured.
    #[error("metrics: {0}")]
    Metrics(String),
    /// A checkpoint could not be written or read; nothing was loaded.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// The phase rule is invalid.
    #[error("phase rule: {0}")]
    Phase(String),
    /// The quasi-static guard stopped the run: the dome's inertial number
    /// passed `run.quasi_static.stop` (too much mass scaling or time
    /// compression for this scene).
    #[error(
        "not quasi-static at t = {time} s: inertial number {inertial_number:.3e} > run.quasi_static.stop = {bound:.3e} (mass scaling {mass_scaling}, time compression {time_compression})"
    )]
    NotQuasiStatic {
        /// Eruption time (s).
        time: f64,
        /// The dome's inertial number.
        inertial_number: f64,
        /// The bound it passed.
        bound: f64,
        /// The scene's mass scaling.
        mass_scaling: f64,
        /// The scene's time compression.
        time_compression: f64,
    },
}
