//! Broad phase: a Verlet neighbour list with a skin, built with parry2d's
//! BVH over inflated AABBs.
//!
//! Every leaf is a disk's AABB grown by `R + skin/2`. After a build, as long
//! as no particle has moved more than `skin/2`, any pair now touching was
//! closer than `R₁ + R₂ + skin` at the build and is in the list: the list
//! never misses a contact, and is rebuilt only every few dozen steps.

use glam::DVec2;
use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhLeafUpdateStatus, BvhWorkspace};
use rayon::prelude::*;

use crate::particles::Body;
use crate::space::separation;
use crate::wall::Segment;

/// Candidate pairs and wall contacts, sorted, with CSR indices for the
/// deterministic per-particle sums.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct NeighbourList {
    /// Candidate pairs as `(i << 32) | j`, `i < j`, sorted.
    pub keys: Vec<u64>,
    /// Pairs whose first particle is `p`: `row_start[p]..row_start[p + 1]`.
    pub row_start: Vec<u32>,
    /// Pairs whose second particle is `p`: `col_pairs[col_start[p]..col_start[p + 1]]`,
    /// in increasing pair order.
    pub col_start: Vec<u32>,
    /// See `col_start`.
    pub col_pairs: Vec<u32>,
    /// Where in `col_pairs` the pairs of `p` from its own part begin: the
    /// pairs before, `col_pairs[col_start[p]..col_local_start[p]]`, have
    /// their first particle in an earlier part. Derived by
    /// [`NeighbourList::index`]; checkpoints store none.
    #[serde(skip)]
    pub col_local_start: Vec<u32>,
    /// Particle bounds of the parts of the force passes, at about equal
    /// shares of the pairs. The sums of each particle's pair forces follow
    /// the partition (the pairs from earlier parts first, then its own
    /// part's), so it depends on the list alone, never on the thread
    /// count: the same numbers on any number of threads. Checkpoints store
    /// none: loading one indexes its list again ([`NeighbourList::index`]).
    #[serde(serialize_with = "no_bounds")]
    pub part_bounds: Vec<u32>,
    /// Candidate particle–segment contacts as `(particle << 32) | segment`, sorted.
    pub wall_keys: Vec<u64>,
    /// Wall contacts of particle `p`: `wall_start[p]..wall_start[p + 1]`.
    pub wall_start: Vec<u32>,
    /// Positions at the last build, for the half-skin test.
    pub position_at_build: Vec<DVec2>,
}

/// `part_bounds` as checkpoints store them: empty, the same encoding as
/// any list of bounds.
fn no_bounds<S: serde::Serializer>(_: &[u32], serializer: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[0u32; 0][..], serializer)
}

/// Candidate pairs per part on a big list. Several parts per worker of a
/// two-worker pool let its work stealing even out parts that cost more
/// than their share of pairs (a dense region, walls): 4 parts per worker
/// against 1 on the column benchmark gave 4.97 against 4.60 × 10⁷
/// particle-steps/s (medians of 6 alternating runs, faster in all 6).
const PAIRS_PER_PART: usize = 2048;

/// Fewest candidate pairs per part on a small list, and the most parts
/// such a list is cut into. A list under twice this is one part, which
/// stays on the calling thread: handing a few microseconds of work to a
/// pool costs more than it saves. Between, a list is cut finer than
/// [`PAIRS_PER_PART`] so that a small scene (the coarse SHV dome: 1,450
/// pairs at 10 days, 2,700 at 20) uses a second core at all; the finer cut
/// is kept off big lists, where it costs: 512 pairs a part slowed the
/// column benchmark by 16–18 % on 2 threads.
const SMALL_LIST_PAIRS_PER_PART: usize = 512;
const SMALL_LIST_PARTS: usize = 4;

/// Most parts: enough for a pool of 16 workers at 4 parts each (a power of
/// two, as the part counts are).
const MAX_PARTS: usize = 64;

/// How many parts a list of `pairs` candidate pairs over `bodies` bodies is
/// cut into: a power of two, so that parts share evenly among 2, 4, 8 ...
/// workers, fixed by the list's size alone (not the thread count: the sums
/// follow the parts, and the results must not depend on the pool).
fn part_count(pairs: usize, bodies: usize) -> usize {
    let pow2_floor = |p: usize| if p == 0 { 1 } else { 1 << p.ilog2() };
    let big = pow2_floor(pairs / PAIRS_PER_PART);
    let small = pow2_floor(pairs / SMALL_LIST_PAIRS_PER_PART).min(SMALL_LIST_PARTS);
    big.max(small).min(MAX_PARTS).min(bodies.max(1))
}

/// Split a pair key.
#[inline(always)]
pub(crate) fn unpack(key: u64) -> (usize, usize) {
    ((key >> 32) as usize, (key & 0xffff_ffff) as usize)
}

/// Build a pair key.
#[inline(always)]
pub(crate) fn pack(a: usize, b: usize) -> u64 {
    ((a as u64) << 32) | b as u64
}

/// The parry2d trees and their reusable workspace.
#[derive(Default)]
pub(crate) struct BroadPhase {
    particles: Bvh,
    walls: Bvh,
    workspace: BvhWorkspace,
    /// Leaves in `particles` (a removal forces a fresh tree).
    leaves: usize,
    /// Whether `particles` must be rebuilt from scratch.
    stale_tree: bool,
    /// Whether the wall tree must be rebuilt.
    stale_walls: bool,
    updates: Vec<(Aabb, u32, f64)>,
    statuses: Vec<BvhLeafUpdateStatus>,
}

impl std::fmt::Debug for BroadPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BroadPhase")
            .field("leaves", &self.leaves)
            .finish_non_exhaustive()
    }
}

impl Clone for BroadPhase {
    /// The trees are caches: a clone starts from scratch and rebuilds them.
    fn clone(&self) -> Self {
        Self {
            stale_tree: true,
            stale_walls: true,
            ..Self::default()
        }
    }
}

fn disk_aabb(b: &Body, grow: f64) -> Aabb {
    centred_aabb(b.position, b.radius + grow)
}

fn centred_aabb(centre: DVec2, half: f64) -> Aabb {
    let h = DVec2::splat(half);
    Aabb::new(centre - h, centre + h)
}

/// The leaves of a cell periodic in x: each disk at its position wrapped
/// into `[0, period)`, and a ghost one period on for each disk within a
/// pair's reach of `x = 0`, so that a tree over the leaves sees the pairs
/// across the boundary. Returns the leaves and, per ghost, its disk.
fn periodic_leaves(bodies: &[Body], half: f64, period: f64) -> (Vec<Aabb>, Vec<u32>) {
    let largest = bodies.iter().map(|b| b.radius).fold(0.0, f64::max);
    // Two leaves overlap only if their centres are within this in x.
    let reach = 2.0 * (largest + half);
    let wrapped: Vec<DVec2> = bodies
        .iter()
        .map(|b| DVec2::new(b.position.x.rem_euclid(period), b.position.y))
        .collect();
    let mut leaves: Vec<Aabb> = bodies
        .iter()
        .zip(&wrapped)
        .map(|(b, c)| centred_aabb(*c, b.radius + half))
        .collect();
    let mut ghost_of = Vec::new();
    for (i, (b, c)) in bodies.iter().zip(&wrapped).enumerate() {
        if c.x < reach {
            leaves.push(centred_aabb(DVec2::new(c.x + period, c.y), b.radius + half));
            ghost_of.push(i as u32);
        }
    }
    (leaves, ghost_of)
}

impl BroadPhase {
    /// Forget the particle tree (after removals renumber the leaves).
    pub fn invalidate_particles(&mut self) {
        self.stale_tree = true;
    }

    /// Forget the wall tree (after a wall was added).
    pub fn invalidate_walls(&mut self) {
        self.stale_walls = true;
    }

    /// Rebuild `list` for `bodies` and `segments` with the given skin, so
    /// that until some disk has moved `skin/2` it holds every pair within a
    /// gap of `range` (0: every pair in contact).
    pub fn build(
        &mut self,
        bodies: &[Body],
        segments: &[Segment],
        skin: f64,
        range: f64,
        period_x: Option<f64>,
        list: &mut NeighbourList,
    ) {
        let half = 0.5 * (skin + range);
        let n = bodies.len();
        // Which disk each leaf is: itself, or (periodic) a ghost's disk.
        let mut ghost_of = Vec::new();
        if let Some(period) = period_x {
            // Ghosts come and go: a fresh tree each time (periodic cells
            // are small, and their lists are rebuilt seldom).
            let leaves;
            (leaves, ghost_of) = periodic_leaves(bodies, half, period);
            self.particles = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
            self.stale_tree = true;
        } else if self.stale_tree || n < self.leaves {
            let leaves: Vec<Aabb> = bodies.par_iter().map(|b| disk_aabb(b, half)).collect();
            self.particles = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
            self.stale_tree = false;
        } else {
            self.updates.clear();
            self.updates.par_extend(
                bodies
                    .par_iter()
                    .enumerate()
                    .map(|(i, b)| (disk_aabb(b, half), i as u32, 0.0)),
            );
            self.particles
                .insert_or_update_batch_partially_parallel(&self.updates, &mut self.statuses);
            self.particles.refit_parallel(&mut self.workspace);
        }
        self.leaves = n;

        // Pairs: AABB overlaps from the tree, kept if the disks are within the
        // skin, then sorted (which also makes the order independent of how the
        // traversal was split between threads).
        let overlaps = self.particles.traverse_bvtt_single_tree_parallel::<false>();
        list.keys.clear();
        let disk = |leaf: u32| match (leaf as usize).checked_sub(n) {
            Some(g) => ghost_of[g] as usize,
            None => leaf as usize,
        };
        list.keys
            .par_extend(overlaps.par_iter().filter_map(|&(a, b)| {
                let (a, b) = (disk(a), disk(b));
                let (a, b) = (a.min(b), a.max(b));
                let (p, q) = (&bodies[a], &bodies[b]);
                let reach = p.radius + q.radius + skin + range;
                let d = separation(period_x, p.position, q.position);
                (a != b && d.length_squared() < reach * reach).then(|| pack(a, b))
            }));
        list.keys.par_sort_unstable();
        list.keys.dedup();

        // Walls: particle tree against segment tree.
        if self.stale_walls {
            let leaves: Vec<Aabb> = segments
                .iter()
                .map(|s| {
                    let (a, b) = (s.a, s.b());
                    Aabb::new(a.min(b) - DVec2::splat(half), a.max(b) + DVec2::splat(half))
                })
                .collect();
            self.walls = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
            self.stale_walls = false;
        }
        list.wall_keys.clear();
        if !segments.is_empty() && n > 0 {
            for (p, s) in self
                .particles
                .leaf_pairs(&self.walls, |a, b| a.intersects(b))
            {
                let (p, s) = (p as usize, s as usize);
                let b = &bodies[p];
                if segments[s].distance(b.position) < b.radius + skin {
                    list.wall_keys.push(pack(p, s));
                }
            }
            list.wall_keys.sort_unstable();
            list.wall_keys.dedup();
        }

        list.position_at_build.clear();
        list.position_at_build
            .extend(bodies.iter().map(|b| b.position));
        list.index(n);
    }
}

impl NeighbourList {
    /// Whether the pair keys are strictly increasing with `i < j < n`, and
    /// the wall keys increasing with particles below `n` and segments
    /// below `segments`: what [`Self::index`] needs (a loaded checkpoint
    /// is checked with it before its list is indexed).
    pub fn keys_are_valid(&self, n: usize, segments: usize) -> bool {
        let pairs_ok = self.keys.windows(2).all(|w| w[0] < w[1])
            && self.keys.iter().all(|&k| {
                let (i, j) = unpack(k);
                i < j && j < n
            });
        let walls_ok = self.wall_keys.windows(2).all(|w| w[0] < w[1])
            && self.wall_keys.iter().all(|&k| {
                let (p, s) = unpack(k);
                p < n && s < segments
            });
        pairs_ok && walls_ok
    }

    /// Rebuild the CSR indices from `keys` for `n` particles.
    pub fn index(&mut self, n: usize) {
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        self.col_start.clear();
        self.col_start.resize(n + 1, 0);
        for &k in &self.keys {
            let (i, j) = unpack(k);
            self.row_start[i + 1] += 1;
            self.col_start[j + 1] += 1;
        }
        self.wall_start.clear();
        self.wall_start.resize(n + 1, 0);
        for &k in &self.wall_keys {
            self.wall_start[unpack(k).0 + 1] += 1;
        }
        for p in 0..n {
            self.row_start[p + 1] += self.row_start[p];
            self.col_start[p + 1] += self.col_start[p];
            self.wall_start[p + 1] += self.wall_start[p];
        }
        // Parts at equal shares of the pairs.
        let pairs = self.keys.len();
        let parts = part_count(pairs, n);
        self.part_bounds.clear();
        self.part_bounds.push(0);
        for s in 1..parts {
            let target = (pairs * s / parts) as u32;
            let at = (self.row_start.partition_point(|&r| r < target).min(n)) as u32;
            let last = self.part_bounds.last().copied().unwrap_or(0);
            self.part_bounds.push(at.max(last));
        }
        self.part_bounds.push(n as u32);
        self.col_pairs.clear();
        self.col_pairs.resize(self.keys.len(), 0);
        let mut fill: Vec<u32> = self.col_start[..n].to_vec();
        for (k, &key) in self.keys.iter().enumerate() {
            let (_, j) = unpack(key);
            self.col_pairs[fill[j] as usize] = k as u32;
            fill[j] += 1;
        }
        // Column pairs are in increasing pair order, so those from earlier
        // parts (pair index below the part's first row) are a prefix.
        self.col_local_start.clear();
        self.col_local_start.resize(n, 0);
        for w in self.part_bounds.windows(2) {
            let first_pair = self.row_start[w[0] as usize];
            for p in w[0] as usize..w[1] as usize {
                let col =
                    &self.col_pairs[self.col_start[p] as usize..self.col_start[p + 1] as usize];
                self.col_local_start[p] =
                    self.col_start[p] + col.partition_point(|&k| k < first_pair) as u32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::part_count;

    #[test]
    fn small_lists_are_cut_finer_and_big_lists_as_before() {
        // One part below 2 × 512 pairs: stays on the calling thread.
        assert_eq!(part_count(0, 0), 1);
        assert_eq!(part_count(1023, 500), 1);
        // The coarse SHV dome at 10 and 20 days.
        assert_eq!(part_count(1451, 608), 2);
        assert_eq!(part_count(2700, 1100), 4);
        // At most 4 small-list parts, until 2,048 a part gives more.
        assert_eq!(part_count(8191, 4000), 4);
        assert_eq!(part_count(16_384, 8000), 8);
        assert_eq!(part_count(10_000_000, 5_000_000), 64);
        // Never more parts than bodies.
        assert_eq!(part_count(3000, 3), 3);
    }
}
