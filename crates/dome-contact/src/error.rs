//! Errors of the contact engine: invalid input refused up front, and numerical
//! blow-up detected while running.

use thiserror::Error;

/// An invalid value given to the engine: a particle, a wall, a contact law or a
/// setting. Each variant names the field, the value and what is allowed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ContactError {
    /// A numeric field is NaN, infinite, or outside its allowed range.
    #[error("invalid {field} = {value}: must be {allowed}")]
    InvalidValue {
        /// Which field, e.g. `particle.radius` or `law.normal_stiffness`.
        field: &'static str,
        /// The value that was given.
        value: f64,
        /// The allowed range, in words, e.g. `finite and > 0`.
        allowed: &'static str,
    },
    /// A particle or wall names a material the contact model does not have.
    #[error("{field} = {index} names no material: the contact model has {count} materials")]
    UnknownMaterial {
        /// Which field carried the index.
        field: &'static str,
        /// The index given.
        index: usize,
        /// How many materials the model defines.
        count: usize,
    },
    /// A particle index outside the store.
    #[error("particle index {index} is out of range: the store holds {count} particles")]
    NoSuchParticle {
        /// The index given.
        index: usize,
        /// How many particles the store holds.
        count: usize,
    },
    /// The requested time step is above the stable limit estimated for the
    /// current particles and contacts.
    #[error(
        "time step {requested} s is above the stable limit {critical} s \
         (fraction {fraction} of critical; at most {max_fraction} is allowed)"
    )]
    UnstableTimeStep {
        /// The step asked for (s).
        requested: f64,
        /// The estimated critical step (s).
        critical: f64,
        /// `requested / critical`.
        fraction: f64,
        /// The largest fraction accepted.
        max_fraction: f64,
    },
    /// A wall polyline with fewer than two vertices, or a zero-length segment.
    #[error("wall {wall}: {reason}")]
    InvalidWall {
        /// Index of the wall in the order walls were added.
        wall: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// The quantity that revealed a numerical blow-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlowUpQuantity {
    /// A position became NaN or infinite.
    Position,
    /// A velocity or angular velocity became NaN or infinite, or a disk
    /// moved more than the overlap bound (a fraction of the smallest radius)
    /// in one step (the value is then its speed, m/s).
    Velocity,
    /// Two bodies overlap by more than the allowed fraction of the smaller radius.
    Overlap,
    /// The total kinetic energy kept growing geometrically over consecutive checks.
    KineticEnergy,
}

impl std::fmt::Display for BlowUpQuantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Overlap => "overlap / radius",
            Self::KineticEnergy => "kinetic-energy growth factor",
        };
        f.write_str(s)
    }
}

/// A run stopped because its numbers stopped being physical. Nothing after
/// the step that detected it should be trusted or written out.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error(
    "numerical blow-up at t = {time} s (step {step}): {quantity} = {value} on particle id {particle} at {position} m"
)]
pub struct BlowUp {
    /// Stable id of the offending particle (for kinetic energy: the fastest one).
    pub particle: u64,
    /// Where that particle was when the blow-up was detected (m; NaN when
    /// its position is what went non-finite, or there is no particle): it
    /// tells a run's weak spot (a conduit's bottom, a wall) at a glance.
    pub position: glam::DVec2,
    /// What went wrong.
    pub quantity: BlowUpQuantity,
    /// The value that crossed the bound (NaN for non-finite values).
    pub value: f64,
    /// Simulated time when it was detected (s).
    pub time: f64,
    /// Step count when it was detected.
    pub step: u64,
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, ContactError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ContactError::InvalidValue {
            field,
            value,
            allowed: "finite and > 0",
        })
    }
}

/// Check that `value` is finite and not negative.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<f64, ContactError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ContactError::InvalidValue {
            field,
            value,
            allowed: "finite and >= 0",
        })
    }
}

/// Check that `value` is finite.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<f64, ContactError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ContactError::InvalidValue {
            field,
            value,
            allowed: "finite",
        })
    }
}
