//! The simulation: a dome of disks fed through a conduit by a piston.

use dome_bond::{BondLaw, BondSet, Reforming, Rheology};
use dome_conduit::DiskRows;
use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, Fixity, ParticleSpec, TimeStep, Wall,
};
use dome_metrics::{apparent_yield_strength, measure, Disk, MeasureSettings, G};
use dome_phase::{max_compressive_stress, PhaseRule, PressureMean};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::scene::{Mixing, RegionMaterial, Scene, StepControl, StressReading};

/// First bytes of a checkpoint.
const CHECKPOINT_MAGIC: &[u8; 8] = b"DOMESIM\0";
/// Checkpoint format; bumped when the state's layout changes (4: the
/// engine settings gained `period_x`; 5: the bond set its dashpot scheme;
/// 6: the engine the last step's length).
const CHECKPOINT_VERSION: u32 = 6;
/// Format 5, still read: its engines lack the last step's length, taken to
/// be the step in force (exact for a constant step).
const FORMAT_WITHOUT_LAST_STEP: u32 = 5;

/// Phase checks between two settings of `run.local_mass_scaling`'s mass
/// factors.
const LOCAL_MASS_CHECKS: u64 = 10;
/// How far past `√f` times the shortest limit the lifted disks' limits are
/// aimed (`run.local_mass_scaling = f`).
const LOCAL_MASS_HEADROOM: f64 = 1.1;

/// Material indices in the engine.
pub const CORE: u16 = 0;
/// Talus.
pub const TALUS: u16 = 1;
/// Floor and conduit walls (rock: the talus law).
pub const ROCK: u16 = 2;
/// The conduit's walls when `materials.conduit_wall_friction_angle` gives
/// them a friction of their own (the floor's law otherwise).
pub const CONDUIT_WALL: u16 = 3;

/// What is recorded at each output time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Simulated time (s).
    pub time: f64,
    /// Dome height above the floor (m).
    pub height: f64,
    /// Half-width left of the axis (m).
    pub radius_left: f64,
    /// Half-width right of the axis (m).
    pub radius_right: f64,
    /// Mean 2D radius (m).
    pub radius_2d: f64,
    /// 3D radius by Eq. 23 (m).
    pub radius_3d_eq23: f64,
    /// 3D radius by Eq. 24 (m).
    pub radius_3d_eq24: f64,
    /// 3D radius of equal volume, Eq. A.18 (m).
    pub radius_3d_a18: f64,
    /// Erupted volume: the piston's travel times the conduit section (m³).
    pub erupted_volume: f64,
    /// The history's volume at this time (m³).
    pub history_volume: f64,
    /// Dome volume from its profile, `A w_c` (m³).
    pub dome_volume: f64,
    /// Apparent yield strength τ₀ₐ from H and R_3D (Eq. 23) by Eq. 16 (Pa).
    pub tau0a: f64,
    /// Core particles.
    pub core: usize,
    /// Talus particles.
    pub talus: usize,
    /// Bonds.
    pub bonds: usize,
    /// Kinetic energy with the true masses (J), at mechanical speeds.
    pub kinetic_energy: f64,
    /// The dome's inertial number (the quasi-static guard's measure; see
    /// [`crate::QuasiStatic`]): the largest of its running mean over the
    /// phase checks since the last record, dimensionless.
    #[serde(default)]
    pub inertial_number: f64,
    /// Steps taken.
    pub step: u64,
    /// Disks removed so far because they fell off an end of the floor.
    #[serde(default)]
    pub removed: usize,
    /// Disks asleep (`run.sleep`).
    #[serde(default)]
    pub sleeping: usize,
}

/// A dome simulation built from a [`Scene`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Simulation {
    /// Kept as TOML text in checkpoints: the flow history's tagged form
    /// needs a self-describing format.
    #[serde(with = "scene_as_toml")]
    scene: Scene,
    engine: Engine,
    bonds: BondSet,
    rule: PhaseRule,
    /// Indices of the piston row (fixed disks pushing the magma up).
    piston: Vec<usize>,
    /// Height of the piston row's centres (m).
    piston_y: f64,
    /// Piston travel since the start (m).
    travel: f64,
    /// Row spacing of the conduit fill (m).
    row_height: f64,
    rng: u64,
    records: Vec<Record>,
    /// Which strength changes have fired.
    schedule_done: Vec<bool>,
    /// What happened when: `(time, description)`.
    events: Vec<(f64, String)>,
    /// Smoothed largest compressive stress per particle, for the phase rule.
    pressure_mean: PressureMean,
    /// Whether the guard's warning stands (cleared when the inertial number
    /// falls back under it), so each excursion is reported once.
    quasi_static_warned: bool,
    /// The largest inertial number since the last record.
    inertial_peak: f64,
    /// Disks removed after falling off an end of the floor.
    removed: usize,
    /// Per particle, the phase checks in a row it has been calm (`run.sleep`).
    calm: Vec<u32>,
}

impl Simulation {
    /// Build the floor, the conduit full of core magma, the piston and the
    /// bonds.
    pub fn new(scene: Scene) -> Result<Self, SimError> {
        scene.validate()?;
        let t = scene.thickness();
        let s = scene.run.mass_scaling;
        let config = EngineConfig {
            thickness: t,
            gravity: DVec2::new(0.0, -G / s),
            skin: scene.run.skin_ratio * scene.particles.radius,
            // Bonds hold, form and damp across gaps up to the reach (of the
            // smaller radius): those pairs must be in the list at every step.
            interaction_range: scene.bonds.reach_ratio
                * scene.particles.radius
                * (1.0 + scene.particles.spread),
            local_damping: scene.run.local_damping,
            time_step: TimeStep::Fraction(scene.run.time_step_fraction),
            ..EngineConfig::default()
        };
        let law = |m: &crate::scene::Material| {
            let k = m.youngs_modulus * t / 2.0;
            ContactLaw {
                normal_stiffness: k,
                shear_stiffness: k,
                friction: m.friction_angle.to_radians().tan(),
                normal_dashpot: m.restitution.map_or(Dashpot::None, Dashpot::Restitution),
                ..ContactLaw::default()
            }
        };
        let (core, talus) = (law(&scene.materials.core), law(&scene.materials.talus));
        let conduit_friction = scene.materials.conduit_wall_friction_angle;
        let mut model = ContactModel::new(if conduit_friction.is_some() { 4 } else { 3 }, talus)?;
        model.set(CORE as usize, CORE as usize, core)?;
        if scene.materials.mixing == Mixing::Pfc {
            // Each ball's stiffness is twice its like-contact one (Eq. 9).
            let series = |a: f64, b: f64| (2.0 * a) * (2.0 * b) / (2.0 * a + 2.0 * b);
            let unlike = ContactLaw {
                normal_stiffness: series(core.normal_stiffness, talus.normal_stiffness),
                shear_stiffness: series(core.shear_stiffness, talus.shear_stiffness),
                friction: core.friction.min(talus.friction),
                normal_dashpot: talus.normal_dashpot,
                ..ContactLaw::default()
            };
            model.set(CORE as usize, TALUS as usize, unlike)?;
            model.set(CORE as usize, ROCK as usize, unlike)?;
        }
        if let Some(phi) = conduit_friction {
            // The floor's laws, with the walls' own friction.
            let friction = phi.to_radians().tan();
            for m in [CORE, TALUS, ROCK] {
                let floor = *model.law(m as usize, ROCK as usize);
                model.set(
                    m as usize,
                    CONDUIT_WALL as usize,
                    ContactLaw { friction, ..floor },
                )?;
            }
        }
        let mut engine = Engine::new(config, model)?;
        let g = scene.geometry.clone();
        let depth = g.conduit_depth;
        // The floor (flat, or the topography) on each side, cut by the
        // conduit.
        for wall in g.walls(-depth - 4.0 * scene.particles.radius) {
            let vertices = wall.into_iter().map(|(x, y)| DVec2::new(x, y)).collect();
            engine.add_wall(Wall::polyline(vertices, ROCK))?;
        }
        if conduit_friction.is_some() {
            // Each side's conduit wall: the left polyline's last segment,
            // the right one's first.
            let left = engine.walls()[0].vertices.len() - 2;
            engine.set_segment_material(0, left, CONDUIT_WALL)?;
            engine.set_segment_material(1, 0, CONDUIT_WALL)?;
        }
        let r = scene.particles.radius;
        let row_height = scene.conduit_rows().spacing;
        let bond = BondLaw {
            radius_multiplier: 1.0,
            normal_stiffness: scene.bonds.stiffness,
            shear_stiffness: scene.bonds.stiffness,
            tensile_strength: scene.bonds.tensile_ratio * scene.bonds.shear_strength,
            shear_strength: scene.bonds.shear_strength,
            // Time compression: strain rates grow by c, so η/c keeps B.
            rheology: match scene.bonds.rheology {
                Rheology::Rate { viscosity } => Rheology::Rate {
                    viscosity: viscosity / scene.run.time_compression,
                },
                other => other,
            },
            viscous_length: 4.0 * r,
            reach_ratio: scene.bonds.reach_ratio,
        };
        let bonds = BondSet::new(
            bond,
            t,
            CORE,
            Reforming {
                interval: 10,
                max_gap_ratio: scene.bonds.form_gap(),
            },
        )?
        .with_dashpots(scene.bonds.dashpots);
        let mut sim = Self {
            rule: PhaseRule::new(scene.solidus_pressure()?)
                .map_err(|e| SimError::Phase(e.to_string()))?,
            schedule_done: vec![false; scene.bonds.schedule.len()],
            events: Vec::new(),
            pressure_mean: PressureMean::new(scene.phase.smoothing_checks),
            quasi_static_warned: false,
            inertial_peak: 0.0,
            removed: 0,
            calm: Vec::new(),
            piston: Vec::new(),
            piston_y: -depth,
            travel: 0.0,
            row_height,
            rng: scene.particles.seed,
            records: Vec::new(),
            engine,
            bonds,
            scene,
        };
        // The conduit full of magma, rows from the piston up to the vent.
        let rows = (depth / row_height).floor() as usize;
        sim.piston = sim.add_row(-depth, true)?;
        for k in 1..rows {
            sim.add_row(-depth + k as f64 * row_height, false)?;
        }
        sim.fill_regions()?;
        sim.bonds
            .bond_neighbours(&mut sim.engine, sim.scene.bonds.form_gap())?;
        Ok(sim)
    }

    /// The step was a fraction of the critical step of the first step's
    /// contacts; a growing dome gains contacts and bonds, and the critical
    /// step shrinks (to about half in the quick scene). Past the current
    /// estimate the run stops with the typed error, before it blows up.
    ///
    /// With [`StepControl::Adaptive`] the step is set again instead, to the
    /// scene's fraction of the current estimate.
    fn check_step(&mut self) -> Result<(), SimError> {
        let Some(dt) = self.engine.time_step() else {
            return Ok(());
        };
        if self.scene.run.time_step_control == StepControl::Adaptive {
            if let Some(largest) = self.scene.run.local_mass_scaling {
                self.scale_masses_locally(largest)?;
            }
            // Resolved now, from the present state (one estimate), rather
            // than at the next step after whatever this check changes.
            let fraction = self.scene.run.time_step_fraction;
            self.engine.set_time_step(TimeStep::Fraction(fraction))?;
            self.engine.resolve_time_step_with(&self.bonds)?;
            return Ok(());
        }
        let critical = self.engine.critical_time_step_with(&self.bonds);
        let max_fraction = self.engine.config().max_step_fraction;
        if dt > max_fraction * critical {
            return Err(SimError::Contact(
                dome_contact::ContactError::UnstableTimeStep {
                    requested: dt,
                    critical,
                    fraction: dt / critical,
                    max_fraction,
                },
            ));
        }
        Ok(())
    }

    /// `run.local_mass_scaling`: each disk's mass factor set again from
    /// the limits of the present state, so that no disk's own stable step
    /// stands below `LOCAL_MASS_HEADROOM √largest` times the shortest at
    /// the disks' own masses, unless it would have to be more than
    /// `largest` times heavier (the shortest's disk is that). Every
    /// `LOCAL_MASS_CHECKS` phase checks: the limits move slowly, and the
    /// step, resolved at every check, follows whatever they do between.
    fn scale_masses_locally(&mut self, largest: f64) -> Result<(), SimError> {
        let checks = self.engine.steps() / self.scene.phase.interval.max(1);
        if !checks.is_multiple_of(LOCAL_MASS_CHECKS) {
            return Ok(());
        }
        // The limits at the disks' own masses, measured, not inferred: a
        // heavier disk's limit grows by less than the root of its factor
        // (its neighbours' masses stay in the coupling terms).
        for (i, factor) in self.local_mass_factors().into_iter().enumerate() {
            if factor != 1.0 {
                self.engine.scale_particle_inertia(i, 1.0 / factor)?;
            }
        }
        let own = self.engine.critical_time_steps_with(&self.bonds);
        let Some(shortest) = own.iter().copied().min_by(f64::total_cmp) else {
            return Ok(());
        };
        // Aimed a little past the step the heaviest allow (the shortest
        // disk made `largest` times heavier), so that a contact gained by
        // a lifted disk before the next setting does not set the step.
        let target = LOCAL_MASS_HEADROOM * largest.sqrt() * shortest;
        for (i, &limit) in own.iter().enumerate() {
            let wanted = (target / limit).powi(2).clamp(1.0, largest);
            if wanted.is_finite() && wanted > 1.0 {
                self.engine.scale_particle_inertia(i, wanted)?;
            }
        }
        Ok(())
    }

    /// Each disk's local mass factor (`run.local_mass_scaling`; 1 for a
    /// disk at its own mass): its mass's weight over its true weight, read
    /// back from the external force that carries the difference (dome-sim
    /// sets no other), so that checkpoints hold it with the masses.
    pub fn local_mass_factors(&self) -> Vec<f64> {
        (0..self.engine.particles().len())
            .map(|i| self.local_mass_factor(i))
            .collect()
    }

    /// Disk `i`'s local mass factor, as [`Simulation::local_mass_factors`].
    fn local_mass_factor(&self, i: usize) -> f64 {
        let p = self.engine.particles();
        let g = self.engine.config().gravity.y;
        let m = p.mass()[i];
        let extra = p.external_force(i).y;
        if extra == 0.0 || g == 0.0 {
            1.0
        } else {
            m * g / (m * g + extra)
        }
    }

    /// Remove the disks that fell off an end of the floor (beyond it, and
    /// more than two diameters below its end): they have left the model,
    /// and would otherwise fall until the blow-up check stops the run.
    fn remove_fallen(&mut self) -> Result<(), SimError> {
        let g = &self.scene.geometry;
        let w = g.floor_half_width;
        let (left, right) = (g.floor_height(-w), g.floor_height(w));
        let margin = 4.0 * self.scene.particles.radius;
        let fallen = |b: &dome_contact::Body| {
            let x = b.position.x;
            (x < -w && b.position.y < left - margin) || (x > w && b.position.y < right - margin)
        };
        let bodies = self.engine.particles().bodies();
        // Checked every phase check: no allocation unless a disk fell.
        if !bodies.iter().any(fallen) {
            return Ok(());
        }
        let keep: Vec<bool> = bodies.iter().map(|b| !fallen(b)).collect();
        let gone = keep.iter().filter(|k| !**k).count();
        self.engine.remove_particles(|i, _| !keep[i]);
        self.bonds.retain_particles(&keep);
        self.pressure_mean.retain(&keep);
        if !self.calm.is_empty() {
            let mut kept = keep.iter();
            self.calm.retain(|_| kept.next().copied().unwrap_or(true));
        }
        let mut new_index = Vec::with_capacity(keep.len());
        let mut k = 0;
        for &kept in &keep {
            new_index.push(k);
            k += usize::from(kept);
        }
        for i in &mut self.piston {
            *i = new_index[*i];
        }
        if self.removed == 0 {
            self.events.push((
                self.time(),
                "disks fell off an end of the floor and were removed (a wider floor keeps them)"
                    .to_string(),
            ));
        }
        self.removed += gone;
        Ok(())
    }

    /// Pack each region on a hexagonal lattice of pitch `2R(1 + spread)`:
    /// a disk wherever its centre is inside the region, its whole disk
    /// above the floor, and it clears every disk already placed.
    fn fill_regions(&mut self) -> Result<(), SimError> {
        let p = self.scene.particles;
        let pitch = 2.0 * p.radius * (1.0 + p.spread);
        let row = pitch * 3f64.sqrt() / 2.0;
        for region in self.scene.regions.clone() {
            let v = region.vertices();
            let (x0, x1) = v
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[0]), b.max(q[0])));
            let (y0, y1) = v
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[1]), b.max(q[1])));
            let (material, density) = match region.material {
                RegionMaterial::Core => (CORE, self.scene.materials.core.density),
                RegionMaterial::Talus => (TALUS, self.scene.materials.talus.density),
            };
            let existing: Vec<(DVec2, f64)> = self
                .engine
                .particles()
                .bodies()
                .iter()
                .map(|b| (b.position, b.radius))
                .collect();
            let rows = ((y1 - y0) / row).floor() as usize + 1;
            let columns = ((x1 - x0) / pitch).floor() as usize + 1;
            for k in 0..rows {
                let y = y0 + 0.5 * pitch + k as f64 * row;
                let shift = if k % 2 == 1 { 0.5 * pitch } else { 0.0 };
                for j in 0..columns {
                    let x = x0 + 0.5 * pitch + shift + j as f64 * pitch;
                    if !region.contains(x, y)
                        || y - 0.5 * pitch < self.scene.geometry.floor_height(x)
                    {
                        continue;
                    }
                    let c = DVec2::new(x, y);
                    if existing
                        .iter()
                        .any(|&(q, r)| (q - c).length() < r + 0.5 * pitch)
                    {
                        continue;
                    }
                    let radius = self.draw_radius();
                    let spec = ParticleSpec::new(c, radius, density * self.mass_scaling())
                        .with_material(material)
                        .with_rotational_inertia(self.scene.run.rotational_inertia_scaling);
                    self.engine.add_particle(spec)?;
                }
            }
        }
        Ok(())
    }

    /// The next disk radius of the seeded draw: uniform in
    /// `radius × (1 ± spread)` (m).
    fn draw_radius(&mut self) -> f64 {
        let p = self.scene.particles;
        let u = dome_conduit::unit_random(&mut self.rng);
        p.radius * (1.0 + p.spread * (2.0 * u - 1.0))
    }

    /// A row of core disks across the conduit at height `y`; fixed and
    /// moving up at the ascent speed if `piston`.
    fn add_row(&mut self, y: f64, piston: bool) -> Result<Vec<usize>, SimError> {
        let DiskRows {
            spacing, disks: n, ..
        } = self.scene.conduit_rows();
        let x0 = -0.5 * (n as f64 - 1.0) * spacing;
        let density = self.scene.materials.core.density * self.mass_scaling();
        let mut added = Vec::with_capacity(n);
        for k in 0..n {
            let radius = self.draw_radius();
            let mut spec =
                ParticleSpec::new(DVec2::new(x0 + k as f64 * spacing, y), radius, density)
                    .with_material(CORE)
                    .with_rotational_inertia(self.scene.run.rotational_inertia_scaling);
            if piston {
                spec = spec.with_fixity(Fixity {
                    translation: true,
                    rotation: true,
                });
            }
            added.push(self.add_fed_disk(spec)?);
        }
        Ok(added)
    }

    /// A disk fed in: at its own mass, unless `run.local_mass_scaling`
    /// holds the step above the limit it would have there; it is then made
    /// as much heavier as that needs (`lift_past`), until the next setting
    /// gives it its own factor. A scene whose fed disks pass at their own
    /// masses is unchanged.
    fn add_fed_disk(&mut self, spec: ParticleSpec) -> Result<usize, SimError> {
        match self.engine.add_particle(spec) {
            Ok(i) => Ok(i),
            Err(e) => {
                let factor = self.lift_past(&e, 1.0).ok_or(e)?;
                Ok(self.engine.add_particle_heavier(spec, factor)?)
            }
        }
    }

    /// Under `run.local_mass_scaling = f`, the factor by which a disk now
    /// `current` times heavier than its own mass must be made heavier
    /// still to pass the step it was refused at (`error`, the engine's
    /// `UnstableTimeStep` against the disk's own limit, which grows as the
    /// root of its mass): the setting's headroom past the need, at most
    /// `f / current`; `None` if that is less than the need, or for any
    /// other error.
    fn lift_past(&self, error: &dome_contact::ContactError, current: f64) -> Option<f64> {
        let largest = self.scene.run.local_mass_scaling?;
        let dome_contact::ContactError::UnstableTimeStep {
            requested,
            critical,
            max_fraction,
            ..
        } = *error
        else {
            return None;
        };
        let need = (requested / (max_fraction * critical)).powi(2);
        let factor = (LOCAL_MASS_HEADROOM.powi(2) * need).min(largest / current);
        (factor >= need).then_some(factor)
    }

    /// The whole state as checkpoint bytes: a header (magic, format
    /// version, payload length) and the postcard encoding. Resuming from
    /// them gives bit-identical results to an uninterrupted run.
    pub fn checkpoint(&self) -> Result<Vec<u8>, SimError> {
        let payload = postcard::to_stdvec(self).map_err(|e| SimError::Checkpoint(e.to_string()))?;
        let mut bytes = Vec::with_capacity(payload.len() + 20);
        bytes.extend_from_slice(CHECKPOINT_MAGIC);
        bytes.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&payload);
        Ok(bytes)
    }

    /// A simulation from checkpoint bytes. Refused, with nothing loaded, if
    /// the header is not ours, the length does not match (a truncated or
    /// padded file), or the payload does not decode into a consistent state.
    /// The format before this one (5, before session 36) is read too: its
    /// engine did not keep the last step's length, taken to be the step in
    /// force, so a constant-step run resumes exactly (an adaptive run's
    /// first step after it may differ by the last change of step).
    pub fn resume(bytes: &[u8]) -> Result<Self, SimError> {
        let bad = |why: &str| SimError::Checkpoint(why.to_string());
        let header = CHECKPOINT_MAGIC.len() + 12;
        if bytes.len() < header || &bytes[..CHECKPOINT_MAGIC.len()] != CHECKPOINT_MAGIC {
            return Err(bad("not a dome-sim checkpoint (bad header)"));
        }
        let m = CHECKPOINT_MAGIC.len();
        let word = |at: usize, len: usize| {
            let mut b = [0u8; 8];
            b[..len].copy_from_slice(&bytes[at..at + len]);
            u64::from_le_bytes(b)
        };
        let version = word(m, 4) as u32;
        if version != CHECKPOINT_VERSION && version != FORMAT_WITHOUT_LAST_STEP {
            return Err(bad(&format!(
                "checkpoint format {version}, this build reads {FORMAT_WITHOUT_LAST_STEP} and {CHECKPOINT_VERSION}"
            )));
        }
        let length = word(m + 4, 8);
        if length != (bytes.len() - header) as u64 {
            return Err(bad(&format!(
                "truncated or padded: the header says {length} bytes, the file holds {}",
                bytes.len() - header
            )));
        }
        let payload = &bytes[header..];
        let sim: Simulation = if version == FORMAT_WITHOUT_LAST_STEP {
            dome_contact::read_engines_without_last_step(|| postcard::from_bytes(payload))
        } else {
            postcard::from_bytes(payload)
        }
        .map_err(|e| SimError::Checkpoint(e.to_string()))?;
        sim.scene.validate()?;
        Ok(sim)
    }

    /// Write a checkpoint to `path`, atomically (a temporary file renamed
    /// over it): a crash while writing leaves the last one whole.
    pub fn save_checkpoint(&self, path: &std::path::Path) -> Result<(), SimError> {
        let bytes = self.checkpoint()?;
        let tmp = path.with_extension("tmp");
        let io = |e: std::io::Error| SimError::Checkpoint(format!("{}: {e}", path.display()));
        std::fs::write(&tmp, bytes).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)?;
        Ok(())
    }

    /// Resume from the checkpoint file at `path`.
    pub fn load_checkpoint(path: &std::path::Path) -> Result<Self, SimError> {
        let bytes = std::fs::read(path)
            .map_err(|e| SimError::Checkpoint(format!("{}: {e}", path.display())))?;
        Self::resume(&bytes)
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The engine (particles, walls, time).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }
    /// The bonds.
    pub fn bonds(&self) -> &BondSet {
        &self.bonds
    }
    /// Eruption time (s): the engine's mechanical time times
    /// `run.time_compression`. Records, durations and triggers use it.
    pub fn time(&self) -> f64 {
        self.engine.time() * self.scene.run.time_compression
    }
    /// The records made so far.
    pub fn records(&self) -> &[Record] {
        &self.records
    }
    /// Events so far (strength changes): `(time s, description)`.
    pub fn events(&self) -> &[(f64, String)] {
        &self.events
    }
    /// The phase rule in use.
    pub fn phase_rule(&self) -> PhaseRule {
        self.rule
    }

    /// Fire the strength changes whose trigger `record` meets.
    fn apply_schedule(&mut self, record: &Record) -> Result<(), SimError> {
        for (k, change) in self.scene.bonds.schedule.iter().enumerate() {
            if self.schedule_done[k] {
                continue;
            }
            let fired = change
                .radius_2d_above
                .is_some_and(|r| record.radius_2d >= r)
                || change.time_after.is_some_and(|t| record.time >= t);
            if fired {
                let s = change.shear_strength;
                self.bonds.set_injection_strength(dome_bond::BondStrength {
                    tensile: self.scene.bonds.tensile_ratio * s,
                    shear: s,
                })?;
                self.schedule_done[k] = true;
                self.events.push((
                    record.time,
                    format!(
                        "injected magma bonds at {s:.3e} Pa from t = {:.1} s (R_2D = {:.1} m)",
                        record.time, record.radius_2d
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Erupted volume so far (m³): piston travel × conduit width × `w_c`,
    /// over the piston's speed-up if `particles.feed_fill` is given (so it
    /// stays the history's volume).
    pub fn erupted_volume(&self) -> f64 {
        self.travel * self.scene.geometry.conduit_width * self.scene.thickness()
            / self.feed_speedup()
    }

    /// The piston's speed over the history's ascent speed: 1, or
    /// `feed_fill` over the rows' fill (dimensionless).
    pub fn feed_speedup(&self) -> f64 {
        self.scene
            .particles
            .feed_fill
            .map_or(1.0, |fill| fill / self.scene.conduit_rows().fill)
    }

    /// The piston's speed (m/s, mechanical time) at eruption time `t`: the
    /// history's ascent speed `Q / (L w_c)`, played `c` times faster, times
    /// `feed_speedup`.
    fn piston_speed(&self, t: f64) -> f64 {
        self.scene.run.time_compression * self.scene.feeding.rate(t)
            / (self.scene.geometry.conduit_width * self.scene.thickness())
            * self.feed_speedup()
    }

    /// One step: the piston moves at the ascent speed of the history (times
    /// `feed_speedup`), a new magma row enters below it when it has risen
    /// by a row, bonds and contacts act, and every `phase.interval` steps
    /// core above the floor at or below the solidus pressure turns to
    /// talus.
    pub fn step(&mut self) -> Result<(), SimError> {
        let t = self.time();
        let depth = self.scene.geometry.conduit_depth;
        let speed = self.piston_speed(t);
        for &i in &self.piston {
            self.engine
                .particles_mut()
                .set_velocity(i, DVec2::new(0.0, speed))?;
        }
        self.engine.step_with_concurrent_hook(&mut self.bonds)?;
        let dt = self.engine.time_step().unwrap_or(0.0);
        self.travel += speed * dt;
        self.piston_y += speed * dt;
        if self.piston_y >= -depth + self.row_height {
            // Release the piston row into the magma; a new one enters below.
            for &i in &self.piston {
                self.engine
                    .particles_mut()
                    .set_fixity(i, Fixity::default())?;
            }
            self.piston_y -= self.row_height;
            self.piston = self.add_row(self.piston_y, true)?;
        }
        if self
            .engine
            .steps()
            .is_multiple_of(self.scene.phase.interval)
        {
            self.apply_phase_rule()?;
            self.sleep_and_wake(speed)?;
            self.remove_fallen()?;
            self.guard()?;
            self.check_step()?;
        }
        Ok(())
    }

    /// `run.sleep`: dome-contact's sleep rule for the talus, its calm
    /// speed a fraction of the history's `ascent_speed` (m/s).
    fn sleep_and_wake(&mut self, ascent_speed: f64) -> Result<(), SimError> {
        let Some(sleep) = self.scene.run.sleep else {
            return Ok(());
        };
        let rule = dome_contact::SleepRule {
            calm_speed: sleep.speed_ratio * ascent_speed.abs(),
            calm_updates: sleep.checks,
            wake_imbalance: sleep.wake_imbalance,
        };
        self.engine
            .update_sleep(rule, &mut self.calm, |b| b.material == TALUS)?;
        Ok(())
    }

    /// Core above the floor whose largest compressive stress is at or below
    /// the solidus pressure turns to talus.
    fn apply_phase_rule(&mut self) -> Result<(), SimError> {
        let local = match self.scene.phase.stress_reading {
            StressReading::Overburden => self.overburden_pressure()?,
            reading => {
                let Some(stress) = self.engine.particle_stress_with(&self.bonds) else {
                    return Ok(());
                };
                let factor = match reading {
                    StressReading::UnitThickness => self.scene.thickness() / 1.0,
                    _ => 1.0,
                };
                let pressure: Vec<f64> = stress
                    .iter()
                    .map(|s| factor * max_compressive_stress(s))
                    .collect();
                // A disk's own contact stress samples the field poorly; the
                // rule sees its pressure averaged over the disks it touches.
                self.engine.touching_average(&pressure).unwrap_or(pressure)
            }
        };
        // And over `smoothing_checks` checks.
        self.pressure_mean.update(&local);
        let mean = self.pressure_mean.mean();
        let bodies = self.engine.particles().bodies();
        let geometry = &self.scene.geometry;
        let turn: Vec<usize> = bodies
            .iter()
            .enumerate()
            .filter(|(i, b)| {
                b.material == CORE
                    && b.position.y - geometry.floor_height(b.position.x) > b.radius
                    && !b.fixity.translation
                    && mean[*i] <= self.rule.solidus_pressure
            })
            .map(|(i, _)| i)
            .collect();
        let mut lifted = false;
        for i in turn {
            if let Err(e) = self.engine.set_material(i, TALUS) {
                // The talus's stiffer law under a step the local factors
                // hold above this disk's limit: heavier, as a fed disk is.
                // The lift unsets the step, so the rest of this check's
                // turns are not checked one by one: the step, resolved
                // below from the present state before the next step is
                // taken, follows them (and the next setting lifts them).
                let factor = self.lift_past(&e, self.local_mass_factor(i)).ok_or(e)?;
                self.engine.scale_particle_inertia(i, factor)?;
                self.engine.set_material(i, TALUS)?;
                lifted = true;
            }
        }
        if lifted {
            self.engine.resolve_time_step_with(&self.bonds)?;
        }
        Ok(())
    }

    /// Each particle's overburden `φ ρ g d` (Pa), what the phase rule reads
    /// under `stress_reading = "overburden"`: `d` is its centre's depth
    /// below the dome's surface profile at its `x` (linear between bin
    /// centres), `ρ` the core density and `φ` the disks' area over the area
    /// under the profile. Zero outside the dome; in the conduit it counts
    /// from the surface too, but the rule skips disks below the floor.
    pub fn overburden_pressure(&self) -> Result<Vec<f64>, SimError> {
        let bodies = self.engine.particles().bodies();
        let mut out = vec![0.0; bodies.len()];
        let Some(m) = self.measure()? else {
            return Ok(out);
        };
        let solid: f64 = bodies
            .iter()
            .filter(|b| b.position.y > self.scene.geometry.floor_height(b.position.x))
            .map(|b| std::f64::consts::PI * b.radius * b.radius)
            .sum();
        let fraction = if m.area > 0.0 {
            (solid / m.area).min(1.0)
        } else {
            0.0
        };
        let weight = fraction * self.scene.materials.core.density * G;
        for (p, b) in out.iter_mut().zip(bodies) {
            if let Some(surface) = m.surface_at(b.position.x) {
                let above_floor = b.position.y - self.scene.geometry.floor_height(b.position.x);
                *p = weight * (surface - above_floor).max(0.0);
            }
        }
        Ok(out)
    }

    /// How the dome is measured: bins of a disk diameter from the axis over
    /// the floor.
    fn measure_settings(&self) -> MeasureSettings {
        MeasureSettings {
            floor: 0.0,
            axis: 0.0,
            bin: 2.0 * self.scene.particles.radius,
            // Talus blocks that rolled more than four disk diameters past the
            // toe are not part of the dome; closer ones are its apron.
            gap_bins: 4,
        }
    }

    /// The dome's profile and size, if a disk stands over the vent.
    fn measure(&self) -> Result<Option<dome_metrics::DomeMeasure>, SimError> {
        let disks: Vec<Disk> = self
            .engine
            .particles()
            .bodies()
            .iter()
            .map(|b| Disk {
                x: b.position.x,
                // Heights are over the local floor (the topography).
                y: b.position.y - self.scene.geometry.floor_height(b.position.x),
                r: b.radius,
            })
            .filter(|d| d.y + d.r > 0.0)
            .collect();
        if disks.is_empty() {
            return Ok(None);
        }
        match measure(&disks, &self.measure_settings()) {
            Ok(m) => Ok(Some(m)),
            // Nothing over the vent yet (the top row still below the floor).
            Err(dome_metrics::MetricsError::NotEnoughData(_)) => Ok(None),
            Err(e) => Err(SimError::Metrics(e.to_string())),
        }
    }

    /// Each disk's strain rate (1/s of eruption time): its speed relative to
    /// the mean of its near neighbours (the neighbour list's candidates, so
    /// bonded neighbours a gap apart count), over its diameter, divided by
    /// the time compression. NaN for a disk with no neighbour.
    pub fn strain_rates(&self) -> Vec<f64> {
        let c = self.scene.run.time_compression;
        self.engine
            .relative_speeds()
            .into_iter()
            .zip(self.engine.particles().bodies())
            .map(|(v, b)| v / (2.0 * b.radius) / c)
            .collect()
    }

    /// Each disk's own stable step (s), in the engine's particle order, with
    /// the bonds' springs and dashpots counted: the smallest is the
    /// critical step. It shows which disks set the step
    /// ([`Engine::critical_time_steps_with`]).
    ///
    /// ```
    /// use dome_sim::{Scene, Simulation};
    /// let mut sim = Simulation::new(Scene::builtin("quick")?)?;
    /// sim.run_until(1.0, |_, _| true)?;
    /// let limits = sim.critical_time_steps();
    /// let smallest = limits.iter().copied().fold(f64::INFINITY, f64::min);
    /// // The run's step stays within every disk's limit (checked in the run).
    /// let step = sim.engine().time_step().expect("resolved by the first step");
    /// assert!(step <= smallest);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn critical_time_steps(&mut self) -> Vec<f64> {
        self.engine.critical_time_steps_with(&self.bonds)
    }

    /// The mass scaling in use (inertial over true mass, ≥ 1):
    /// `run.mass_scaling`, or the value `run.adaptive_mass_scaling` has
    /// set it to. An adapted scaling is read back from the engine's gravity,
    /// `G / s`, the one place it is kept, so that a resumed run reads the
    /// same value as the run it continues.
    pub fn mass_scaling(&self) -> f64 {
        if self.scene.run.adaptive_mass_scaling.is_none() {
            return self.scene.run.mass_scaling;
        }
        G / -self.engine.config().gravity.y
    }

    /// `run.adaptive_mass_scaling`, at each record: the scaling that holds
    /// the target inertial number, within its bounds, if it differs from
    /// the one in use by more than 5 %.
    fn adapt_mass_scaling(&mut self) -> Result<(), SimError> {
        let Some(adaptive) = self.scene.run.adaptive_mass_scaling else {
            return Ok(());
        };
        let s = self.mass_scaling();
        let unscaled = self.inertial_number() / s.sqrt();
        let wanted = if unscaled > 0.0 {
            (adaptive.inertial_number / unscaled).powi(2)
        } else {
            adaptive.max
        };
        let next = wanted.clamp(self.scene.run.mass_scaling, adaptive.max);
        if (next / s - 1.0).abs() <= 0.05 {
            return Ok(());
        }
        let step = self.engine.time_step();
        self.engine.scale_inertia(next / s)?;
        // The critical step grows as √s: an adaptive step is the scene's
        // fraction of the new estimate; a fixed one grows by the same √,
        // keeping its share of the critical step (checked again here).
        let time_step = match (self.scene.run.time_step_control, step) {
            (StepControl::Fixed, Some(dt)) => TimeStep::Fixed(dt * (next / s).sqrt()),
            _ => TimeStep::Fraction(self.scene.run.time_step_fraction),
        };
        self.engine.set_time_step(time_step)?;
        if !self.engine.particles().is_empty() {
            self.engine.resolve_time_step_with(&self.bonds)?;
        }
        let now = self.mass_scaling();
        self.events.push((
            self.time(),
            format!(
                "mass scaling {s:.4e} -> {now:.4e} (inertial number {:.3e}, run.adaptive_mass_scaling.inertial_number = {:.1e})",
                self.inertial_number(),
                adaptive.inertial_number
            ),
        ));
        Ok(())
    }

    /// The inertial number of the extrusion, `I = γ̇ d √(ρ s / p)` (MiDi
    /// 2004), at this moment: `γ̇ = c v / L` the shear the feeding imposes
    /// across the conduit (`v` the piston's ascent speed in eruption time,
    /// the history's times `feed_speedup`, played `c` times faster), `d`
    /// the mean disk diameter, `ρ s` the core's inertial density and
    /// `p = ρ g max(H, L)` the pressure under the dome at the vent (`H` of
    /// the last record). Gravity-driven motion (a talus
    /// avalanche) is the same under mass scaling, only slower, so what the
    /// devices distort is the feed against the dome's relaxation: this
    /// ratio, which grows as `c √s`. Dimensionless.
    pub fn inertial_number(&self) -> f64 {
        let g = &self.scene.geometry;
        let rho = self.scene.materials.core.density;
        let shear_rate = self.piston_speed(self.time()).abs() / g.conduit_width;
        let height = self
            .records
            .last()
            .map_or(0.0, |r| r.height)
            .max(g.conduit_width);
        let pressure = rho * G * height;
        shear_rate
            * 2.0
            * self.scene.particles.radius
            * (rho * self.mass_scaling() / pressure).sqrt()
    }

    /// The quasi-static guard, at each phase check: an event when the
    /// inertial number first passes `warn`, an error past `stop`.
    fn guard(&mut self) -> Result<(), SimError> {
        let q = self.scene.run.quasi_static;
        let i = self.inertial_number();
        self.inertial_peak = self.inertial_peak.max(i);
        let time = self.time();
        if i > q.stop {
            return Err(SimError::NotQuasiStatic {
                time,
                inertial_number: i,
                bound: q.stop,
                mass_scaling: self.mass_scaling(),
                time_compression: self.scene.run.time_compression,
            });
        }
        if i > q.warn && !self.quasi_static_warned {
            self.quasi_static_warned = true;
            self.events.push((
                time,
                format!(
                    "left the quasi-static regime: inertial number {i:.3e} > run.quasi_static.warn = {:.1e}",
                    q.warn
                ),
            ));
        } else if i <= q.warn {
            self.quasi_static_warned = false;
        }
        Ok(())
    }

    /// Run until `time` (s), calling `observe` after each record (every
    /// `run.output_interval`); the observer may stop the run by returning
    /// false. The steps between two records run on a worker of the rayon
    /// pool ([`dome_contact::on_pool_worker`]); the observer runs on the
    /// caller's thread.
    pub fn run_until(
        &mut self,
        time: f64,
        mut observe: impl FnMut(&Simulation, &Record) -> bool,
    ) -> Result<(), SimError> {
        if self.records.is_empty() {
            let r = self.record()?;
            self.records.push(r);
            self.apply_schedule(&r)?;
            self.adapt_mass_scaling()?;
            if !observe(self, &r) {
                return Ok(());
            }
        }
        let every = self.scene.run.output_interval;
        while self.time() < time {
            let last = self.records.last().map_or(0.0, |r| r.time);
            let until = (last + every).min(time);
            // The steps up to the next record on a pool worker, so that the
            // passes split in parts do not put this thread to sleep each step.
            dome_contact::on_pool_worker(|| loop {
                self.step()?;
                if self.time() >= until {
                    return Ok::<(), SimError>(());
                }
            })?;
            let r = self.record()?;
            self.records.push(r);
            self.inertial_peak = 0.0;
            self.apply_schedule(&r)?;
            self.adapt_mass_scaling()?;
            if !observe(self, &r) {
                break;
            }
        }
        Ok(())
    }

    /// Kinetic energy with the true masses (J): the engine's over the mass
    /// scaling, and over each disk's local factor
    /// (`run.local_mass_scaling`) where one is set.
    fn true_kinetic_energy(&self) -> f64 {
        let p = self.engine.particles();
        let s = self.mass_scaling();
        if self.scene.run.local_mass_scaling.is_none() {
            return p.kinetic_energy() / s;
        }
        let factors = self.local_mass_factors();
        p.bodies()
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let spin = b.angular_velocity * b.angular_velocity * p.inertia(i);
                0.5 * (p.mass()[i] * b.velocity.length_squared() + spin) / factors[i]
            })
            .sum::<f64>()
            / s
    }

    /// Measure the dome now.
    pub fn record(&self) -> Result<Record, SimError> {
        let p = self.engine.particles();
        let t = self.scene.thickness();
        let m = self.measure()?;
        let (height, rl, rr, r2, area) = m.as_ref().map_or((0.0, 0.0, 0.0, 0.0, 0.0), |m| {
            (
                m.height,
                m.radius_left,
                m.radius_right,
                m.radius_mean,
                m.area,
            )
        });
        let r23 = dome_metrics::radius_3d_eq23(r2);
        let rho = self.scene.materials.core.density;
        let tau0a = if height > 0.0 && r23 > 0.0 {
            apparent_yield_strength(height, r23, rho, G).unwrap_or(f64::NAN)
        } else {
            f64::NAN
        };
        let core = p.bodies().iter().filter(|b| b.material == CORE).count();
        Ok(Record {
            time: self.time(),
            height,
            radius_left: rl,
            radius_right: rr,
            radius_2d: r2,
            radius_3d_eq23: r23,
            radius_3d_eq24: dome_metrics::radius_3d_eq24(r2),
            radius_3d_a18: dome_metrics::radius_3d_equal_volume(r2, t),
            erupted_volume: self.erupted_volume(),
            history_volume: self.scene.feeding.volume(self.time()),
            dome_volume: area * t,
            tau0a,
            core,
            talus: p.len() - core,
            bonds: self.bonds.len(),
            kinetic_energy: self.true_kinetic_energy(),
            inertial_number: self.inertial_peak,
            removed: self.removed,
            sleeping: self.engine.particles().sleeping(),
            step: self.engine.steps(),
        })
    }
}

/// The scene in a checkpoint: its TOML text.
mod scene_as_toml {
    use super::Scene;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(scene: &Scene, s: S) -> Result<S::Ok, S::Error> {
        scene
            .to_toml()
            .map_err(serde::ser::Error::custom)?
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Scene, D::Error> {
        let text = String::deserialize(d)?;
        Scene::from_toml(&text).map_err(serde::de::Error::custom)
    }
}
