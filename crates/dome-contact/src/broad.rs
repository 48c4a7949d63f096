//! Broad phase: a Verlet neighbour list with a skin.
//!
//! A build keeps every pair closer than `R₁ + R₂ + skin` (plus the bonds'
//! reach). After it, as long as no particle has moved more than `skin/2`,
//! any pair now touching was in reach at the build and is in the list: the
//! list never misses a contact, and is rebuilt only every few dozen steps.
//! The pairs come from a uniform grid of cells one largest reach wide (a
//! pair in reach lies in one cell or two neighbouring ones); a periodic
//! cell uses parry2d's BVH over inflated AABBs with ghosts across the
//! boundary, and the walls' segments are a BVH too. Both searches keep the
//! same pairs, those the reach test passes, so the list is the same set
//! either way and sorted: the forces do not depend on the search.

use glam::DVec2;
use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy};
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

/// The segments' parry2d tree and the grid's reusable buffers.
#[derive(Default)]
pub(crate) struct BroadPhase {
    walls: Bvh,
    /// Whether the wall tree must be rebuilt.
    stale_walls: bool,
    grid: CellGrid,
}

impl std::fmt::Debug for BroadPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BroadPhase")
            .field("segment_leaves", &self.walls.leaf_count())
            .finish_non_exhaustive()
    }
}

impl Clone for BroadPhase {
    /// The tree and the grid are caches: a clone starts from scratch.
    fn clone(&self) -> Self {
        Self {
            stale_walls: true,
            ..Self::default()
        }
    }
}

/// Most grid cells per disk: a grid that would need more (a disk flung
/// far from the rest) gets wider cells instead, which keeps every pair in
/// reach in neighbouring cells and the memory in proportion to the disks.
const CELLS_PER_DISK: usize = 4;

/// A uniform grid over the disks' bounding box, its cells listed in a
/// counting sort: the disks of cell `c` are `order[start[c]..start[c + 1]]`,
/// by increasing index.
#[derive(Default)]
struct CellGrid {
    /// Each disk's cell, `row * columns + column`.
    cell_of: Vec<u32>,
    /// Where each cell's disks begin in `order` (one more entry than cells).
    start: Vec<u32>,
    /// The disks, cell by cell.
    order: Vec<u32>,
}

impl CellGrid {
    /// Candidate pairs of `bodies` (no periodicity) into `keys`, sorted:
    /// every pair `i < j` whose centres are closer than `R_i + R_j +
    /// extra` (the reach test of the periodic tree's search).
    fn pairs(&mut self, bodies: &[Body], extra: f64, keys: &mut Vec<u64>) {
        keys.clear();
        let n = bodies.len();
        if n < 2 {
            return;
        }
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        let mut largest = 0.0f64;
        for b in bodies {
            lo = lo.min(b.position);
            hi = hi.max(b.position);
            largest = largest.max(b.radius);
        }
        // Two disks in reach are less than a cell apart in x and in y. (Radii
        // are positive; the floor only keeps the doubling below finite.)
        let mut cell = (2.0 * largest + extra).max(f64::MIN_POSITIVE);
        let span = hi - lo;
        let cap = CELLS_PER_DISK * n + 64;
        let dims = |cell: f64| {
            // Saturating casts: a non-finite ratio gives 0 or the most.
            let d = |s: f64| ((s / cell) as usize).saturating_add(1);
            (d(span.x), d(span.y))
        };
        let (mut nx, mut ny) = dims(cell);
        while nx.saturating_mul(ny) > cap && cell.is_finite() {
            cell *= 2.0;
            (nx, ny) = dims(cell);
        }
        if nx.saturating_mul(ny) > cap {
            (nx, ny) = (1, 1);
        }
        let cells = nx * ny;
        let index = |p: DVec2| {
            let c = ((p - lo) / cell).as_uvec2();
            ((c.x as usize).min(nx - 1), (c.y as usize).min(ny - 1))
        };
        self.cell_of.clear();
        self.cell_of.extend(bodies.iter().map(|b| {
            let (x, y) = index(b.position);
            (y * nx + x) as u32
        }));
        self.start.clear();
        self.start.resize(cells + 1, 0);
        for &c in &self.cell_of {
            self.start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill = self.start[..cells].to_vec();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        let (start, order, cell_of) = (&self.start, &self.order, &self.cell_of);
        keys.par_extend((0..n).into_par_iter().flat_map_iter(|i| {
            let p = &bodies[i];
            let c = cell_of[i] as usize;
            let (x, y) = (c % nx, c / nx);
            let columns = x.saturating_sub(1)..=(x + 1).min(nx - 1);
            let rows = y.saturating_sub(1)..=(y + 1).min(ny - 1);
            rows.flat_map(move |row| {
                let first = row * nx + *columns.start();
                let last = row * nx + *columns.end();
                order[start[first] as usize..start[last + 1] as usize]
                    .iter()
                    .filter_map(move |&j| {
                        let j = j as usize;
                        let q = &bodies[j];
                        let reach = p.radius + q.radius + extra;
                        (j > i && (q.position - p.position).length_squared() < reach * reach)
                            .then(|| pack(i, j))
                    })
            })
        }));
        keys.par_sort_unstable();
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
        if let Some(period) = period_x {
            // The disks' tree, ghosts included: each pair of overlapping
            // leaves is a pair of disks (a ghost stands for its disk).
            let (leaves, ghost_of) = periodic_leaves(bodies, half, period);
            let tree = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
            // Kept if the disks are within the skin, then sorted (which
            // also makes the order independent of how the traversal was
            // split between threads).
            let overlaps = tree.traverse_bvtt_single_tree_parallel::<false>();
            let disk = |leaf: u32| match (leaf as usize).checked_sub(n) {
                Some(g) => ghost_of[g] as usize,
                None => leaf as usize,
            };
            list.keys.clear();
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
        } else {
            self.grid.pairs(bodies, skin + range, &mut list.keys);
        }

        // Walls: each disk's AABB against the segments' tree.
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
        let near = |p: usize, s: u32| {
            let (b, s) = (&bodies[p], s as usize);
            (segments[s].distance(b.position) < b.radius + skin).then(|| pack(p, s))
        };
        // (A periodic engine has no walls.)
        if !segments.is_empty() {
            // Each disk's AABB against the segments' tree.
            let walls = &self.walls;
            list.wall_keys
                .par_extend((0..n).into_par_iter().flat_map_iter(|p| {
                    let aabb = disk_aabb(&bodies[p], half);
                    walls
                        .intersect_aabb(&aabb)
                        .filter_map(|s| near(p, s))
                        .collect::<Vec<_>>()
                }));
        }
        list.wall_keys.sort_unstable();
        list.wall_keys.dedup();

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
    use super::{part_count, unpack, CellGrid};
    use crate::particles::{Body, Fixity};
    use glam::DVec2;

    fn disk(x: f64, y: f64, radius: f64) -> Body {
        Body {
            position: DVec2::new(x, y),
            velocity: DVec2::ZERO,
            angular_velocity: 0.0,
            radius,
            inv_mass: 1.0,
            material: 0,
            fixity: Fixity::default(),
            asleep: false,
        }
    }

    /// Every pair `i < j` closer than `R_i + R_j + extra`, in order.
    fn brute_force(bodies: &[Body], extra: f64) -> Vec<(usize, usize)> {
        let mut pairs = Vec::new();
        for (i, p) in bodies.iter().enumerate() {
            for (j, q) in bodies.iter().enumerate().skip(i + 1) {
                let reach = p.radius + q.radius + extra;
                if (q.position - p.position).length_squared() < reach * reach {
                    pairs.push((i, j));
                }
            }
        }
        pairs
    }

    fn grid_pairs(bodies: &[Body], extra: f64) -> Vec<(usize, usize)> {
        let mut keys = Vec::new();
        CellGrid::default().pairs(bodies, extra, &mut keys);
        keys.into_iter().map(unpack).collect()
    }

    #[test]
    fn the_grid_finds_the_pairs_in_reach_across_cells_and_sizes() {
        // A 20 x 20 lattice, radii from 0.5 to 2 (some pairs touch, some
        // do not), shuffled so that a cell's disks are not neighbours in index.
        let mut bodies = Vec::new();
        for k in 0..400u64 {
            // 7919 is prime to 400: each lattice site once.
            let site = (k * 7919) % 400;
            let (ix, iy) = (site % 20, site / 20);
            let radius = 0.5 + 1.5 * ((k * 31) % 17) as f64 / 16.0;
            bodies.push(disk(2.9 * ix as f64, 2.7 * iy as f64 - 30.0, radius));
        }
        for extra in [0.0, 0.3, 2.5] {
            let expected = brute_force(&bodies, extra);
            assert!(expected.len() > 200, "{} pairs", expected.len());
            assert_eq!(grid_pairs(&bodies, extra), expected, "extra {extra}");
        }
    }

    #[test]
    fn a_disk_flung_far_widens_the_cells_and_misses_no_pair() {
        // Two far clusters: the grid over both would need 10^10 cells.
        let mut bodies: Vec<Body> = (0..50).map(|k| disk(1.9 * k as f64, 0.0, 1.0)).collect();
        bodies.push(disk(1e9, 1e9, 1.0));
        bodies.push(disk(1e9 + 1.5, 1e9, 1.0));
        let pairs = grid_pairs(&bodies, 0.2);
        assert_eq!(pairs, brute_force(&bodies, 0.2));
        assert!(pairs.contains(&(50, 51)) && pairs.contains(&(0, 1)));
        // Nothing, one disk, and disks on one spot.
        assert!(grid_pairs(&[], 0.2).is_empty());
        assert!(grid_pairs(&bodies[..1], 0.2).is_empty());
        let stacked = [
            disk(3.0, 3.0, 1.0),
            disk(3.0, 3.0, 1.0),
            disk(3.0, 3.0, 1.0),
        ];
        assert_eq!(grid_pairs(&stacked, 0.0), [(0, 1), (0, 2), (1, 2)]);
    }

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
