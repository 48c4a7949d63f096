//! Rigid walls: line segments and polylines (a floor with topography).
//!
//! A wall is two-sided: a disk touching a segment from either side is pushed
//! away from it. A polyline's shared vertices are owned by one segment only,
//! so a disk resting on a convex vertex feels one contact, not two.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A rigid wall: an open polyline of one or more segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Vertices (m), at least two, consecutive ones distinct.
    pub vertices: Vec<DVec2>,
    /// Material index into the contact model.
    pub material: u16,
}

impl Wall {
    /// One segment from `a` to `b`.
    pub fn segment(a: DVec2, b: DVec2, material: u16) -> Self {
        Self {
            vertices: vec![a, b],
            material,
        }
    }

    /// A polyline through `vertices`.
    pub fn polyline(vertices: Vec<DVec2>, material: u16) -> Self {
        Self { vertices, material }
    }
}

/// One segment of a wall, in the flat form the contact loop reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Segment {
    pub a: DVec2,
    /// `b − a`.
    pub edge: DVec2,
    /// `1 / |b − a|²`.
    pub inv_len2: f64,
    pub material: u16,
    /// The segment's end vertex is shared with the next segment of its polyline,
    /// which owns it.
    pub end_owned_by_next: bool,
    /// Edge of the previous segment when the start vertex is shared with it
    /// (zero otherwise): the start vertex is contacted only from its own
    /// Voronoi region, beyond the previous segment's end.
    pub prev_edge: DVec2,
}

impl Segment {
    pub(crate) fn new(
        a: DVec2,
        b: DVec2,
        material: u16,
        end_owned_by_next: bool,
        prev_edge: DVec2,
    ) -> Self {
        let edge = b - a;
        Self {
            a,
            edge,
            inv_len2: 1.0 / edge.length_squared(),
            material,
            end_owned_by_next,
            prev_edge,
        }
    }

    /// Closest point on the segment to `p`, or `None` when that point is a
    /// shared vertex that the neighbouring segment accounts for.
    #[inline(always)]
    pub(crate) fn closest_point(&self, p: DVec2) -> Option<DVec2> {
        let ap = p - self.a;
        let s = ap.dot(self.edge) * self.inv_len2;
        if s >= 1.0 && self.end_owned_by_next {
            return None;
        }
        if s <= 0.0 && ap.dot(self.prev_edge) < 0.0 {
            // `p` projects inside the previous segment, which holds the contact.
            return None;
        }
        Some(self.a + s.clamp(0.0, 1.0) * self.edge)
    }

    /// Distance from `p` to the segment, ignoring vertex ownership.
    pub(crate) fn distance(&self, p: DVec2) -> f64 {
        let s = ((p - self.a).dot(self.edge) * self.inv_len2).clamp(0.0, 1.0);
        (self.a + s * self.edge - p).length()
    }

    pub(crate) fn b(&self) -> DVec2 {
        self.a + self.edge
    }
}
