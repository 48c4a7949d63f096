//! # dome-conduit: conduit geometry, flow-rate histories, feeding plans
//!
//! How magma reaches the dome (Husain et al. 2019, MODEL.md §7):
//! - the 2D model's conduit has width `L`; the real one is a cylinder of
//!   radius `r`. Every 2D disk is a cylinder of the characteristic width
//!   `w_c = π r² / L` (Eq. A.12; 23.56 m for L = 30 m, r = 15 m), so 2D
//!   areas times `w_c` are 3D volumes;
//! - a 3D flow rate `Q(t)` (m³/s) rises at `v = Q / (π r²)` (Eq. 1), the same
//!   velocity in 2D;
//! - [`FlowHistory`]: constant, piecewise linear, linear in time (the SHV
//!   October 1996 decline `Q = 1.7341 − 0.0274 t_d`, Eq. 25), or the power
//!   law `V = S t^α`, `Q = S α t^(α−1)` (Eq. 19), each with its exact erupted
//!   volume `V(t)` and the inverse `t(V)`;
//! - [`FeedingPlan`]: which particles must have entered by time `t` so that
//!   their volume follows `φ V(t)` (`φ` the packing fraction), within one
//!   particle's volume at every time.
//!
//! **Eq. 25 and the quoted volumes.** Integrated over 23 days, Eq. 25 gives
//! 2.82 × 10⁶ m³; the paper quotes 4.73 × 10⁶ m³ (observed: 6.37 × 10⁶ m³).
//! Eq. 25 gives 4.64 × 10⁶ m³ over the 54 days of the paper's 0.9 MPa run and
//! 4.74 × 10⁶ m³ in all: the line reaches zero at 63.3 days, and past that
//! [`FlowHistory::Linear`] clamps the rate to zero (the erupted volume then
//! stays at its maximum). 4.73 × 10⁶ m³ is reached at 60.2 days.
//!
//! ## Example
//! ```
//! use dome_conduit::{Conduit, FlowHistory, DAY};
//!
//! let conduit = Conduit::PAPER;
//! assert!((conduit.characteristic_width() - 23.56).abs() < 0.01);
//! let shv = FlowHistory::shv_october_1996();
//! let v23 = shv.volume(23.0 * DAY);
//! assert!((v23 / 2.82e6 - 1.0).abs() < 0.01);
//! assert!((shv.time_for_volume(v23)? / DAY - 23.0).abs() < 1e-9);
//! # Ok::<(), dome_conduit::ConduitError>(())
//! ```

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Seconds in a day.
pub const DAY: f64 = 86_400.0;

/// Errors of the conduit crate.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConduitError {
    /// A value is NaN, infinite or out of range.
    #[error("invalid {field} = {value}: must be {allowed}")]
    InvalidValue {
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A flow history that would go negative where that is refused.
    #[error("flow rate goes negative: Q({time} s) = {rate} m³/s")]
    NegativeFlow {
        /// When (s).
        time: f64,
        /// The rate there (m³/s).
        rate: f64,
    },
    /// A piecewise table is malformed.
    #[error("flow table row {row}: {reason}")]
    BadTable {
        /// Row (0-based, data rows).
        row: usize,
        /// What is wrong.
        reason: String,
    },
    /// More volume than the history ever erupts.
    #[error("volume {volume} m³ is never reached: the history erupts at most {max} m³")]
    VolumeNeverReached {
        /// Volume asked for (m³).
        volume: f64,
        /// The most it erupts (m³).
        max: f64,
    },
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<f64, ConduitError> {
    if value.is_finite() && ok {
        Ok(value)
    } else {
        Err(ConduitError::InvalidValue {
            field,
            value,
            allowed,
        })
    }
}

/// Conduit geometry (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conduit {
    /// Width of the 2D conduit `L` (m).
    pub width_2d: f64,
    /// Radius of the equivalent 3D conduit `r` (m).
    pub radius_3d: f64,
    /// Depth of the 2D conduit (m).
    pub depth: f64,
}

impl Conduit {
    /// The paper's conduit: L = 30 m, r = 15 m, 750 m deep.
    pub const PAPER: Self = Self {
        width_2d: 30.0,
        radius_3d: 15.0,
        depth: 750.0,
    };

    /// A checked conduit.
    pub fn new(width_2d: f64, radius_3d: f64, depth: f64) -> Result<Self, ConduitError> {
        check(
            "conduit.width_2d",
            width_2d,
            width_2d > 0.0,
            "finite and > 0 m",
        )?;
        check(
            "conduit.radius_3d",
            radius_3d,
            radius_3d > 0.0,
            "finite and > 0 m",
        )?;
        check("conduit.depth", depth, depth >= 0.0, "finite and >= 0 m")?;
        Ok(Self {
            width_2d,
            radius_3d,
            depth,
        })
    }

    /// `w_c = π r² / L` (m), Eq. A.12.
    pub fn characteristic_width(&self) -> f64 {
        PI * self.radius_3d * self.radius_3d / self.width_2d
    }

    /// Cross-section of the 3D conduit `π r²` (m²).
    pub fn area_3d(&self) -> f64 {
        PI * self.radius_3d * self.radius_3d
    }

    /// Mean ascent velocity `v = Q / (π r²)` (m/s), Eq. 1.
    pub fn ascent_velocity(&self, flow_rate: f64) -> f64 {
        flow_rate / self.area_3d()
    }
}

/// The rows of core disks a piston feeds into a 2D conduit: as many whole
/// disks as fit the width at a spacing that keeps any two radii of
/// `radius × (1 ± spread)` apart, the rows that far apart too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiskRows {
    /// Centre spacing across a row and between rows (m): `2R(1 + spread)`.
    pub spacing: f64,
    /// Whole disks in a row.
    pub disks: usize,
    /// The expected disk area of a row over the conduit area it takes
    /// (width × spacing), dimensionless: the share of the area the piston
    /// sweeps that it delivers as disks. A disk's mean area is
    /// `π R² (1 + spread²/3)` for radii uniform in `R(1 ± spread)`.
    pub fill: f64,
}

impl DiskRows {
    /// Rows across a conduit of width `width` (m) for disks of mean radius
    /// `radius` (m) and relative half-range `spread`.
    ///
    /// ```
    /// use dome_conduit::DiskRows;
    /// // 9 disks of 3.3 m spacing across 30 m; at 3 m, 4 fit where 5
    /// // would need 33 m: 11 % less.
    /// let fine = DiskRows::new(30.0, 1.5, 0.1);
    /// assert_eq!(fine.disks, 9);
    /// assert!((fine.fill - 0.645).abs() < 1e-3);
    /// let coarse = DiskRows::new(30.0, 3.0, 0.1);
    /// assert_eq!(coarse.disks, 4);
    /// assert!((coarse.fill - 0.573).abs() < 1e-3);
    /// ```
    pub fn new(width: f64, radius: f64, spread: f64) -> Self {
        let spacing = 2.0 * radius * (1.0 + spread);
        let disks = ((width - 0.02 * radius) / spacing).floor() as usize;
        let disk = PI * radius * radius * (1.0 + spread * spread / 3.0);
        Self {
            spacing,
            disks,
            fill: disks as f64 * disk / (width * spacing),
        }
    }
}

/// A 3D eruption rate history `Q(t)` (m³/s, t in s from the start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub enum FlowHistory {
    /// `Q = rate`.
    Constant {
        /// m³/s.
        rate: f64,
    },
    /// Linear interpolation between `(t, Q)` points (s, m³/s); `Q` is held
    /// at its last value after the last point, and starts at the first.
    Table {
        /// Times (s), increasing, the first ≥ 0.
        times: Vec<f64>,
        /// Rates (m³/s), ≥ 0.
        rates: Vec<f64>,
    },
    /// `Q = max(0, initial + slope t)`: clamped to zero once it reaches it.
    Linear {
        /// `Q(0)` (m³/s).
        initial: f64,
        /// dQ/dt (m³/s²).
        slope: f64,
    },
    /// `V = S t^α`, `Q = S α t^(α−1)` (Eq. 19), t in seconds.
    PowerLaw {
        /// `S` (m³/s^α).
        s: f64,
        /// `α` (> 0): 1 constant, < 1 waning, > 1 waxing.
        alpha: f64,
    },
}

impl FlowHistory {
    /// Eq. 25: `Q = 1.7341 − 0.0274 t_d` m³/s with `t_d` in days.
    pub fn shv_october_1996() -> Self {
        Self::Linear {
            initial: 1.7341,
            slope: -0.0274 / DAY,
        }
    }

    /// A checked constant history.
    pub fn constant(rate: f64) -> Result<Self, ConduitError> {
        let h = Self::Constant { rate };
        h.validate()?;
        Ok(h)
    }

    /// A checked power law.
    pub fn power_law(s: f64, alpha: f64) -> Result<Self, ConduitError> {
        let h = Self::PowerLaw { s, alpha };
        h.validate()?;
        Ok(h)
    }

    /// A checked piecewise-linear table.
    pub fn table(times: Vec<f64>, rates: Vec<f64>) -> Result<Self, ConduitError> {
        let h = Self::Table { times, rates };
        h.validate()?;
        Ok(h)
    }

    /// A table from CSV text with header `t,q` (s, m³/s) — or `t_days,q`
    /// for times in days.
    pub fn table_from_csv(text: &str) -> Result<Self, ConduitError> {
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let headers = reader
            .headers()
            .map_err(|e| ConduitError::BadTable {
                row: 0,
                reason: e.to_string(),
            })?
            .clone();
        let scale = match headers.get(0).map(str::trim) {
            Some("t") => 1.0,
            Some("t_days") => DAY,
            other => {
                return Err(ConduitError::BadTable {
                    row: 0,
                    reason: format!("first column must be `t` (s) or `t_days`, found {other:?}"),
                })
            }
        };
        let (mut times, mut rates) = (Vec::new(), Vec::new());
        for (row, record) in reader.records().enumerate() {
            let record = record.map_err(|e| ConduitError::BadTable {
                row,
                reason: e.to_string(),
            })?;
            let num = |k: usize| -> Result<f64, ConduitError> {
                record
                    .get(k)
                    .and_then(|x| x.trim().parse::<f64>().ok())
                    .ok_or_else(|| ConduitError::BadTable {
                        row,
                        reason: format!("column {k} is not a number"),
                    })
            };
            times.push(num(0)? * scale);
            rates.push(num(1)?);
        }
        Self::table(times, rates)
    }

    /// Check the parameters. Negative rates are refused, except for
    /// `Linear`, whose documented behaviour is to clamp at zero; a `Linear`
    /// history must start non-negative.
    pub fn validate(&self) -> Result<(), ConduitError> {
        match self {
            Self::Constant { rate } => {
                check("flow.rate", *rate, true, "finite")?;
                if *rate < 0.0 {
                    return Err(ConduitError::NegativeFlow {
                        time: 0.0,
                        rate: *rate,
                    });
                }
            }
            Self::Linear { initial, slope } => {
                check("flow.slope", *slope, true, "finite")?;
                check("flow.initial", *initial, true, "finite")?;
                if *initial < 0.0 {
                    return Err(ConduitError::NegativeFlow {
                        time: 0.0,
                        rate: *initial,
                    });
                }
            }
            Self::PowerLaw { s, alpha } => {
                check("flow.s", *s, *s > 0.0, "finite and > 0")?;
                check("flow.alpha", *alpha, *alpha > 0.0, "finite and > 0")?;
            }
            Self::Table { times, rates } => {
                if times.is_empty() || times.len() != rates.len() {
                    return Err(ConduitError::BadTable {
                        row: 0,
                        reason: format!(
                            "{} times and {} rates: need the same number, at least one",
                            times.len(),
                            rates.len()
                        ),
                    });
                }
                for (row, (&t, &q)) in times.iter().zip(rates).enumerate() {
                    if !t.is_finite() || !q.is_finite() {
                        return Err(ConduitError::BadTable {
                            row,
                            reason: "non-finite value".into(),
                        });
                    }
                    if q < 0.0 {
                        return Err(ConduitError::NegativeFlow { time: t, rate: q });
                    }
                    if row == 0 && t < 0.0 {
                        return Err(ConduitError::BadTable {
                            row,
                            reason: "times start at 0 or later".into(),
                        });
                    }
                    if row > 0 && t <= times[row - 1] {
                        return Err(ConduitError::BadTable {
                            row,
                            reason: "times must increase".into(),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// `Q(t)` (m³/s); 0 before t = 0.
    pub fn rate(&self, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        match self {
            Self::Constant { rate } => *rate,
            Self::Linear { initial, slope } => (initial + slope * t).max(0.0),
            Self::PowerLaw { s, alpha } => {
                if t == 0.0 {
                    if *alpha < 1.0 {
                        f64::INFINITY
                    } else if *alpha == 1.0 {
                        *s
                    } else {
                        0.0
                    }
                } else {
                    s * alpha * t.powf(alpha - 1.0)
                }
            }
            Self::Table { times, rates } => {
                let k = times.partition_point(|&x| x <= t);
                if k == 0 {
                    rates[0]
                } else if k == times.len() {
                    rates[k - 1]
                } else {
                    let f = (t - times[k - 1]) / (times[k] - times[k - 1]);
                    rates[k - 1] + f * (rates[k] - rates[k - 1])
                }
            }
        }
    }

    /// Erupted volume `V(t) = ∫₀ᵗ Q` (m³), exact.
    pub fn volume(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        match self {
            Self::Constant { rate } => rate * t,
            Self::Linear { initial, slope } => {
                let te = self.linear_end().map_or(t, |e| t.min(e));
                initial * te + 0.5 * slope * te * te
            }
            Self::PowerLaw { s, alpha } => s * t.powf(*alpha),
            Self::Table { times, rates } => {
                // Before the first point the first rate holds.
                let mut v = rates[0] * t.min(times[0]);
                for k in 1..times.len() {
                    if t <= times[k - 1] {
                        return v;
                    }
                    let b = t.min(times[k]);
                    let qb = self.rate(b);
                    v += 0.5 * (rates[k - 1] + qb) * (b - times[k - 1]);
                }
                let last = times.len() - 1;
                if t > times[last] {
                    v += rates[last] * (t - times[last]);
                }
                v
            }
        }
    }

    /// When a linear history reaches zero, if it does.
    fn linear_end(&self) -> Option<f64> {
        match self {
            Self::Linear { initial, slope } if *slope < 0.0 => Some(-initial / slope),
            _ => None,
        }
    }

    /// The most this history ever erupts (m³; infinite unless it stops).
    pub fn total_volume(&self) -> f64 {
        match self {
            Self::Linear { .. } => self.linear_end().map_or(f64::INFINITY, |e| self.volume(e)),
            Self::Constant { rate } if *rate == 0.0 => 0.0,
            Self::Table { rates, .. } if rates.last() == Some(&0.0) => {
                let Self::Table { times, .. } = self else {
                    unreachable!()
                };
                self.volume(*times.last().unwrap_or(&0.0))
            }
            _ => f64::INFINITY,
        }
    }

    /// The time (s) at which `volume` (m³) has erupted: the inverse of
    /// [`Self::volume`] (the earliest such time where Q is zero for a while).
    pub fn time_for_volume(&self, volume: f64) -> Result<f64, ConduitError> {
        check("volume", volume, volume >= 0.0, "finite and >= 0 m³")?;
        if volume == 0.0 {
            return Ok(0.0);
        }
        let max = self.total_volume();
        if volume > max {
            return Err(ConduitError::VolumeNeverReached { volume, max });
        }
        Ok(match self {
            Self::Constant { rate } => volume / rate,
            Self::PowerLaw { s, alpha } => (volume / s).powf(1.0 / alpha),
            Self::Linear { initial, slope } => solve_ramp(0.0, *initial, *slope, volume),
            Self::Table { times, rates } => {
                let head = rates[0] * times[0];
                if volume <= head {
                    return Ok(volume / rates[0]);
                }
                let mut v = head;
                for k in 1..times.len() {
                    let dt = times[k] - times[k - 1];
                    let seg = 0.5 * (rates[k - 1] + rates[k]) * dt;
                    if volume <= v + seg {
                        let slope = (rates[k] - rates[k - 1]) / dt;
                        return Ok(solve_ramp(times[k - 1], rates[k - 1], slope, volume - v));
                    }
                    v += seg;
                }
                let last = times.len() - 1;
                times[last] + (volume - v) / rates[last]
            }
        })
    }
}

/// The `τ ≥ 0` with `q τ + s τ²/2 = v`, returned as `t0 + τ` (the smallest root).
fn solve_ramp(t0: f64, q: f64, s: f64, v: f64) -> f64 {
    if s == 0.0 {
        return t0 + v / q;
    }
    // τ = 2v / (q + √(q² + 2 s v)), stable for either sign of s.
    let disc = (q * q + 2.0 * s * v).max(0.0);
    t0 + 2.0 * v / (q + disc.sqrt())
}

/// Particle sizes of a feeding plan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub enum RadiusDistribution {
    /// All the same radius (m).
    Uniform {
        /// m.
        radius: f64,
    },
    /// Radii uniform in `[min, max]` (m), drawn from a seeded generator.
    Range {
        /// m.
        min: f64,
        /// m.
        max: f64,
        /// Seed of the generator (splitmix64).
        seed: u64,
    },
}

/// The next number in `[0, 1)` from a splitmix64 stream (Steele, Lea &
/// Flood 2014): a fixed, documented generator, so that seeded radii repeat
/// on every platform.
pub fn unit_random(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Which particles enter the conduit, and when: particle `k` is due when
/// the cumulative volume of particles `0..=k` reaches `φ V(t)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedingPlan {
    history: FlowHistory,
    packing_fraction: f64,
    thickness: f64,
    radii: RadiusDistribution,
    /// Radii drawn so far, and the cumulative volumes through each.
    #[serde(skip)]
    drawn: Vec<(f64, f64)>,
    #[serde(skip)]
    rng: u64,
}

impl FeedingPlan {
    /// A plan for `history`, disks of thickness `thickness` (m, the
    /// characteristic width `w_c`) with radii from `radii`, packed at
    /// `packing_fraction ∈ (0, 1]`.
    pub fn new(
        history: FlowHistory,
        packing_fraction: f64,
        thickness: f64,
        radii: RadiusDistribution,
    ) -> Result<Self, ConduitError> {
        history.validate()?;
        check(
            "packing_fraction",
            packing_fraction,
            packing_fraction > 0.0 && packing_fraction <= 1.0,
            "in (0, 1]",
        )?;
        check("thickness", thickness, thickness > 0.0, "finite and > 0 m")?;
        let seed = match radii {
            RadiusDistribution::Uniform { radius } => {
                check("radius", radius, radius > 0.0, "finite and > 0 m")?;
                0
            }
            RadiusDistribution::Range { min, max, seed } => {
                check("radius.min", min, min > 0.0, "finite and > 0 m")?;
                check("radius.max", max, max >= min, "finite and >= radius.min")?;
                seed
            }
        };
        Ok(Self {
            history,
            packing_fraction,
            thickness,
            radii,
            drawn: Vec::new(),
            rng: seed,
        })
    }

    /// The flow history.
    pub fn history(&self) -> &FlowHistory {
        &self.history
    }

    fn draw(&mut self) -> f64 {
        match self.radii {
            RadiusDistribution::Uniform { radius } => radius,
            RadiusDistribution::Range { min, max, .. } => {
                min + unit_random(&mut self.rng) * (max - min)
            }
        }
    }

    fn extend_to(&mut self, k: usize) {
        if self.drawn.is_empty() {
            // The cache and the generator are not stored: a deserialised
            // plan draws its radii again from the seed.
            if let RadiusDistribution::Range { seed, .. } = self.radii {
                self.rng = seed;
            }
        }
        while self.drawn.len() <= k {
            let r = self.draw();
            let v = std::f64::consts::PI * r * r * self.thickness;
            let total = self.drawn.last().map_or(0.0, |d| d.1) + v;
            self.drawn.push((r, total));
        }
    }

    /// Radius (m) of particle `k`.
    pub fn radius(&mut self, k: usize) -> f64 {
        self.extend_to(k);
        self.drawn[k].0
    }

    /// Volume of particles `0..n` (m³).
    pub fn particle_volume(&mut self, n: usize) -> f64 {
        if n == 0 {
            return 0.0;
        }
        self.extend_to(n - 1);
        self.drawn[n - 1].1
    }

    /// How many particles must have entered by time `t` (s): the largest
    /// `n` with volume of `0..n` ≤ `φ V(t)`.
    pub fn particles_due(&mut self, t: f64) -> usize {
        let target = self.packing_fraction * self.history.volume(t);
        let mut n = self.drawn.partition_point(|d| d.1 <= target);
        if n == self.drawn.len() {
            loop {
                self.extend_to(n);
                if self.drawn[n].1 > target {
                    break;
                }
                n += 1;
            }
        }
        n
    }

    /// When particle `k` is due (s), or `None` if the history never erupts enough.
    pub fn entry_time(&mut self, k: usize) -> Option<f64> {
        let v = self.particle_volume(k + 1) / self.packing_fraction;
        self.history.time_for_volume(v).ok()
    }
}

#[cfg(test)]
mod plan_serde_tests {
    use super::*;

    #[test]
    fn a_deserialised_plan_draws_the_same_radii() {
        let radii = RadiusDistribution::Range {
            min: 1.0,
            max: 2.0,
            seed: 42,
        };
        let mut plan =
            FeedingPlan::new(FlowHistory::constant(5.0).unwrap(), 0.8, 23.56, radii).unwrap();
        let first: Vec<f64> = (0..8).map(|k| plan.radius(k)).collect();
        let text = serde_json::to_string(&plan).unwrap();
        let mut back: FeedingPlan = serde_json::from_str(&text).unwrap();
        let again: Vec<f64> = (0..8).map(|k| back.radius(k)).collect();
        assert_eq!(first, again);
        assert_eq!(plan.radius(20), back.radius(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Composite Simpson quadrature of the rate, many panels.
    fn quadrature(h: &FlowHistory, t: f64) -> f64 {
        let n = 20_000;
        let dx = t / n as f64;
        let mut s = h.rate(0.0).min(1e300) + h.rate(t);
        for k in 1..n {
            s += if k % 2 == 1 { 4.0 } else { 2.0 } * h.rate(k as f64 * dx);
        }
        s * dx / 3.0
    }

    #[test]
    fn paper_conduit_and_shv_volumes() {
        let c = Conduit::PAPER;
        assert!((c.characteristic_width() - 23.5619).abs() < 1e-3);
        assert!((c.ascent_velocity(c.area_3d() * 2.0) - 2.0).abs() < 1e-12);
        let shv = FlowHistory::shv_october_1996();
        // ∫₀²³ (1.7341 − 0.0274 t) dt days = 1.7341·23 − 0.0137·23² m³/s·days.
        let v23 = (1.7341 * 23.0 - 0.0137 * 23.0 * 23.0) * DAY;
        assert!((shv.volume(23.0 * DAY) / v23 - 1.0).abs() < 1e-12);
        assert!((v23 / 1e6 - 2.820).abs() < 0.01, "{v23}");
        // The paper's 4.73 Mm³ is not 23 days of Eq. 25: 54 days (its
        // 0.9 MPa run) give 4.64 Mm³, the whole line 4.74 Mm³, and 4.73 Mm³
        // is reached at 60.2 days.
        assert!((shv.volume(54.0 * DAY) / 4.64e6 - 1.0).abs() < 0.005);
        assert!((shv.total_volume() / 4.741e6 - 1.0).abs() < 0.001);
        let t = shv.time_for_volume(4.73e6).unwrap() / DAY;
        assert!((t - 60.2).abs() < 0.1, "{t} days");
        // Clamped at zero after 63.3 days.
        assert_eq!(shv.rate(70.0 * DAY), 0.0);
        assert!(matches!(
            shv.time_for_volume(1e9),
            Err(ConduitError::VolumeNeverReached { .. })
        ));
    }

    #[test]
    fn invalid_histories_are_refused() {
        assert!(matches!(
            FlowHistory::constant(-1.0),
            Err(ConduitError::NegativeFlow { .. })
        ));
        assert!(matches!(
            FlowHistory::power_law(0.0, 1.0),
            Err(ConduitError::InvalidValue {
                field: "flow.s",
                ..
            })
        ));
        assert!(matches!(
            FlowHistory::table(vec![0.0, 1.0], vec![1.0, -2.0]),
            Err(ConduitError::NegativeFlow { .. })
        ));
        assert!(matches!(
            FlowHistory::table(vec![0.0, 0.0], vec![1.0, 1.0]),
            Err(ConduitError::BadTable { row: 1, .. })
        ));
        assert!(FlowHistory::table_from_csv("t_days,q\n0,2\nx,1\n").is_err());
        let h = FlowHistory::table_from_csv("t_days,q\n0,2\n10,1\n").unwrap();
        assert!((h.rate(5.0 * DAY) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn feeding_plan_of_the_paper_size() {
        let h = FlowHistory::constant(4.85).unwrap();
        let mut plan = FeedingPlan::new(
            h,
            0.85,
            Conduit::PAPER.characteristic_width(),
            RadiusDistribution::Uniform { radius: 1.5 },
        )
        .unwrap();
        let v_one = std::f64::consts::PI * 1.5 * 1.5 * Conduit::PAPER.characteristic_width();
        let n = plan.particles_due(DAY);
        let expected = (0.85 * 4.85 * DAY / v_one).floor() as usize;
        assert_eq!(n, expected);
        let t = plan.entry_time(n - 1).unwrap();
        assert!(t <= DAY && plan.entry_time(n).unwrap() > DAY);
    }

    fn history() -> impl Strategy<Value = FlowHistory> {
        prop_oneof![
            (0.1..10.0f64).prop_map(|rate| FlowHistory::Constant { rate }),
            (0.5..5.0f64, -1e-4..1e-4f64)
                .prop_map(|(initial, slope)| FlowHistory::Linear { initial, slope }),
            (0.1..5.0f64, 0.5..1.5f64).prop_map(|(s, alpha)| FlowHistory::PowerLaw { s, alpha }),
            prop::collection::vec((1.0..5e4f64, 0.0..8.0f64), 1..6).prop_map(|pts| {
                let mut t = 0.0;
                let (mut times, mut rates) = (Vec::new(), Vec::new());
                for (dt, q) in pts {
                    times.push(t);
                    rates.push(q);
                    t += dt;
                }
                FlowHistory::Table { times, rates }
            }),
        ]
    }

    proptest! {
        #[test]
        fn closed_form_volumes_match_quadrature(h in history(), t in 1.0..2e5f64) {
            prop_assume!(!matches!(h, FlowHistory::PowerLaw { alpha, .. } if alpha < 1.0));
            let exact = h.volume(t);
            let numeric = quadrature(&h, t);
            // Kinks of tables and of the clamped line fall inside panels.
            prop_assert!((exact - numeric).abs() <= 1e-4 * exact.abs().max(1.0), "{exact} vs {numeric}");
        }

        #[test]
        fn time_for_volume_inverts_volume(h in history(), t in 1.0..2e5f64) {
            let v = h.volume(t);
            prop_assume!(v > 0.0 && h.rate(t) > 0.0);
            let back = h.time_for_volume(v).unwrap();
            prop_assert!((h.volume(back) - v).abs() <= 1e-9 * v, "{} vs {}", h.volume(back), v);
        }

        #[test]
        fn plan_volume_stays_within_one_particle_of_the_target(
            h in history(), seed in any::<u64>(), steps in prop::collection::vec(1.0..5e3f64, 1..40)
        ) {
            let radii = RadiusDistribution::Range { min: 1.0, max: 2.0, seed };
            let mut plan = FeedingPlan::new(h.clone(), 0.8, 23.56, radii).unwrap();
            let largest = std::f64::consts::PI * 4.0 * 23.56;
            let mut t = 0.0;
            for dt in steps {
                t += dt;
                let n = plan.particles_due(t);
                let target = 0.8 * h.volume(t);
                let have = plan.particle_volume(n);
                prop_assert!(have <= target + 1e-9 * target);
                prop_assert!(target - have < largest, "{} short of {}", target - have, target);
            }
            // Deterministic: the same seed gives the same radii.
            let mut again = FeedingPlan::new(h, 0.8, 23.56, radii).unwrap();
            prop_assert_eq!(again.radius(3), plan.radius(3));
        }
    }
}
