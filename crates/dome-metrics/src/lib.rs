//! # dome-metrics: what a dome measures, and Blake's (1990) viscoplastic dome
//!
//! Pure functions on numbers, usable on field data as well as on particles
//! (Husain et al. 2019, MODEL.md §8). All SI: m, s, kg/m³, Pa.
//!
//! - [`measure`]: height `H` above the floor, 2D half-widths `R_2D` left,
//!   right and mean about the conduit axis, cross-section area `A`, 3D volume
//!   `A w_c`, and the surface profile `h(x)`, from a cloud of disks;
//! - Blake: the apparent bulk yield strength `τ₀ₐ = 0.323 H² ρ g / R_3D`
//!   (Eq. 16), the dome's height and radius for `V = S t^α`
//!   (Eqs. 20–21, with the paper's rounded 1.4 and 0.65 or the exact
//!   coefficients that Eqs. 16 and 22 imply, [`BlakeCoefficients`]), the
//!   parabolic volume `8πHR²/15` (Eq. 22), the Newtonian-to-plastic
//!   transition time (Eq. 18), the Bingham number (Eq. 17) and the apparent
//!   flow viscosity (Eq. 18 solved for η);
//! - 2D → 3D radius: Eq. 23 (`3.75 √R_2D`, a coefficient in m^½), Eq. 24
//!   (`3.852 R_2D^0.5165`), and the equal-volume mapping of A.16–A.18;
//! - [`fit_power_law`]: `y = a x^b` by least squares in log space, for
//!   `V = S t^α` (Eq. 19), `R ∝ t^b` and `V ∝ R^b` (Fig. 15).
//!
//! ## Example: the SHV dome at 23 days (τ₀ₐ = 0.6 MPa, Table 4's S and α)
//! ```
//! use dome_metrics::{blake_height, BlakeCoefficients, G, DAY};
//!
//! let h = blake_height(6e5, 2500.0, G, 0.7118, 1.0277, 23.0 * DAY, BlakeCoefficients::PAPER)?;
//! assert!((h - 92.5).abs() < 0.5, "{h} m"); // the paper quotes 98 m
//! # Ok::<(), dome_metrics::MetricsError>(())
//! ```

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Standard gravity (m/s²).
pub const G: f64 = 9.81;
/// Seconds in a day.
pub const DAY: f64 = 86_400.0;
/// Blake's coefficient in Eq. 16 (±0.016).
pub const BLAKE_K: f64 = 0.323;

/// Errors of the metrics crate.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MetricsError {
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
    /// Not enough data for a measurement or a fit.
    #[error("{0}")]
    NotEnoughData(&'static str),
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<f64, MetricsError> {
    if value.is_finite() && ok {
        Ok(value)
    } else {
        Err(MetricsError::InvalidValue {
            field,
            value,
            allowed,
        })
    }
}

fn positive(field: &'static str, value: f64) -> Result<f64, MetricsError> {
    check(field, value, value > 0.0, "finite and > 0")
}

/// Coefficients of Eqs. 20–21: `H = c_H (τ/ρg)^(2/5) S^(1/5) t^(α/5)`,
/// `R = c_R S^(2/5) (ρg/τ)^(1/5) t^(2α/5)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlakeCoefficients {
    /// `c_H`.
    pub height: f64,
    /// `c_R`.
    pub radius: f64,
}

impl BlakeCoefficients {
    /// The paper's rounded values, 1.4 and 0.65.
    pub const PAPER: Self = Self {
        height: 1.4,
        radius: 0.65,
    };

    /// The values that make Eqs. 16, 20, 21 and 22 consistent for Blake's
    /// coefficient `k`: `c_H = (15/(8πk²))^(1/5)`, `c_R = k c_H²`
    /// (1.4174 and 0.6489 for k = 0.323).
    pub fn exact(k: f64) -> Self {
        let height = (15.0 / (8.0 * PI * k * k)).powf(0.2);
        Self {
            height,
            radius: k * height * height,
        }
    }
}

/// Apparent bulk yield strength `τ₀ₐ = k H² ρ g / R_3D` (Pa), Eq. 16 with
/// `k` = [`BLAKE_K`].
pub fn apparent_yield_strength(
    height: f64,
    radius_3d: f64,
    density: f64,
    g: f64,
) -> Result<f64, MetricsError> {
    check("height", height, height >= 0.0, "finite and >= 0 m")?;
    positive("radius_3d", radius_3d)?;
    positive("density", density)?;
    positive("g", g)?;
    Ok(BLAKE_K * height * height * density * g / radius_3d)
}

/// The inputs of Eqs. 20–21.
fn check_growth(
    tau0a: f64,
    density: f64,
    g: f64,
    s: f64,
    alpha: f64,
    t: f64,
) -> Result<(), MetricsError> {
    positive("tau0a", tau0a)?;
    positive("density", density)?;
    positive("g", g)?;
    positive("s", s)?;
    positive("alpha", alpha)?;
    check("t", t, t >= 0.0, "finite and >= 0 s")?;
    Ok(())
}

/// Blake dome height (m) at time `t` (s) for `V = S t^α` (Eq. 20).
pub fn blake_height(
    tau0a: f64,
    density: f64,
    g: f64,
    s: f64,
    alpha: f64,
    t: f64,
    c: BlakeCoefficients,
) -> Result<f64, MetricsError> {
    check_growth(tau0a, density, g, s, alpha, t)?;
    Ok(c.height * (tau0a / (density * g)).powf(0.4) * s.powf(0.2) * t.powf(alpha / 5.0))
}

/// Blake dome height (m) for an erupted volume `volume` (m³): Eq. 20 with
/// `S t^α` replaced by the volume, `c_H (τ/ρg)^(2/5) V^(1/5)`.
pub fn blake_height_for_volume(
    tau0a: f64,
    density: f64,
    g: f64,
    volume: f64,
    c: BlakeCoefficients,
) -> Result<f64, MetricsError> {
    positive("tau0a", tau0a)?;
    positive("density", density)?;
    positive("g", g)?;
    check("volume", volume, volume >= 0.0, "finite and >= 0 m³")?;
    Ok(c.height * (tau0a / (density * g)).powf(0.4) * volume.powf(0.2))
}

/// Blake dome radius `R_3D` (m) at time `t` (s) (Eq. 21).
pub fn blake_radius(
    tau0a: f64,
    density: f64,
    g: f64,
    s: f64,
    alpha: f64,
    t: f64,
    c: BlakeCoefficients,
) -> Result<f64, MetricsError> {
    check_growth(tau0a, density, g, s, alpha, t)?;
    Ok(c.radius * s.powf(0.4) * (density * g / tau0a).powf(0.2) * t.powf(2.0 * alpha / 5.0))
}

/// Volume of the parabolic (perfectly plastic) dome `8π H R² / 15` (m³),
/// Eq. 22: exactly the volume of `h = H √(1 − r/R)`.
pub fn dome_volume(height: f64, radius_3d: f64) -> f64 {
    8.0 * PI * height * radius_3d * radius_3d / 15.0
}

/// Newtonian-to-plastic transition time `t'` (s) from
/// `t'^(α−5) = τ⁸ / (g³ ρ³ η⁵ S)` (Eq. 18). Very sensitive to η (∝ η^(5/(5−α))).
pub fn transition_time(
    tau0a: f64,
    density: f64,
    g: f64,
    viscosity: f64,
    s: f64,
    alpha: f64,
) -> Result<f64, MetricsError> {
    positive("tau0a", tau0a)?;
    positive("density", density)?;
    positive("g", g)?;
    positive("viscosity", viscosity)?;
    positive("s", s)?;
    check(
        "alpha",
        alpha,
        alpha > 0.0 && alpha != 5.0,
        "finite, > 0 and not 5",
    )?;
    // In logs: 8 ln τ − 3 ln(gρ) − 5 ln η − ln S, over (α − 5).
    let ln = 8.0 * tau0a.ln() - 3.0 * (g * density).ln() - 5.0 * viscosity.ln() - s.ln();
    Ok((ln / (alpha - 5.0)).exp())
}

/// Apparent flow viscosity η (Pa s): Eq. 18 solved for η at transition time
/// `t'` (s). With the paper's SHV fits (Table 4) and `t'` = 5 days (when the
/// simulated height joins Eq. 20) it gives 1.3 × 10¹¹ Pa s for 0.6 MPa and
/// 2.5 × 10¹¹ Pa s for 0.894 MPa, the paper's 1.36 and 2.6 × 10¹¹.
pub fn apparent_flow_viscosity(
    tau0a: f64,
    density: f64,
    g: f64,
    s: f64,
    alpha: f64,
    transition: f64,
) -> Result<f64, MetricsError> {
    positive("tau0a", tau0a)?;
    positive("density", density)?;
    positive("g", g)?;
    positive("s", s)?;
    positive("alpha", alpha)?;
    positive("transition", transition)?;
    let ln = 8.0 * tau0a.ln() - 3.0 * (g * density).ln() - s.ln() - (alpha - 5.0) * transition.ln();
    Ok((ln / 5.0).exp())
}

/// Bingham number `B = τ₀ₐ / (η γ̇)` (Eq. 17).
pub fn bingham_number(tau0a: f64, viscosity: f64, strain_rate: f64) -> f64 {
    tau0a / (viscosity * strain_rate)
}

/// Eq. 23: `R_3D = 3.75 √R_2D` (m; the coefficient carries m^½).
pub fn radius_3d_eq23(radius_2d: f64) -> f64 {
    3.75 * radius_2d.sqrt()
}

/// Eq. 24, the paper's regression: `R_3D = 3.852 R_2D^0.5165` (m).
pub fn radius_3d_eq24(radius_2d: f64) -> f64 {
    3.852 * radius_2d.powf(0.5165)
}

/// Equal volumes (A.16–A.18): a 2D dome of half-width `R_2D` and height
/// `H`, taken as `R_2D H w_c` of volume, equals `8π H R_3D²/15`:
/// `R_3D = √(15 R_2D w_c / (8π))` — H cancels; Eq. 23 is this with
/// `w_c` = 23.56 m.
pub fn radius_3d_equal_volume(radius_2d: f64, characteristic_width: f64) -> f64 {
    (15.0 * radius_2d * characteristic_width / (8.0 * PI)).sqrt()
}

/// Equal volumes from the measured cross-section instead: `A w_c = 8π H R²/15`.
pub fn radius_3d_from_area(area: f64, height: f64, characteristic_width: f64) -> f64 {
    (15.0 * area * characteristic_width / (8.0 * PI * height)).sqrt()
}

/// A disk of the cloud being measured: centre (m) and radius (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Disk {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Radius (m).
    pub r: f64,
}

/// How to measure a dome.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureSettings {
    /// Floor height (m).
    pub floor: f64,
    /// Conduit axis x (m).
    pub axis: f64,
    /// Width of the profile bins (m); the particle diameter is a good choice.
    pub bin: f64,
    /// Empty bins that end the dome: a particle beyond this many empty bins
    /// from the dome (a talus block that rolled away) is not part of it.
    pub gap_bins: usize,
}

/// What [`measure`] returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DomeMeasure {
    /// Height of the top of the highest disk above the floor (m).
    pub height: f64,
    /// Half-width left of the axis (m).
    pub radius_left: f64,
    /// Half-width right of the axis (m).
    pub radius_right: f64,
    /// Mean of the two (m).
    pub radius_mean: f64,
    /// Cross-section under the profile (m²).
    pub area: f64,
    /// Bin centres (m) and surface height above the floor (m) of the dome.
    pub profile: Vec<(f64, f64)>,
}

impl DomeMeasure {
    /// 3D volume `A w_c` (m³).
    pub fn volume(&self, characteristic_width: f64) -> f64 {
        self.area * characteristic_width
    }

    /// The surface height above the floor (m) at `x`, linear between the
    /// profile's bin centres; `None` outside the dome.
    pub fn surface_at(&self, x: f64) -> Option<f64> {
        let (first, last) = (self.profile.first()?, self.profile.last()?);
        if x < first.0 || x > last.0 {
            return None;
        }
        let n = self.profile.len();
        if n == 1 {
            return Some(first.1);
        }
        let u = (x - first.0) / (last.0 - first.0) * (n - 1) as f64;
        let k = (u.floor() as usize).min(n - 2);
        let f = u - k as f64;
        Some(self.profile[k].1 * (1.0 - f) + self.profile[k + 1].1 * f)
    }
}

/// Measure the dome formed by `disks`.
///
/// The surface is the upper envelope of the disks, `y + √(r² − (x − x_c)²)`,
/// sampled at bin centres. The dome is the run of occupied bins connected to
/// the bin over the axis, allowing gaps of fewer than `gap_bins` empty bins;
/// its half-widths run from the axis to the outer edge of its outermost
/// disks, `H` is the top of its highest disk, `A` the area under the sampled
/// surface.
pub fn measure(disks: &[Disk], settings: &MeasureSettings) -> Result<DomeMeasure, MetricsError> {
    positive("bin", settings.bin)?;
    check("floor", settings.floor, true, "finite")?;
    check("axis", settings.axis, true, "finite")?;
    for d in disks {
        check("disk.x", d.x, true, "finite")?;
        check("disk.y", d.y, true, "finite")?;
        positive("disk.r", d.r)?;
    }
    if disks.is_empty() {
        return Err(MetricsError::NotEnoughData("no disks to measure"));
    }
    let bin_of = |x: f64| ((x - settings.axis) / settings.bin).round() as i64;
    let (lo, hi) = disks.iter().fold((i64::MAX, i64::MIN), |(lo, hi), d| {
        (lo.min(bin_of(d.x - d.r)), hi.max(bin_of(d.x + d.r)))
    });
    let width = (hi - lo + 1) as usize;
    let mut surface = vec![f64::NEG_INFINITY; width];
    for d in disks {
        for b in bin_of(d.x - d.r)..=bin_of(d.x + d.r) {
            let xc = settings.axis + b as f64 * settings.bin;
            let dx = xc - d.x;
            if dx.abs() <= d.r {
                let top = d.y + (d.r * d.r - dx * dx).sqrt() - settings.floor;
                let s = &mut surface[(b - lo) as usize];
                *s = s.max(top);
            }
        }
    }
    let occupied = |b: i64| b >= lo && b <= hi && surface[(b - lo) as usize] > 0.0;
    let walk = |step: i64| -> i64 {
        let (mut b, mut last, mut empty) = (0i64, 0i64, 0usize);
        while b >= lo && b <= hi {
            if occupied(b) {
                last = b;
                empty = 0;
            } else {
                empty += 1;
                if empty >= settings.gap_bins.max(1) {
                    break;
                }
            }
            b += step;
        }
        last
    };
    if !occupied(0) {
        return Err(MetricsError::NotEnoughData("no disk over the conduit axis"));
    }
    let (left_bin, right_bin) = (walk(-1), walk(1));
    let x_min = settings.axis + (left_bin as f64 - 0.5) * settings.bin;
    let x_max = settings.axis + (right_bin as f64 + 0.5) * settings.bin;
    let in_dome: Vec<&Disk> = disks
        .iter()
        .filter(|d| d.x + d.r >= x_min && d.x - d.r <= x_max)
        .collect();
    let left_edge = in_dome
        .iter()
        .map(|d| d.x - d.r)
        .fold(f64::INFINITY, f64::min);
    let right_edge = in_dome
        .iter()
        .map(|d| d.x + d.r)
        .fold(f64::NEG_INFINITY, f64::max);
    let height = in_dome
        .iter()
        .map(|d| d.y + d.r - settings.floor)
        .fold(0.0, f64::max);
    let profile: Vec<(f64, f64)> = (left_bin..=right_bin)
        .map(|b| {
            (
                settings.axis + b as f64 * settings.bin,
                surface[(b - lo) as usize].max(0.0),
            )
        })
        .collect();
    let area = profile.iter().map(|p| p.1).sum::<f64>() * settings.bin;
    let (radius_left, radius_right) = (
        (settings.axis - left_edge).max(0.0),
        (right_edge - settings.axis).max(0.0),
    );
    Ok(DomeMeasure {
        height,
        radius_left,
        radius_right,
        radius_mean: 0.5 * (radius_left + radius_right),
        area,
        profile,
    })
}

/// A fit `y = prefactor · x^exponent`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// The prefactor (`S` for `V = S t^α`).
    pub prefactor: f64,
    /// The exponent (`α`).
    pub exponent: f64,
    /// Coefficient of determination of the log-log line.
    pub r_squared: f64,
    /// Standard error of the exponent.
    pub exponent_std_error: f64,
}

/// Least squares of `ln y = ln a + b ln x` over the points with `x, y > 0`.
pub fn fit_power_law(x: &[f64], y: &[f64]) -> Result<PowerLawFit, MetricsError> {
    if x.len() != y.len() {
        return Err(MetricsError::NotEnoughData("x and y differ in length"));
    }
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite() && **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .collect();
    let n = pts.len() as f64;
    if pts.len() < 3 {
        return Err(MetricsError::NotEnoughData(
            "a power-law fit needs at least 3 positive points",
        ));
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx == 0.0 {
        return Err(MetricsError::NotEnoughData("all x are equal"));
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let ss_res: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    let r_squared = if syy > 0.0 { 1.0 - ss_res / syy } else { 1.0 };
    let exponent_std_error = (ss_res / (n - 2.0) / sxx).sqrt();
    Ok(PowerLawFit {
        prefactor: a.exp(),
        exponent: b,
        r_squared,
        exponent_std_error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const RHO: f64 = 2500.0;

    #[test]
    fn the_surface_is_interpolated_between_bin_centres_and_absent_outside() {
        let m = DomeMeasure {
            height: 4.0,
            radius_left: 1.0,
            radius_right: 5.0,
            radius_mean: 3.0,
            area: 12.0,
            profile: vec![(0.0, 0.0), (2.0, 4.0), (4.0, 2.0)],
        };
        assert_eq!(m.surface_at(1.0), Some(2.0));
        assert_eq!(m.surface_at(3.0), Some(3.0));
        assert_eq!(m.surface_at(4.0), Some(2.0));
        assert_eq!(m.surface_at(-0.5), None);
        assert_eq!(m.surface_at(4.5), None);
    }

    #[test]
    fn exact_coefficients_are_those_of_model_md() {
        let c = BlakeCoefficients::exact(BLAKE_K);
        assert!((c.height - 1.4174).abs() < 1e-4, "{}", c.height);
        assert!((c.radius - 0.6489).abs() < 1e-4, "{}", c.radius);
    }

    #[test]
    fn shv_height_at_23_days() {
        let h = blake_height(
            6e5,
            RHO,
            G,
            0.7118,
            1.0277,
            23.0 * DAY,
            BlakeCoefficients::PAPER,
        )
        .unwrap();
        assert!((h - 92.55).abs() < 0.1, "{h}");
    }

    #[test]
    fn the_papers_98_m_is_eq_20_with_the_volume_of_eq_25() {
        // ∫₀²³ Eq. 25 = (1.7341·23 − 0.0137·23²) m³/s·days.
        let v = (1.7341 * 23.0 - 0.0137 * 23.0 * 23.0) * DAY;
        let h = blake_height_for_volume(6e5, RHO, G, v, BlakeCoefficients::PAPER).unwrap();
        assert!((h - 98.0).abs() < 0.2, "{h}");
    }

    #[test]
    fn apparent_flow_viscosity_reproduces_table_4() {
        let e06 = apparent_flow_viscosity(0.6e6, RHO, G, 0.7118, 1.0277, 5.0 * DAY).unwrap();
        let e09 = apparent_flow_viscosity(0.894e6, RHO, G, 1.4786, 0.9662, 5.0 * DAY).unwrap();
        assert!((e06 / 1.36e11 - 1.0).abs() < 0.1, "{e06:e}");
        assert!((e09 / 2.6e11 - 1.0).abs() < 0.1, "{e09:e}");
        // And Eq. 18 forward gives the transition back.
        let t = transition_time(0.6e6, RHO, G, e06, 0.7118, 1.0277).unwrap();
        assert!((t / (5.0 * DAY) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn equal_volume_mapping_is_eq_23_for_the_paper_width() {
        let wc = PI * 15.0 * 15.0 / 30.0;
        for r2 in [50.0, 300.0, 700.0] {
            let a = radius_3d_equal_volume(r2, wc);
            assert!((a / radius_3d_eq23(r2) - 1.0).abs() < 0.001, "{a}");
        }
        assert!((radius_3d_eq23(700.0) - 99.2).abs() < 0.1);
        assert!((radius_3d_eq24(700.0) / radius_3d_eq23(700.0) - 1.0).abs() < 0.2);
    }

    #[test]
    fn invalid_inputs_are_typed_errors() {
        assert!(matches!(
            apparent_yield_strength(10.0, 0.0, RHO, G),
            Err(MetricsError::InvalidValue {
                field: "radius_3d",
                ..
            })
        ));
        assert!(matches!(
            blake_height(f64::NAN, RHO, G, 1.0, 1.0, 1.0, BlakeCoefficients::PAPER),
            Err(MetricsError::InvalidValue { field: "tau0a", .. })
        ));
        assert!(fit_power_law(&[1.0, 2.0], &[1.0, 2.0]).is_err());
        let s = MeasureSettings {
            floor: 0.0,
            axis: 0.0,
            bin: 3.0,
            gap_bins: 2,
        };
        assert!(matches!(
            measure(&[], &s),
            Err(MetricsError::NotEnoughData(_))
        ));
        assert!(measure(
            &[Disk {
                x: 0.0,
                y: 1.0,
                r: -1.0
            }],
            &s
        )
        .is_err());
    }

    #[test]
    fn parabolic_heap_of_disks_measures_what_it_was_drawn_from() {
        // Disks of radius 1.5 stacked under h(x) = H √(1 − |x|/R), H = 60,
        // R = 400: columns every diameter, disks every diameter up to h.
        let (height, radius, r) = (60.0f64, 400.0f64, 1.5f64);
        let mut disks = Vec::new();
        let mut x = -radius + r;
        while x <= radius - r {
            let h = height * (1.0 - x.abs() / radius).sqrt();
            let mut y = r;
            while y + r <= h {
                disks.push(Disk { x, y, r });
                y += 2.0 * r;
            }
            x += 2.0 * r;
        }
        // Two talus blocks that rolled away.
        disks.push(Disk { x: 460.0, y: r, r });
        disks.push(Disk { x: -480.0, y: r, r });
        let m = measure(
            &disks,
            &MeasureSettings {
                floor: 0.0,
                axis: 0.0,
                bin: 2.0 * r,
                gap_bins: 3,
            },
        )
        .unwrap();
        assert!((m.height - height).abs() <= 2.0 * r, "H = {}", m.height);
        assert!(
            (m.radius_left - radius).abs() <= 2.0 * r,
            "left {}",
            m.radius_left
        );
        assert!(
            (m.radius_right - radius).abs() <= 2.0 * r,
            "right {}",
            m.radius_right
        );
        // Area of the profile: 4HR/3.
        assert!(
            (m.area / (4.0 * height * radius / 3.0) - 1.0).abs() < 0.05,
            "A = {}",
            m.area
        );
    }

    proptest! {
        #[test]
        fn eqs_16_20_21_22_are_consistent(tau in 1e4..1e7f64, s in 0.1..10.0f64, alpha in 0.5..1.5f64, days in 0.5..60.0f64) {
            let t = days * DAY;
            let exact = BlakeCoefficients::exact(BLAKE_K);
            let h = blake_height(tau, RHO, G, s, alpha, t, exact).unwrap();
            let r = blake_radius(tau, RHO, G, s, alpha, t, exact).unwrap();
            // Exact coefficients: Eq. 16 returns τ, Eq. 22 returns S t^α.
            prop_assert!((apparent_yield_strength(h, r, RHO, G).unwrap() / tau - 1.0).abs() < 1e-9);
            prop_assert!((dome_volume(h, r) / (s * t.powf(alpha)) - 1.0).abs() < 1e-9);
            // Rounded coefficients: within their rounding (1.4/1.4174, 0.65/0.6489).
            let hp = blake_height(tau, RHO, G, s, alpha, t, BlakeCoefficients::PAPER).unwrap();
            let rp = blake_radius(tau, RHO, G, s, alpha, t, BlakeCoefficients::PAPER).unwrap();
            let back = apparent_yield_strength(hp, rp, RHO, G).unwrap() / tau;
            let expected = (1.4f64 / exact.height).powi(2) / (0.65 / exact.radius);
            prop_assert!((back / expected - 1.0).abs() < 1e-9);
            prop_assert!((back - 1.0).abs() < 0.03, "{back}");
        }

        #[test]
        fn fit_recovers_s_and_alpha_from_noisy_data(s in 0.1..5.0f64, alpha in 0.6..1.4f64, seed in any::<u64>()) {
            let mut state = seed | 1;
            let mut noise = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            let t: Vec<f64> = (1..=60).map(|d| d as f64 * DAY / 2.0).collect();
            // 2 % multiplicative noise.
            let v: Vec<f64> = t.iter().map(|&t| s * t.powf(alpha) * (1.0 + 0.04 * noise())).collect();
            let fit = fit_power_law(&t, &v).unwrap();
            prop_assert!((fit.exponent - alpha).abs() < 0.02, "{} vs {}", fit.exponent, alpha);
            prop_assert!((fit.prefactor / s).ln().abs() < 0.3, "{} vs {}", fit.prefactor, s);
            prop_assert!(fit.r_squared > 0.99);
        }
    }
}
