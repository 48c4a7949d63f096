//! # dome-phase: the magma phase law and the core→talus rule
//!
//! The Melnik & Sparks (2005) fit of liquidus and solidus temperature
//! against pressure (Husain et al. 2019, Eq. 6, Table 2):
//!
//! `T(p) = a + b ln p + c (ln p)² + d (ln p)³`
//!
//! **Units.** The paper does not state them. With `p` in MPa and `T` in
//! kelvin the fit gives a solidus of 982 K (709 °C) and a liquidus of
//! 1199 K (926 °C) at 130 MPa, inside the range of the paper's Fig. 3; with
//! `p` in Pa the logarithms are ~14 larger and the cubic terms send the
//! temperatures to tens of thousands of kelvin. So: MPa and kelvin. This
//! crate's API takes and returns SI (Pa, K) and converts inside.
//!
//! **The solidus has a maximum.** `dT/d ln p = b + 2c ln p + 3d ln² p`
//! vanishes at `p ≈ 0.393 MPa` (a maximum, 1264.5 K) and at `p ≈ 2240 MPa`
//! (a minimum). Below 0.393 MPa the fitted solidus *falls* with decreasing
//! pressure, an artefact of the cubic, so a temperature between T(0.1 MPa)
//! and the maximum has two closure pressures. [`MeltingCurve::closure_pressure`]
//! searches a pressure range, splits it at the stationary points, and
//! reports no root or two roots as typed errors instead of picking one.
//!
//! **SHV.** The paper quotes solidus temperatures of 830–940 °C for solidus
//! pressures of 0.1–5 MPa at Soufrière Hills. The fit does not give that
//! pairing: 940 °C (1213 K) is reached at 2.9 MPa and 830 °C at 20 MPa,
//! while 0.1–5 MPa map to 960–912 °C (see the crate tests).
//!
//! **The core→talus rule** (MODEL.md §1): a core particle becomes talus
//! when its maximum principal compressive stress is at or below the solidus
//! (closure) pressure, 0.4 MPa in the paper's runs; the change is one way.
//!
//! ## Example
//! ```
//! use dome_phase::{MeltingCurve, Phase, PhaseRule};
//!
//! let solidus = MeltingCurve::SOLIDUS;
//! let t = solidus.temperature(130e6)?; // K at 130 MPa
//! assert!((t - 982.0).abs() < 1.0);
//! // The pressure at which magma at 1200 K closes, on the monotone branch.
//! let p = solidus.closure_pressure(1200.0, (0.4e6, 200e6))?;
//! assert!((solidus.temperature(p)? - 1200.0).abs() < 1e-9);
//!
//! let rule = PhaseRule::new(0.4e6)?;
//! // A particle squeezed at 1 MPa stays core; one at 0.3 MPa turns to talus.
//! assert_eq!(rule.next(Phase::Core, &[[-1.0e6, 0.0], [0.0, -0.5e6]]), Phase::Core);
//! assert_eq!(rule.next(Phase::Core, &[[-0.3e6, 0.0], [0.0, -0.1e6]]), Phase::Talus);
//! # Ok::<(), dome_phase::PhaseError>(())
//! ```

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the phase law.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PhaseError {
    /// A value is NaN, infinite or out of its range.
    #[error("invalid {field} = {value}: must be {allowed}")]
    InvalidValue {
        /// The field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// No pressure in the range has this temperature.
    #[error("no pressure in [{low} Pa, {high} Pa] has T = {temperature} K (the curve spans [{t_min} K, {t_max} K] there)")]
    NoRoot {
        /// Temperature asked for (K).
        temperature: f64,
        /// Range searched (Pa).
        low: f64,
        /// Range searched (Pa).
        high: f64,
        /// Lowest temperature of the curve on the range (K).
        t_min: f64,
        /// Highest temperature of the curve on the range (K).
        t_max: f64,
    },
    /// Two or more pressures in the range have this temperature.
    #[error("T = {temperature} K is reached at {first} Pa and at {second} Pa: narrow the range to one monotone branch")]
    AmbiguousRoot {
        /// Temperature asked for (K).
        temperature: f64,
        /// The lowest root (Pa).
        first: f64,
        /// The next root (Pa).
        second: f64,
    },
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<f64, PhaseError> {
    if value.is_finite() && ok {
        Ok(value)
    } else {
        Err(PhaseError::InvalidValue {
            field,
            value,
            allowed,
        })
    }
}

/// `T(p) = a + b ln p + c ln² p + d ln³ p`, with `p` in MPa and `T` in K
/// (Eq. 6). Methods take pressure in Pa.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeltingCurve {
    /// Constant term (K).
    pub a: f64,
    /// Coefficient of `ln p` (K).
    pub b: f64,
    /// Coefficient of `ln² p` (K).
    pub c: f64,
    /// Coefficient of `ln³ p` (K).
    pub d: f64,
}

impl MeltingCurve {
    /// The liquidus of Table 2.
    pub const LIQUIDUS: Self = Self {
        a: 1465.5,
        b: -31.4,
        c: -2.8,
        d: -0.41,
    };
    /// The solidus of Table 2.
    pub const SOLIDUS: Self = Self {
        a: 1252.2,
        b: -25.3,
        c: -11.9,
        d: 1.17,
    };

    /// Any other constants (checked finite).
    pub fn new(a: f64, b: f64, c: f64, d: f64) -> Result<Self, PhaseError> {
        for (f, v) in [("a", a), ("b", b), ("c", c), ("d", d)] {
            check(f, v, true, "finite")?;
        }
        Ok(Self { a, b, c, d })
    }

    fn at_log(&self, l: f64) -> f64 {
        self.a + l * (self.b + l * (self.c + l * self.d))
    }

    /// Temperature (K) at pressure `p` (Pa, > 0).
    pub fn temperature(&self, p: f64) -> Result<f64, PhaseError> {
        check("pressure", p, p > 0.0, "finite and > 0 Pa")?;
        Ok(self.at_log((p * 1e-6).ln()))
    }

    /// Pressures (Pa) where `dT/dp = 0`, in increasing order.
    pub fn stationary_pressures(&self) -> Vec<f64> {
        // b + 2c L + 3d L² = 0
        let (qa, qb, qc) = (3.0 * self.d, 2.0 * self.c, self.b);
        let mut logs = Vec::new();
        if qa == 0.0 {
            if qb != 0.0 {
                logs.push(-qc / qb);
            }
        } else {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc >= 0.0 {
                let s = disc.sqrt();
                // The stable form of the quadratic roots.
                let q = -0.5 * (qb + qb.signum() * s);
                if q != 0.0 {
                    logs.push(q / qa);
                    logs.push(qc / q);
                } else {
                    logs.push(0.0);
                }
            }
        }
        let mut p: Vec<f64> = logs.into_iter().map(|l| l.exp() * 1e6).collect();
        p.sort_by(f64::total_cmp);
        p.dedup();
        p
    }

    /// The pressure (Pa) in `range` at which the curve has temperature `t`
    /// (K): the closure pressure of magma at `t` for the solidus. The range
    /// is split at the stationary points, each monotone piece is searched by
    /// bisection in `ln p` to full precision, and the result must be unique.
    pub fn closure_pressure(&self, t: f64, range: (f64, f64)) -> Result<f64, PhaseError> {
        check("temperature", t, t > 0.0, "finite and > 0 K")?;
        let (low, high) = range;
        check("range.low", low, low > 0.0, "finite and > 0 Pa")?;
        check("range.high", high, high > low, "finite and > range.low")?;
        let mut cuts = vec![low.ln()];
        for p in self.stationary_pressures() {
            if p > low && p < high {
                cuts.push(p.ln());
            }
        }
        cuts.push(high.ln());
        let f = |lp: f64| self.at_log(lp - 1e6f64.ln()) - t;
        let mut roots: Vec<f64> = Vec::new();
        let (mut t_min, mut t_max) = (f64::INFINITY, f64::NEG_INFINITY);
        for w in cuts.windows(2) {
            let (mut a, mut b) = (w[0], w[1]);
            let (fa, fb) = (f(a), f(b));
            t_min = t_min.min(fa.min(fb) + t);
            t_max = t_max.max(fa.max(fb) + t);
            if fa == 0.0 {
                roots.push(a);
                continue;
            }
            if fa.signum() == fb.signum() {
                continue;
            }
            let rising = fb > fa;
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                if (f(m) < 0.0) == rising {
                    a = m;
                } else {
                    b = m;
                }
            }
            roots.push(0.5 * (a + b));
        }
        // A root exactly at a cut is found from both sides.
        roots.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * y.abs().max(1.0));
        match roots.as_slice() {
            [] => Err(PhaseError::NoRoot {
                temperature: t,
                low,
                high,
                t_min,
                t_max,
            }),
            [r] => Ok(r.exp()),
            [r, s, ..] => Err(PhaseError::AmbiguousRoot {
                temperature: t,
                first: r.exp(),
                second: s.exp(),
            }),
        }
    }
}

/// A particle's material state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Ductile, bonded magma.
    Core,
    /// Brittle, frictional carapace.
    Talus,
}

/// Principal stresses `(σ₁, σ₂)`, `σ₁ ≥ σ₂`, of a 2D stress tensor (Pa; the
/// sign convention of the input is kept). The tensor is symmetrised first:
/// a particle's contact stress `Σ x ⊗ f / V` is symmetric only in equilibrium.
pub fn principal_stresses(s: &[[f64; 2]; 2]) -> (f64, f64) {
    let mean = 0.5 * (s[0][0] + s[1][1]);
    let half_diff = 0.5 * (s[0][0] - s[1][1]);
    let shear = 0.5 * (s[0][1] + s[1][0]);
    let radius = half_diff.hypot(shear);
    (mean + radius, mean - radius)
}

/// The largest principal compressive stress (Pa, compression positive) of
/// a tension-positive stress tensor (the convention of
/// `dome_contact::Engine::particle_stress`): `−σ₂`.
pub fn max_compressive_stress(s: &[[f64; 2]; 2]) -> f64 {
    -principal_stresses(s).1
}

/// The core→talus rule: core becomes talus when its largest principal
/// compressive stress is at or below the solidus pressure. One way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseRule {
    /// The solidus (closure) pressure (Pa).
    pub solidus_pressure: f64,
}

impl PhaseRule {
    /// The paper's rule, `p_solidus = 0.4 MPa` (Table 3).
    pub const PAPER: Self = Self {
        solidus_pressure: 0.4e6,
    };

    /// A rule with a given solidus pressure (Pa, ≥ 0).
    pub fn new(solidus_pressure: f64) -> Result<Self, PhaseError> {
        check(
            "solidus_pressure",
            solidus_pressure,
            solidus_pressure >= 0.0,
            "finite and >= 0 Pa",
        )?;
        Ok(Self { solidus_pressure })
    }

    /// The rule for magma at temperature `t` (K): the solidus closure
    /// pressure, searched in `range` (Pa).
    pub fn from_temperature(
        curve: &MeltingCurve,
        t: f64,
        range: (f64, f64),
    ) -> Result<Self, PhaseError> {
        Self::new(curve.closure_pressure(t, range)?)
    }

    /// The phase after a step with tension-positive stress `stress` (Pa).
    /// Talus stays talus whatever the stress; a NaN stress changes nothing.
    pub fn next(&self, phase: Phase, stress: &[[f64; 2]; 2]) -> Phase {
        match phase {
            Phase::Talus => Phase::Talus,
            Phase::Core if max_compressive_stress(stress) <= self.solidus_pressure => Phase::Talus,
            Phase::Core => Phase::Core,
        }
    }
}

/// A running exponential mean of each particle's pressure (Pa) over the
/// rule's checks, `m ← m + (p − m)/n`, so that a moment's unloading does not
/// turn magma to rock for good (the rule is one way). A particle's first
/// value starts its mean; particles are appended, never renumbered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PressureMean {
    weight: f64,
    mean: Vec<f64>,
}

impl PressureMean {
    /// A mean over about `checks` checks (≥ 1; 1: no averaging).
    pub fn new(checks: u32) -> Self {
        Self {
            weight: 1.0 / f64::from(checks.max(1)),
            mean: Vec::new(),
        }
    }

    /// Fold in this check's pressures, one per particle.
    pub fn update(&mut self, pressure: &[f64]) {
        for (i, &p) in pressure.iter().enumerate() {
            match self.mean.get_mut(i) {
                Some(m) => *m += self.weight * (p - *m),
                None => self.mean.push(p),
            }
        }
    }

    /// The means (Pa), per particle.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Follow a removal of particles: `keep[i]` false for each removed one;
    /// the others keep their means, in order.
    pub fn retain(&mut self, keep: &[bool]) {
        let mut k = 0;
        self.mean.retain(|_| {
            let kept = keep.get(k).copied().unwrap_or(true);
            k += 1;
            kept
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_mean_starts_at_the_first_value_and_relaxes_by_one_nth() {
        let mut m = PressureMean::new(4);
        m.update(&[8.0]);
        assert_eq!(m.mean(), &[8.0]);
        m.update(&[0.0, 2.0]);
        assert_eq!(m.mean(), &[6.0, 2.0]);
        let mut once = PressureMean::new(1);
        once.update(&[5.0]);
        once.update(&[1.0]);
        assert_eq!(once.mean(), &[1.0]);
    }
    use proptest::prelude::*;

    #[test]
    fn table_2_gives_the_temperatures_worked_out_by_hand() {
        // ln 130 = 4.8675: solidus 982.0 K (709 °C), liquidus 1199.1 K (926 °C).
        let s = MeltingCurve::SOLIDUS.temperature(130e6).unwrap();
        let l = MeltingCurve::LIQUIDUS.temperature(130e6).unwrap();
        assert!((s - 982.0).abs() < 0.1, "{s}");
        assert!((l - 1199.1).abs() < 0.1, "{l}");
        // At 1 MPa the logarithm vanishes: T = a.
        assert_eq!(MeltingCurve::SOLIDUS.temperature(1e6).unwrap(), 1252.2);
        assert!(l > s);
    }

    #[test]
    fn solidus_maximum_is_near_0_39_mpa() {
        let p = MeltingCurve::SOLIDUS.stationary_pressures();
        assert_eq!(p.len(), 2);
        assert!((p[0] / 0.393e6 - 1.0).abs() < 0.01, "{p:?}");
        let c = MeltingCurve::SOLIDUS;
        let t = |x: f64| c.temperature(x).unwrap();
        assert!(t(p[0]) > t(0.9 * p[0]) && t(p[0]) > t(1.1 * p[0]));
    }

    #[test]
    fn shv_solidus_temperatures_map_to_3_to_20_mpa_not_0_1_to_5() {
        let c = MeltingCurve::SOLIDUS;
        let range = (0.4e6, 200e6);
        let p940 = c.closure_pressure(940.0 + 273.15, range).unwrap();
        let p830 = c.closure_pressure(830.0 + 273.15, range).unwrap();
        assert!((2.5e6..3.5e6).contains(&p940), "{p940}");
        assert!((18e6..22e6).contains(&p830), "{p830}");
        let t01 = c.temperature(0.1e6).unwrap() - 273.15;
        let t5 = c.temperature(5e6).unwrap() - 273.15;
        assert!(
            (t01 - 960.0).abs() < 1.0 && (t5 - 912.0).abs() < 1.0,
            "{t01} {t5}"
        );
    }

    #[test]
    fn two_branches_give_an_ambiguity_error_and_none_a_no_root_error() {
        let c = MeltingCurve::SOLIDUS;
        // 1250 K: once below the 0.39 MPa maximum, once above it.
        let err = c.closure_pressure(1250.0, (0.01e6, 100e6)).unwrap_err();
        assert!(matches!(err, PhaseError::AmbiguousRoot { .. }), "{err}");
        // Hotter than the maximum: no root.
        let err = c.closure_pressure(1300.0, (0.01e6, 100e6)).unwrap_err();
        assert!(matches!(err, PhaseError::NoRoot { .. }), "{err}");
        // Bad input.
        assert!(matches!(
            c.closure_pressure(f64::NAN, (1.0, 2.0)),
            Err(PhaseError::InvalidValue { .. })
        ));
        assert!(matches!(
            c.closure_pressure(1000.0, (2.0, 1.0)),
            Err(PhaseError::InvalidValue { .. })
        ));
        assert!(matches!(
            c.temperature(-1.0),
            Err(PhaseError::InvalidValue {
                field: "pressure",
                ..
            })
        ));
    }

    #[test]
    fn principal_stresses_of_known_tensors() {
        assert_eq!(principal_stresses(&[[3.0, 0.0], [0.0, -1.0]]), (3.0, -1.0));
        // Pure shear τ: ±τ.
        let (a, b) = principal_stresses(&[[0.0, 2.0], [2.0, 0.0]]);
        assert!((a - 2.0).abs() < 1e-15 && (b + 2.0).abs() < 1e-15);
        assert_eq!(max_compressive_stress(&[[-5.0, 0.0], [0.0, -2.0]]), 5.0);
    }

    fn rotate(s: [[f64; 2]; 2], th: f64) -> [[f64; 2]; 2] {
        let (c, n) = (th.cos(), th.sin());
        let r = [[c, -n], [n, c]];
        let mut out = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                for k in 0..2 {
                    for l in 0..2 {
                        out[i][j] += r[i][k] * s[k][l] * r[j][l];
                    }
                }
            }
        }
        out
    }

    proptest! {
        #[test]
        fn inverse_of_forward_is_identity_on_the_monotone_branch(lp in (0.4f64).ln()..(2000f64).ln()) {
            let c = MeltingCurve::SOLIDUS;
            let p = lp.exp() * 1e6;
            let t = c.temperature(p).unwrap();
            let back = c.closure_pressure(t, (0.4e6, 2000e6)).unwrap();
            prop_assert!((back / p - 1.0).abs() < 1e-9, "{} vs {}", back, p);
        }

        #[test]
        fn principal_stresses_do_not_depend_on_the_axes(
            sxx in -1e7..1e7f64, syy in -1e7..1e7f64, sxy in -1e7..1e7f64, th in 0.0..6.3f64
        ) {
            let s = [[sxx, sxy], [sxy, syy]];
            let (a, b) = principal_stresses(&s);
            let (c, d) = principal_stresses(&rotate(s, th));
            prop_assert!((a - c).abs() < 1e-6 && (b - d).abs() < 1e-6);
            prop_assert!(a >= b);
            // Trace is kept.
            prop_assert!((a + b - sxx - syy).abs() < 1e-6);
        }

        #[test]
        fn no_sequence_of_stresses_turns_talus_back_into_core(
            stresses in prop::collection::vec((-1e7..1e7f64, -1e7..1e7f64, -1e7..1e7f64), 1..50)
        ) {
            let rule = PhaseRule::PAPER;
            let mut phase = Phase::Core;
            let mut was_talus = false;
            for (a, b, c) in stresses {
                phase = rule.next(phase, &[[a, c], [c, b]]);
                if was_talus {
                    prop_assert_eq!(phase, Phase::Talus);
                }
                was_talus |= phase == Phase::Talus;
            }
        }
    }
}
