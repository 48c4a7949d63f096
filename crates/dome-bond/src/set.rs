//! The bonds of a run: a [`ForceHook`] for the dome-contact engine.

use dome_contact::glam::DVec2;
use dome_contact::{
    damped_step_limit, separation, Body, DampingBlock, Engine, EngineView, ForceHook,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::BondError;
use crate::law::{BondLaw, BondSection, BondStrength, Reforming, Rheology};

/// Bonds per parallel chunk: fixed, so the work split never changes a result.
const BOND_CHUNK: usize = 1024;

/// One parallel bond between particles `i < j` (engine indices).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bond {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Normal force `F̄n` (N), compression positive.
    pub normal_force: f64,
    /// Elastic shear force `F̄s` on the first particle along `perp(n)` (N).
    pub shear_force: f64,
    /// Bending moment `M̄` on the first particle (N m).
    pub moment: f64,
    /// Strengths, fixed when the bond formed.
    pub strength: BondStrength,
    /// The bond was at its shear strength on the last step (flowing).
    pub yielded: bool,
}

impl Bond {
    fn key(&self) -> u64 {
        ((self.i as u64) << 32) | self.j as u64
    }
}

/// Where a bond's force acted at the last evaluation, for the stress.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Applied {
    /// Force on the first particle (N).
    force: DVec2,
    /// Bond point relative to the first centre (m).
    arm_i: DVec2,
    /// Bond point relative to the second centre (m).
    arm_j: DVec2,
    /// Torque on the first particle (N m).
    torque_i: f64,
    /// Torque on the second particle (N m).
    torque_j: f64,
    /// What happened to the bond this step.
    outcome: Outcome,
}

/// Counters over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BondStats {
    /// Bonds formed (initial bonding and re-forming).
    pub formed: u64,
    /// Bonds broken in tension or bending (brittle), or by the disks
    /// moving apart (the Bingham modes).
    pub broken_tension: u64,
    /// Bonds broken in shear ([`Rheology::Brittle`] only).
    pub broken_shear: u64,
    /// Bonds dissolved because a particle stopped being bondable (became talus).
    pub dissolved: u64,
}

/// How the rate mode's viscous element (its dashpots) is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DashpotScheme {
    /// With the other forces: stable for `η Δt < m L₀ / (3A)` on a bonded
    /// pair, which at small masses (the paper's disks, little mass
    /// scaling) sets the step.
    #[default]
    Explicit,
    /// The disks with dashpots kicked with `(M + 2Δt D)⁻¹` (dome-contact's
    /// [`DampingBlock`]): stable for any `η Δt`, so the step is the
    /// springs'; the same forces in steady flow, at the price of an inertia
    /// added along the dashpots, `2 c Δt` (a local mass scaling of
    /// `1 + 2cΔt/m`).
    Implicit,
}

/// What happened to a bond on one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum Outcome {
    #[default]
    Intact,
    Tension,
    Shear,
    Dissolved,
}

/// The parallel bonds of one bondable material (the core), with the
/// Bingham modes of [`Rheology`] and re-forming ([`Reforming`]).
///
/// Use it as the [`ForceHook`] of [`Engine::step_with`]: each step it drops
/// the bonds of particles that are no longer of the bondable material,
/// forms new ones on re-forming steps, updates every bond in parallel and
/// adds the forces in bond order (bit-identical for any thread count).
/// Particles keep their engine indices: after removing particles from the
/// engine, call [`BondSet::retain_particles`] with the same selection.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BondSet {
    law: BondLaw,
    thickness: f64,
    material: u16,
    reforming: Reforming,
    /// How the viscous element is integrated.
    dashpots: DashpotScheme,
    bonds: Vec<Bond>,
    #[serde(skip)]
    applied: Vec<Applied>,
    /// The rate mode's viscous forces of the last step, by pair, with the
    /// pair's dashpot coefficient (N s/m).
    #[serde(skip)]
    viscous: Vec<(usize, usize, Applied, f64)>,
    /// With implicit dashpots, their damping per particle at the last step.
    #[serde(skip)]
    damping: Vec<DampingBlock>,
    /// The candidate pairs of which both particles are of `material`, and
    /// the engine's pair-list version they were taken from: the viscous
    /// element and re-forming look at these only (the talus pairs, most of
    /// a dome's, cannot take part).
    #[serde(skip)]
    core_pairs: Vec<u64>,
    #[serde(skip)]
    core_pairs_version: Option<u64>,
    particle_strength: Vec<BondStrength>,
    injection_strength: BondStrength,
    steps: u64,
    stats: BondStats,
    yielded: usize,
}

impl BondSet {
    /// A set without bonds for particles of `material`, with disks of
    /// thickness `thickness` (m, the engine's).
    pub fn new(
        law: BondLaw,
        thickness: f64,
        material: u16,
        reforming: Reforming,
    ) -> Result<Self, BondError> {
        law.validate()?;
        reforming.validate()?;
        crate::error::positive("thickness", thickness)?;
        Ok(Self {
            injection_strength: BondStrength {
                tensile: law.tensile_strength,
                shear: law.shear_strength,
            },
            law,
            thickness,
            material,
            reforming,
            dashpots: DashpotScheme::Explicit,
            bonds: Vec::new(),
            applied: Vec::new(),
            viscous: Vec::new(),
            damping: Vec::new(),
            core_pairs: Vec::new(),
            core_pairs_version: None,
            particle_strength: Vec::new(),
            steps: 0,
            stats: BondStats::default(),
            yielded: 0,
        })
    }

    /// The bond law.
    pub fn law(&self) -> &BondLaw {
        &self.law
    }

    /// The set integrating its viscous element by `scheme`.
    pub fn with_dashpots(mut self, scheme: DashpotScheme) -> Self {
        self.dashpots = scheme;
        self
    }

    /// How the viscous element is integrated.
    pub fn dashpots(&self) -> DashpotScheme {
        self.dashpots
    }

    /// Whether the engine integrates the viscous element implicitly.
    fn has_implicit_dashpots(&self) -> bool {
        self.dashpots == DashpotScheme::Implicit && self.law.dashpot(1.0) > 0.0
    }
    /// The bonds, sorted by `(i, j)`.
    pub fn bonds(&self) -> &[Bond] {
        &self.bonds
    }
    /// Number of bonds.
    pub fn len(&self) -> usize {
        self.bonds.len()
    }
    /// True when there is no bond.
    pub fn is_empty(&self) -> bool {
        self.bonds.is_empty()
    }
    /// Bonds that were at their shear strength on the last step.
    pub fn yielded_count(&self) -> usize {
        self.yielded
    }
    /// Counters since the set was made.
    pub fn stats(&self) -> BondStats {
        self.stats
    }
    /// The re-forming rule.
    pub fn reforming(&self) -> Reforming {
        self.reforming
    }

    /// Strengths given to particles that appear from now on (e.g. the
    /// Pelean experiment's 40 MPa magma after its trigger). Bonds that
    /// exist keep theirs.
    pub fn set_injection_strength(&mut self, strength: BondStrength) -> Result<(), BondError> {
        strength.validate()?;
        self.injection_strength = strength;
        Ok(())
    }

    /// The strengths particles get when they appear.
    pub fn injection_strength(&self) -> BondStrength {
        self.injection_strength
    }

    /// Set the strengths of particle `i`'s future bonds. The set meets new
    /// engine particles at its next step (they take the injection
    /// strength); a particle it has not met yet is refused, so set the
    /// injection strength before adding particles that need another one.
    pub fn set_particle_strength(
        &mut self,
        i: usize,
        strength: BondStrength,
    ) -> Result<(), BondError> {
        strength.validate()?;
        let count = self.particle_strength.len();
        let slot = self
            .particle_strength
            .get_mut(i)
            .ok_or(BondError::NoSuchParticle { index: i, count })?;
        *slot = strength;
        Ok(())
    }

    /// Known particles up to `n`; new ones get the injection strength.
    fn sync_particles(&mut self, n: usize) {
        if self.particle_strength.len() < n {
            self.particle_strength.resize(n, self.injection_strength);
        }
    }

    /// Follow a removal from the engine: `keep[i]` false for each removed
    /// particle, as [`Engine::remove_particles`] selected them (it keeps
    /// the order of the others). Their bonds go.
    pub fn retain_particles(&mut self, keep: &[bool]) {
        // Indices shift: the cached pairs are the old ones.
        self.core_pairs_version = None;
        let mut new_index = vec![u32::MAX; keep.len()];
        let mut k = 0u32;
        for (slot, &kept) in new_index.iter_mut().zip(keep) {
            if kept {
                *slot = k;
                k += 1;
            }
        }
        let map = |i: u32| new_index.get(i as usize).copied().unwrap_or(u32::MAX);
        self.bonds.retain_mut(|b| {
            let (i, j) = (map(b.i), map(b.j));
            b.i = i;
            b.j = j;
            i != u32::MAX && j != u32::MAX
        });
        let mut n = 0;
        self.particle_strength.retain(|_| {
            n += 1;
            keep.get(n - 1).copied().unwrap_or(true)
        });
        self.applied.clear();
    }

    /// Bond every pair of bondable particles in the engine's neighbour list
    /// whose surface gap is at most `max_gap_ratio` times the smaller radius
    /// (stress-free, with the particles' strengths). Returns how many bonds
    /// were made.
    pub fn bond_neighbours(
        &mut self,
        engine: &mut Engine,
        max_gap_ratio: f64,
    ) -> Result<usize, BondError> {
        Reforming {
            interval: 1,
            max_gap_ratio,
        }
        .validate()?;
        engine.update_neighbours();
        let keys: Vec<u64> = engine
            .neighbour_pairs()
            .map(|(i, j)| ((i as u64) << 32) | j as u64)
            .collect();
        let bodies = engine.particles().bodies();
        self.sync_particles(bodies.len());
        Ok(self.form(bodies, engine.config().period_x, &keys, max_gap_ratio))
    }

    /// New bonds for the sorted candidate `keys` not bonded yet.
    fn form(
        &mut self,
        bodies: &[Body],
        period_x: Option<f64>,
        keys: &[u64],
        max_gap_ratio: f64,
    ) -> usize {
        let mut new = Vec::new();
        let mut b = 0;
        for &key in keys {
            while b < self.bonds.len() && self.bonds[b].key() < key {
                b += 1;
            }
            if b < self.bonds.len() && self.bonds[b].key() == key {
                continue;
            }
            let (i, j) = ((key >> 32) as usize, (key & 0xffff_ffff) as usize);
            let (Some(p), Some(q)) = (bodies.get(i), bodies.get(j)) else {
                continue;
            };
            if p.material != self.material || q.material != self.material {
                continue;
            }
            let gap = separation(period_x, p.position, q.position).length() - p.radius - q.radius;
            if gap > max_gap_ratio * p.radius.min(q.radius) {
                continue;
            }
            let strength = self.particle_strength[i].weaker(self.particle_strength[j]);
            new.push(Bond {
                i: i as u32,
                j: j as u32,
                normal_force: 0.0,
                shear_force: 0.0,
                moment: 0.0,
                strength,
                yielded: false,
            });
        }
        let made = new.len();
        if made > 0 {
            self.bonds.extend(new);
            self.bonds.sort_unstable_by_key(Bond::key);
            self.applied.clear();
            self.stats.formed += made as u64;
        }
        made
    }

    /// The rate mode's viscous element between neighbouring core particles
    /// within the reach: normal and shear dashpots `c = η A / L₀` at the
    /// mid-gap point; pairs in parallel, forces added in pair order.
    fn viscous_pass(
        &mut self,
        bodies: &[Body],
        period_x: Option<f64>,
        keys: &[u64],
        force: &mut [DVec2],
        torque: &mut [f64],
    ) {
        let (law, thickness, material) = (self.law, self.thickness, self.material);
        let pair = |&key: &u64| -> Option<(usize, usize, Applied, f64)> {
            let (i, j) = ((key >> 32) as usize, (key & 0xffff_ffff) as usize);
            let (p, q) = (bodies.get(i)?, bodies.get(j)?);
            if p.material != material || q.material != material {
                return None;
            }
            let d = separation(period_x, p.position, q.position);
            let l = d.length();
            let overlap = p.radius + q.radius - l;
            if l == 0.0 || -overlap > law.reach_ratio * p.radius.min(q.radius) {
                return None;
            }
            let n = d / l;
            let t = n.perp();
            let (arm1, arm2) = (p.radius - 0.5 * overlap, q.radius - 0.5 * overlap);
            let vrel = p.velocity - q.velocity;
            let vn = vrel.dot(n);
            let vs = vrel.dot(t) + p.angular_velocity * arm1 + q.angular_velocity * arm2;
            let s = BondSection::new(law.radius_multiplier, p.radius, q.radius, thickness);
            let c = law.dashpot(s.area);
            let (fs, fnorm) = (-c * vs, c * vn);
            Some((
                i,
                j,
                Applied {
                    force: fs * t - fnorm * n,
                    arm_i: arm1 * n,
                    arm_j: -arm2 * n,
                    torque_i: arm1 * fs,
                    torque_j: arm2 * fs,
                    outcome: Outcome::Intact,
                },
                c,
            ))
        };
        // The buffer is kept from step to step (no allocation per step);
        // both paths keep the pairs' order.
        self.viscous.clear();
        if keys.len() <= 2 * BOND_CHUNK {
            self.viscous.extend(keys.iter().filter_map(pair));
        } else {
            self.viscous
                .par_extend(keys.par_iter().with_min_len(BOND_CHUNK).filter_map(pair));
        }
        for &(i, j, a, _) in &self.viscous {
            force[i] += a.force;
            force[j] -= a.force;
            torque[i] += a.torque_i;
            torque[j] += a.torque_j;
        }
        if self.has_implicit_dashpots() {
            self.damping.clear();
            self.damping.resize(bodies.len(), DampingBlock::default());
            // The slip velocity is `vᵢ − vⱼ + (ωᵢ ℓᵢ + ωⱼ ℓⱼ) t` with the
            // levers `ℓ t` = the bond point's arm turned a quarter: the
            // second disk's translation enters with a minus, and so does its
            // arm (`arm_j` points back along −n).
            for &(i, j, a, c) in &self.viscous {
                self.damping[i].add(c, a.arm_i.perp());
                self.damping[j].add(c, a.arm_j.perp());
            }
        }
    }

    /// Check that the step `dt` (s) integrates every bond stably, pair by
    /// pair (two disks joined by one bond: exact for that pair), under the
    /// engine's PFC local damping `local_damping` (the coefficient α of
    /// [`dome_contact::EngineConfig::local_damping`], which lowers a spring's
    /// limit by √(1+α) and a dashpot's by 1 + α). The typed error names the
    /// viscosity, the step, the limit and the largest stable product `η Δt`.
    pub fn check_time_step(
        &self,
        bodies: &[Body],
        dt: f64,
        local_damping: f64,
    ) -> Result<(), BondError> {
        crate::error::positive("time_step", dt)?;
        check_local_damping(local_damping)?;
        let mut worst: Option<(f64, f64, bool)> = None;
        for b in &self.bonds {
            let (Some(p), Some(q)) = (bodies.get(b.i as usize), bodies.get(b.j as usize)) else {
                continue;
            };
            let (critical, dashpot_limited) = self.pair_limit(p, q, local_damping);
            if dt >= critical && worst.is_none_or(|w| critical < w.0) {
                worst = Some((critical, p.radius.min(q.radius), dashpot_limited));
            }
        }
        let Some((critical, _, dashpot_limited)) = worst else {
            return Ok(());
        };
        let law = &self.law;
        Err(match law.rheology {
            Rheology::Rate { viscosity } if dashpot_limited => BondError::ViscousBond {
                viscosity,
                time_step: dt,
                critical,
                max_product: viscosity * critical,
            },
            _ => BondError::StiffBond {
                shear_stiffness: law.shear_stiffness,
                viscosity: law.shear_stiffness * dt * law.viscous_length,
                time_step: dt,
                critical,
                max_product: law.shear_stiffness * critical * critical * law.viscous_length,
            },
        })
    }

    /// The critical step (s) of two solid disks joined by one bond of this
    /// law, under PFC local damping `local_damping` (α, in [0, 1)), and
    /// whether the dashpot rather than the springs sets it (a [`Body`]
    /// carries no moment of inertia; the engine's estimate, through
    /// [`ForceHook::add_stiffness`], reads the scaled ones). An α outside
    /// [0, 1) or NaN is a typed error naming `local_damping`.
    pub fn pair_critical_step(
        &self,
        p: &Body,
        q: &Body,
        local_damping: f64,
    ) -> Result<(f64, bool), BondError> {
        check_local_damping(local_damping)?;
        Ok(self.pair_limit(p, q, local_damping))
    }

    /// [`Self::pair_critical_step`] for an α already checked.
    fn pair_limit(&self, p: &Body, q: &Body, local_damping: f64) -> (f64, bool) {
        let (k, c, _) = self.pair_stiffness(p, q, SOLID_DISK_SPIN);
        let mobility = p.inv_mass + q.inv_mass;
        let omega2 = k * mobility;
        if self.has_implicit_dashpots() {
            // dome-contact's `DampingBlock`: the springs' limit holds.
            return (damped_step_limit(omega2, 0.0, local_damping), false);
        }
        let rate = 3.0 * c * mobility;
        let zeta = rate / (2.0 * omega2.sqrt());
        let limit = damped_step_limit(omega2, zeta, local_damping);
        // Alone, the dashpot needs `Δt < 2/((1+α) rate)`, the springs
        // `Δt < 2/(√(1+α) ω)`; the smaller names the cause.
        let gain = 1.0 + local_damping;
        let dashpot_limited = rate > 0.0 && 2.0 / (gain * rate) < 2.0 / (gain * omega2).sqrt();
        (limit, dashpot_limited)
    }

    /// The stiffest spring of a bond (N/m: normal; the shear times `1 +
    /// spin`, a disk's bond point being that much more mobile than its
    /// centre; bending times `spin` over the radius squared), its dashpot
    /// (N s/m) and its section. `spin` is `m R² / I`, the larger of the two
    /// disks': 2 for solid disks ([`SOLID_DISK_SPIN`]), less with
    /// [`dome_contact::ParticleSpec::rotational_inertia`].
    ///
    /// In the paper's mode a yielded bond adds `k̄s A Δt v_s` each step: an
    /// explicit dashpot `c = k̄s A Δt`, stable for `Δt² < m/(3 k̄s A)` on two
    /// equal disks, half the elastic spring's `Δt²` bound. It is counted as
    /// a shear spring twice as stiff, which gives that bound exactly.
    fn pair_stiffness(&self, p: &Body, q: &Body, spin: f64) -> (f64, f64, BondSection) {
        let law = &self.law;
        let s = BondSection::new(law.radius_multiplier, p.radius, q.radius, self.thickness);
        let r = p.radius.min(q.radius);
        let shear_factor = match law.rheology {
            Rheology::Paper => 2.0,
            _ => 1.0,
        } * (1.0 + spin);
        let k = (law.normal_stiffness * s.area)
            .max(shear_factor * law.shear_stiffness * s.area)
            .max(spin * law.normal_stiffness * s.inertia / (r * r));
        (k, law.dashpot(s.area), s)
    }
}

/// `m R² / I` of a solid disk: its bond point, pushed across the bond,
/// moves `1 + 2 = 3` times as far as its centre alone would.
const SOLID_DISK_SPIN: f64 = 2.0;

impl ForceHook for BondSet {
    fn add_forces(&mut self, view: &EngineView<'_>, force: &mut [DVec2], torque: &mut [f64]) {
        let bodies = view.bodies;
        let n = bodies.len();
        self.sync_particles(n);
        if self.core_pairs_version != Some(view.pair_list_version) {
            let material = self.material;
            let of_material = |i: usize| bodies.get(i).is_some_and(|b| b.material == material);
            self.core_pairs.clear();
            self.core_pairs
                .extend(view.pair_keys.iter().copied().filter(|&key| {
                    of_material((key >> 32) as usize) && of_material((key & 0xffff_ffff) as usize)
                }));
            self.core_pairs_version = Some(view.pair_list_version);
        }
        let core_pairs = std::mem::take(&mut self.core_pairs);
        if self.reforming.interval > 0 && self.steps.is_multiple_of(self.reforming.interval) {
            self.form(
                bodies,
                view.period_x,
                &core_pairs,
                self.reforming.max_gap_ratio,
            );
        }
        self.steps += 1;
        let (dt, period_x) = (view.time_step, view.period_x);
        let law = self.law;
        let (thickness, material) = (self.thickness, self.material);
        // Every slot is written by its bond's update: no clearing.
        self.applied.resize(self.bonds.len(), Applied::default());
        let update = |(b, a): (&mut Bond, &mut Applied)| {
            let (Some(p), Some(q)) = (bodies.get(b.i as usize), bodies.get(b.j as usize)) else {
                a.outcome = Outcome::Dissolved;
                return;
            };
            if p.material != material || q.material != material {
                a.outcome = Outcome::Dissolved;
                return;
            }
            let d = separation(period_x, p.position, q.position);
            update_bond(b, a, p, q, d, &law, thickness, dt);
        };
        if self.bonds.len() <= 2 * BOND_CHUNK {
            self.bonds
                .iter_mut()
                .zip(self.applied.iter_mut())
                .for_each(update);
        } else {
            self.bonds
                .par_iter_mut()
                .zip(self.applied.par_iter_mut())
                .with_min_len(BOND_CHUNK)
                .for_each(update);
        }
        // Forces in bond order: the same sums whatever the thread count.
        let mut yielded = 0;
        let mut lost = false;
        for (b, a) in self.bonds.iter().zip(&self.applied) {
            if a.outcome != Outcome::Intact {
                lost = true;
                continue;
            }
            yielded += b.yielded as usize;
            let (i, j) = (b.i as usize, b.j as usize);
            force[i] += a.force;
            force[j] -= a.force;
            torque[i] += a.torque_i;
            torque[j] += a.torque_j;
        }
        self.yielded = yielded;
        if law.dashpot(1.0) > 0.0 {
            self.viscous_pass(bodies, period_x, &core_pairs, force, torque);
        }
        self.core_pairs = core_pairs;
        if lost {
            for a in &self.applied {
                match a.outcome {
                    Outcome::Intact => {}
                    Outcome::Tension => self.stats.broken_tension += 1,
                    Outcome::Shear => self.stats.broken_shear += 1,
                    Outcome::Dissolved => self.stats.dissolved += 1,
                }
            }
            let mut kept = self.applied.iter().map(|a| a.outcome == Outcome::Intact);
            self.bonds.retain(|_| kept.next().unwrap_or(false));
            self.applied.retain(|a| a.outcome == Outcome::Intact);
        }
    }

    fn damping(&self) -> Option<&[DampingBlock]> {
        self.has_implicit_dashpots().then_some(&self.damping[..])
    }

    fn add_stiffness(&self, view: &EngineView<'_>, omega2: &mut [f64], damping_rate: &mut [f64]) {
        let (bodies, mass) = (view.bodies, view.mass);
        // `m R² / I` of disk `i`: 2 for a solid disk.
        let spin = |i: usize, b: &Body| {
            view.inv_inertia
                .get(i)
                .map_or(SOLID_DISK_SPIN, |ii| mass[i] * b.radius * b.radius * ii)
        };
        // Gershgorin, as the engine does for contacts.
        for b in &self.bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            let (Some(p), Some(q)) = (bodies.get(i), bodies.get(j)) else {
                continue;
            };
            let (k, _, _) = self.pair_stiffness(p, q, spin(i, p).max(spin(j, q)));
            let cross = 1.0 / (mass[i] * mass[j]).sqrt();
            omega2[i] += k * (1.0 / mass[i] + cross);
            omega2[j] += k * (1.0 / mass[j] + cross);
        }
        if self.law.dashpot(1.0) == 0.0 {
            return;
        }
        // The viscous element acts on the core pairs within the reach: those
        // are the dashpots of the current system. Counting every listed pair
        // instead made the step depend on the neighbour skin. Pairs that
        // close in later are the caller's periodic re-estimate to catch.
        let reach = self.law.reach_ratio;
        for &key in view.pair_keys {
            let (i, j) = ((key >> 32) as usize, (key & 0xffff_ffff) as usize);
            let (Some(p), Some(q)) = (bodies.get(i), bodies.get(j)) else {
                continue;
            };
            if p.material != self.material || q.material != self.material {
                continue;
            }
            let gap = view.separation(i, j).length() - p.radius - q.radius;
            if gap > reach * p.radius.min(q.radius) {
                continue;
            }
            let (_, c, _) = self.pair_stiffness(p, q, SOLID_DISK_SPIN);
            let cross = 1.0 / (mass[i] * mass[j]).sqrt();
            damping_rate[i] += 3.0 * c * (1.0 / mass[i] + cross);
            damping_rate[j] += 3.0 * c * (1.0 / mass[j] + cross);
        }
    }

    fn add_stress(&self, stress: &mut [[[f64; 2]; 2]]) {
        let add = |s: &mut [[f64; 2]; 2], x: DVec2, f: DVec2| {
            s[0][0] += x.x * f.x;
            s[0][1] += x.x * f.y;
            s[1][0] += x.y * f.x;
            s[1][1] += x.y * f.y;
        };
        let bonded = self
            .bonds
            .iter()
            .zip(&self.applied)
            .map(|(b, a)| (b.i as usize, b.j as usize, a));
        let viscous = self.viscous.iter().map(|(i, j, a, _)| (*i, *j, a));
        for (i, j, a) in bonded.chain(viscous) {
            if let Some(s) = stress.get_mut(i) {
                add(s, a.arm_i, a.force);
            }
            if let Some(s) = stress.get_mut(j) {
                add(s, a.arm_j, -a.force);
            }
        }
    }
}

/// One step of one bond (the law of [`BondLaw`]) between `p` and `q`, `d`
/// from `p`'s centre to `q`'s: updates its forces and writes what it
/// applies and whether it survives.
#[inline]
#[allow(clippy::too_many_arguments)]
fn update_bond(
    b: &mut Bond,
    a: &mut Applied,
    p: &Body,
    q: &Body,
    d: DVec2,
    law: &BondLaw,
    thickness: f64,
    dt: f64,
) {
    a.outcome = Outcome::Intact;
    let l = d.length();
    if l == 0.0 {
        a.outcome = Outcome::Tension;
        return;
    }
    let n = d * (1.0 / l);
    let t = n.perp();
    let overlap = p.radius + q.radius - l;
    let (arm1, arm2) = (p.radius - 0.5 * overlap, q.radius - 0.5 * overlap);
    let vrel = p.velocity - q.velocity;
    let vn = vrel.dot(n);
    let vs = vrel.dot(t) + p.angular_velocity * arm1 + q.angular_velocity * arm2;
    let s = BondSection::new(law.radius_multiplier, p.radius, q.radius, thickness);
    b.normal_force += law.normal_stiffness * s.area * vn * dt;
    b.moment -= law.normal_stiffness * s.inertia * (p.angular_velocity - q.angular_velocity) * dt;
    let trial = b.shear_force - law.shear_stiffness * s.area * vs * dt;
    if law.rheology == Rheology::Brittle {
        let tensile = -b.normal_force / s.area + b.moment.abs() * s.radius / s.inertia;
        if tensile >= b.strength.tensile {
            a.outcome = Outcome::Tension;
            return;
        }
    } else {
        // The flowing core: a bond lets go only when the disks have moved
        // apart; in tension and bending it yields at its tensile strength.
        if -overlap > law.reach_ratio * p.radius.min(q.radius) {
            a.outcome = Outcome::Tension;
            return;
        }
        let pull = b.strength.tensile * s.area;
        if b.normal_force < -pull {
            b.normal_force = -pull;
        }
        let bend = b.strength.tensile * s.inertia / s.radius;
        if b.moment.abs() > bend {
            b.moment = bend.copysign(b.moment);
        }
    }
    let limit = b.strength.shear * s.area;
    let yielded = trial.abs() >= limit;
    let applied_shear = match law.rheology {
        Rheology::Brittle if yielded => {
            a.outcome = Outcome::Shear;
            return;
        }
        Rheology::Brittle => {
            b.shear_force = trial;
            trial
        }
        // Regenerated at the yield stress; this step's increment still acts.
        Rheology::Paper => {
            b.shear_force = if yielded {
                limit.copysign(trial)
            } else {
                trial
            };
            trial
        }
        Rheology::Rate { .. } => {
            b.shear_force = if yielded {
                limit.copysign(trial)
            } else {
                trial
            };
            b.shear_force
        }
    };
    b.yielded = yielded;
    let f = applied_shear * t - b.normal_force * n;
    *a = Applied {
        force: f,
        arm_i: arm1 * n,
        arm_j: -arm2 * n,
        torque_i: arm1 * applied_shear + b.moment,
        torque_j: arm2 * applied_shear - b.moment,
        outcome: Outcome::Intact,
    };
}

/// PFC's local damping coefficient α must lie in [0, 1) (at 1 a free disk
/// no longer falls; NaN compares with nothing).
fn check_local_damping(local_damping: f64) -> Result<(), BondError> {
    if local_damping.is_finite() && (0.0..1.0).contains(&local_damping) {
        Ok(())
    } else {
        Err(BondError::InvalidValue {
            field: "local_damping",
            value: local_damping,
            allowed: "in [0, 1)",
        })
    }
}
