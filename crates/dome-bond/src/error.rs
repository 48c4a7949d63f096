//! Errors of the bond crate.

/// An invalid bond parameter, or a bond the time step cannot integrate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BondError {
    /// A parameter is out of its allowed range.
    #[error("{field} = {value} is invalid: allowed {allowed}")]
    InvalidValue {
        /// The parameter, as a path (e.g. `bond.shear_strength`).
        field: &'static str,
        /// The value that was given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A particle index outside the store.
    #[error("particle index {index} is out of range: the bond set knows {count} particles")]
    NoSuchParticle {
        /// The index given.
        index: usize,
        /// How many particles the bond set knows.
        count: usize,
    },
    /// The bond springs are too stiff for the step. In the paper's mode the
    /// shear stiffness is Eq. 5's `k̄s = η/(Δt L₀)`, so the bound is on the
    /// product `η Δt`.
    #[error(
        "bond shear stiffness {shear_stiffness} Pa/m (plastic viscosity {viscosity} Pa s at this step) \
         is unstable at dt = {time_step} s: the bonded pair needs dt < {critical} s, \
         i.e. viscosity x time step < {max_product} Pa s^2"
    )]
    StiffBond {
        /// Bond shear stiffness `k̄s` (Pa/m).
        shear_stiffness: f64,
        /// The plastic viscosity it stands for at `time_step` (Pa s).
        viscosity: f64,
        /// The step asked for (s).
        time_step: f64,
        /// The stable limit for the stiffest bonded pair (s).
        critical: f64,
        /// Largest stable `η Δt` for that pair (Pa s²).
        max_product: f64,
    },
    /// The viscous element of the rate mode is too strong for the step: an
    /// explicit dashpot `c` on a mass `m` needs `Δt < 2m/c`.
    #[error(
        "bond viscosity {viscosity} Pa s is unstable at dt = {time_step} s: the bonded pair \
         needs dt < {critical} s, i.e. viscosity x time step < {max_product} Pa s^2 \
         (scale the density up or the viscosity down)"
    )]
    ViscousBond {
        /// Plastic viscosity `η` (Pa s).
        viscosity: f64,
        /// The step asked for (s).
        time_step: f64,
        /// The stable limit for the most viscous bonded pair (s).
        critical: f64,
        /// Largest stable `η Δt` for that pair (Pa s²).
        max_product: f64,
    },
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, BondError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(BondError::InvalidValue {
            field,
            value,
            allowed: "finite and > 0",
        })
    }
}
