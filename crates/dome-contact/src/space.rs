//! The vector between two disks, plain or by the nearest periodic image.

use glam::DVec2;

/// `to − from` (m), by the nearest image across an x period `period_x`
/// (m) if there is one ([`crate::EngineConfig::period_x`]).
///
/// ```
/// use dome_contact::glam::DVec2;
/// use dome_contact::separation;
///
/// let (a, b) = (DVec2::new(0.5, 0.0), DVec2::new(9.5, 1.0));
/// assert_eq!(separation(None, a, b), DVec2::new(9.0, 1.0));
/// assert_eq!(separation(Some(10.0), a, b), DVec2::new(-1.0, 1.0));
/// // Unwrapped positions: a disk two periods on is the same neighbour.
/// assert_eq!(separation(Some(10.0), a, b + DVec2::new(20.0, 0.0)), DVec2::new(-1.0, 1.0));
/// ```
#[inline(always)]
pub fn separation(period_x: Option<f64>, from: DVec2, to: DVec2) -> DVec2 {
    let d = to - from;
    match period_x {
        Some(period) => nearest_image(d, period),
        None => d,
    }
}

/// `d` moved by whole periods along x to `|d.x| ≤ period/2`.
#[inline(always)]
pub(crate) fn nearest_image(d: DVec2, period: f64) -> DVec2 {
    // Round to nearest by adding and removing 1.5·2⁵² (exact for
    // |x| < 2⁵¹): baseline x86-64 has no rounding instruction, and
    // `f64::round` is a library call in the pair loop.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let turns = (d.x / period + SHIFT) - SHIFT;
    DVec2::new(d.x - turns * period, d.y)
}
