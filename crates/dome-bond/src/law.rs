//! The parallel-bond law: cross-section, stiffness, strengths, and how the
//! Bingham core's plastic viscosity enters it.

use serde::{Deserialize, Serialize};

use crate::error::{positive, BondError};

/// The cross-section of a 2D parallel bond between disks of radii `R₁, R₂`
/// and out-of-plane thickness `t` (Potyondy & Cundall 2004, §2.2; PFC2D
/// manual, parallel bond in 2D with unit thickness replaced by `t`).
///
/// The bond is a rectangle of width `2R̄` (in the plane, across the line of
/// centres) and depth `t`:
/// - radius `R̄ = λ min(R₁, R₂)`;
/// - area `A = 2 R̄ t`;
/// - second moment of area about the out-of-plane axis `I = (2/3) R̄³ t`
///   (`t (2R̄)³ / 12`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondSection {
    /// Bond radius `R̄` (m).
    pub radius: f64,
    /// Cross-section area `A` (m²).
    pub area: f64,
    /// Second moment of area `I` (m⁴).
    pub inertia: f64,
}

impl BondSection {
    /// The section for radius multiplier `λ`, disk radii `r1`, `r2` (m) and
    /// thickness `t` (m).
    pub fn new(lambda: f64, r1: f64, r2: f64, thickness: f64) -> Self {
        let radius = lambda * r1.min(r2);
        Self {
            radius,
            area: 2.0 * radius * thickness,
            inertia: 2.0 / 3.0 * radius * radius * radius * thickness,
        }
    }
}

/// What a bond does when its shear stress reaches the shear strength. In
/// TOML: `"brittle"`, `"paper"`, or `{ rate = { viscosity = 1e9 } }`
/// (externally tagged, so that checkpoints can store it too).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Rheology {
    /// PFC's linear parallel bond: it breaks, like at its tensile strength.
    #[default]
    Brittle,
    /// Bingham core, the paper's reading (Eqs. 2–5, A.22–A.28): the bond
    /// yields. It is regenerated at once at the yield stress, and on each
    /// step its shear stress is the yield stress plus that step's elastic
    /// increment, `τ = τ_max + k̄s |v_s| Δt`. The plastic viscosity is then
    /// `η = k̄s Δt L₀` (Eq. 5 read backwards): it moves with the time step.
    Paper,
    /// Bingham core with a viscous element that does not depend on the
    /// step: the bonds (springs, with the yield stress held by plastic
    /// sliders) carry the yield stress, and every pair of neighbouring core
    /// particles within the reach ([`BondLaw::reach_ratio`]), bonded or
    /// not, has dashpots `c = η A / L₀` on its relative shear velocity `v_s`
    /// at the mid-gap point and on its normal velocity `v_n`: the melt's
    /// viscosity, which does not depend on the crystal network's bonds.
    /// Below the yield stress nothing flows and the dashpots only damp (a
    /// Kelvin–Voigt solid); above it they give the plastic viscosity.
    ///
    /// Why not a dashpot on the yielded bond only: sheared bonded disks
    /// mostly part, meet and roll as clusters rather than slide, so few
    /// bonds are yielded at any time (1–10 % in the rheometer), and a
    /// dashpot on bonds alone lost its effect as bonds broke: the fitted
    /// viscosity fell from 0.3 η to 0.02 η between shear strains 1 and 3.
    Rate {
        /// Plastic viscosity `η` (Pa s).
        viscosity: f64,
    },
}

/// The law of the parallel bonds of one material (PFC2D's linear parallel
/// bond, Potyondy & Cundall 2004, with the Bingham modes of [`Rheology`]).
///
/// Forces are carried in the bond's frame: normal `n` from the first disk to
/// the second, tangent `t = perp(n)`. On each step, with the relative
/// velocity of the first disk's bond point against the second's, normal
/// `v_n` (approach positive) and tangential `v_s`, and the relative rotation
/// rate `ω₁ − ω₂` (Potyondy & Cundall 2004, Eqs. 2–3):
/// - `ΔF̄n = k̄n A v_n Δt` (compression positive);
/// - `ΔF̄s = −k̄s A v_s Δt` (on the first disk);
/// - `ΔM̄ = −k̄n I (ω₁ − ω₂) Δt` (on the first disk);
/// - largest tensile and shear stresses on the section (their Eqs. 5–6):
///   `σ_max = −F̄n/A + |M̄| R̄/I`, `τ_max = |F̄s|/A`;
/// - [`Rheology::Brittle`] (PFC): the bond breaks when `σ_max ≥ σ̄c`
///   (tensile strength) or `τ_max ≥ τ̄c` (shear strength);
/// - the Bingham modes ([`Rheology::Paper`], [`Rheology::Rate`]): the bond
///   yields in shear at `τ̄c` (with the viscous stress on top), in tension
///   at `σ̄c` (`F̄n ≥ −σ̄c A`) and in bending at `|M̄| ≤ σ̄c I / R̄`, and lets
///   go only when the disks have moved apart by more than
///   `reach_ratio × min(R₁, R₂)`. A fluid parcel keeps its cohesion
///   while it flows; a brittle bond that broke in tension under the
///   dilation of shear would leave a granular material, not a fluid.
///
/// The bond acts at the middle of the gap (or overlap) between the disks,
/// at `R₁ − δ/2` from the first centre (`δ` the overlap, negative across a
/// gap), so that the two lever arms add up to the distance of the centres
/// and angular momentum is conserved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondLaw {
    /// Radius multiplier `λ`: `R̄ = λ min(R₁, R₂)` (dimensionless, > 0).
    pub radius_multiplier: f64,
    /// Normal stiffness per unit area `k̄n` (Pa/m).
    pub normal_stiffness: f64,
    /// Shear stiffness per unit area `k̄s` (Pa/m). In [`Rheology::Paper`] it
    /// is Eq. 5's `k^s = η/(Δt L₀)`.
    pub shear_stiffness: f64,
    /// Tensile strength `σ̄c` (Pa).
    pub tensile_strength: f64,
    /// Shear strength `τ̄c` (Pa): the yield stress `τ_max` of the core.
    pub shear_strength: f64,
    /// What shear failure does.
    pub rheology: Rheology,
    /// The length `L₀` (m) that turns a relative shear velocity into a
    /// strain rate, `γ̇ = v_s / L₀`. The paper: twice the particle diameter.
    pub viscous_length: f64,
    /// In the Bingham modes, the reach of a core parcel: the surface gap,
    /// over the smaller radius, past which a bond lets go, and within which
    /// the rate mode's viscous element acts between neighbours
    /// (dimensionless, ≥ 0; at least the re-forming gap, or bonds would form
    /// and break at once). Unused by [`Rheology::Brittle`].
    pub reach_ratio: f64,
}

impl BondLaw {
    /// The paper's core bond (Eq. 5): shear stiffness `k̄s = η/(Δt L₀)` for
    /// the plastic viscosity `eta` (Pa s) at the step `time_step` (s), and
    /// `L₀` = `viscous_length` (m). Normal stiffness `k̄n = k̄s`, tensile
    /// strength equal to the shear strength `tau_max` (Pa), break gap 10 %
    /// of the radius; the paper gives none of these, and they keep the bond
    /// isotropic.
    pub fn paper(
        tau_max: f64,
        eta: f64,
        time_step: f64,
        viscous_length: f64,
    ) -> Result<Self, BondError> {
        positive("bond.viscosity", eta)?;
        positive("bond.time_step", time_step)?;
        positive("bond.viscous_length", viscous_length)?;
        let ks = eta / (time_step * viscous_length);
        let law = Self {
            radius_multiplier: 1.0,
            normal_stiffness: ks,
            shear_stiffness: ks,
            tensile_strength: tau_max,
            shear_strength: tau_max,
            rheology: Rheology::Paper,
            viscous_length,
            reach_ratio: 0.1,
        };
        law.validate()?;
        Ok(law)
    }

    /// The plastic viscosity (Pa s) this law gives at the step `dt` (s):
    /// `η` of [`Rheology::Rate`], `k̄s Δt L₀` for [`Rheology::Paper`], 0 for
    /// a brittle bond.
    pub fn plastic_viscosity(&self, dt: f64) -> f64 {
        match self.rheology {
            Rheology::Brittle => 0.0,
            Rheology::Paper => self.shear_stiffness * dt * self.viscous_length,
            Rheology::Rate { viscosity } => viscosity,
        }
    }

    /// Check every field.
    pub fn validate(&self) -> Result<(), BondError> {
        positive("bond.radius_multiplier", self.radius_multiplier)?;
        positive("bond.normal_stiffness", self.normal_stiffness)?;
        positive("bond.shear_stiffness", self.shear_stiffness)?;
        positive("bond.tensile_strength", self.tensile_strength)?;
        positive("bond.shear_strength", self.shear_strength)?;
        positive("bond.viscous_length", self.viscous_length)?;
        let g = self.reach_ratio;
        if !(g.is_finite() && g >= 0.0) {
            return Err(BondError::InvalidValue {
                field: "bond.reach_ratio",
                value: g,
                allowed: "finite and >= 0",
            });
        }
        if let Rheology::Rate { viscosity } = self.rheology {
            positive("bond.rheology.viscosity", viscosity)?;
        }
        Ok(())
    }

    /// The viscous coefficient `c = η A / L₀` (N s/m) of the rate mode's
    /// dashpot on a section of area `area`; 0 in the other modes.
    pub(crate) fn dashpot(&self, area: f64) -> f64 {
        match self.rheology {
            Rheology::Rate { viscosity } => viscosity * area / self.viscous_length,
            _ => 0.0,
        }
    }
}

/// Strengths given to the bonds a particle forms, as stresses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondStrength {
    /// Tensile strength `σ̄c` (Pa).
    pub tensile: f64,
    /// Shear strength (yield stress) `τ̄c` (Pa).
    pub shear: f64,
}

impl BondStrength {
    /// Check both strengths.
    pub fn validate(&self) -> Result<(), BondError> {
        positive("bond_strength.tensile", self.tensile)?;
        positive("bond_strength.shear", self.shear)?;
        Ok(())
    }

    /// The weaker of two, per strength: a bond between two magmas is as
    /// strong as the weaker one.
    pub fn weaker(self, other: Self) -> Self {
        Self {
            tensile: self.tensile.min(other.tensile),
            shear: self.shear.min(other.shear),
        }
    }
}

/// When broken bonds between core particles form again.
///
/// The rule: every `interval` steps, each pair of bondable particles in the
/// engine's neighbour list that has no bond and whose surface gap is at most
/// `max_gap_ratio × min(R₁, R₂)` gets a new bond. It starts stress-free at
/// the current geometry, with the weaker of the two particles' strengths at
/// that moment. A bond that broke can thus re-form at the first check after
/// it broke, if the disks are still that close: the delay is at most
/// `interval` steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reforming {
    /// Steps between checks (≥ 1); 0 turns re-forming off.
    pub interval: u64,
    /// Largest surface gap at which a bond forms, over the smaller radius
    /// (dimensionless, ≥ 0; 0 means touching).
    pub max_gap_ratio: f64,
}

impl Default for Reforming {
    /// Checked every 10 steps; bonds form between touching disks and across
    /// gaps up to 5 % of the smaller radius.
    fn default() -> Self {
        Self {
            interval: 10,
            max_gap_ratio: 0.05,
        }
    }
}

impl Reforming {
    /// No re-forming: bonds only break.
    pub const NEVER: Self = Self {
        interval: 0,
        max_gap_ratio: 0.0,
    };

    /// Check the gap ratio.
    pub fn validate(&self) -> Result<(), BondError> {
        let g = self.max_gap_ratio;
        if !(g.is_finite() && g >= 0.0) {
            return Err(BondError::InvalidValue {
                field: "reforming.max_gap_ratio",
                value: g,
                allowed: "finite and >= 0",
            });
        }
        Ok(())
    }
}
