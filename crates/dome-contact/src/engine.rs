//! The engine: one explicit time step of soft-particle dynamics.
//!
//! A step is the central-difference (leapfrog) scheme of PFC, which is
//! velocity Verlet with the two half kicks fused: velocities live at half
//! steps. From positions `x(t)` and velocities `v(t − Δt/2)`:
//! 1. the neighbour list is rebuilt if the last drift took some particle
//!    more than half the skin from where it was at the last build;
//! 2. the contact law of every candidate pair, in parallel, into a
//!    pair-indexed buffer; extra force hooks;
//! 3. one parallel pass per particle: its wall contacts, the sum of its
//!    forces in pair order (bit-identical for any thread count), gravity and
//!    loads, local damping, kick `v(t + Δt/2) = v(t − Δt/2) + Δt F/m` and drift
//!    `x(t + Δt) = x(t) + Δt v(t + Δt/2)` (the same for rotation);
//! 4. blow-up checks.
//!
//! When the step changes between steps (an adaptive step), from `Δt₋` to
//! `Δt`, the kick is `(Δt₋ + Δt)/2` (velocity Verlet's two half kicks) and
//! the incremental springs grow over `Δt₋`, the step the velocities moved
//! the particles over: the scheme stays second order and the springs
//! follow the displacements (`tests/variable_step.rs`).
//!
//! Work is split into contiguous parts of the particles (and their pairs),
//! a few per worker thread so that work stealing evens them out, the same
//! until the next neighbour build; the split changes the speed, never the
//! results.
//!
//! The arithmetic is that of LAMMPS's `nve/sphere` to rounding: its forces
//! at `x(t)` also see `v(t − Δt/2)`.

use glam::DVec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use wide::f64x4;

use crate::broad::{pack, unpack, BroadPhase, NeighbourList};
use crate::error::{finite, non_negative, positive, BlowUp, BlowUpQuantity, ContactError};
use crate::law::{ContactModel, LawCoefficients};
use crate::particles::{Body, ParticleSpec, Particles};
use crate::space::{nearest_image, separation};
use crate::wall::{Segment, Wall};

/// Particles per chunk of the kinetic-energy sum: fixed, so that the sum is
/// the same whatever the number of threads.
const PARTICLE_CHUNK: usize = 512;

/// How the time step is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum TimeStep {
    /// A fraction of the estimated critical step, resolved at the first step.
    Fraction(f64),
    /// A fixed step (s), refused if above `max_fraction` × critical.
    Fixed(f64),
    /// A fixed step (s) run without the up-front check: for studying
    /// instability. Blow-up detection still stops the run.
    Unchecked(f64),
}

/// Bounds beyond which a run is declared blown up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlowUpLimits {
    /// Largest overlap allowed, as a fraction of the smaller radius.
    pub max_overlap_ratio: f64,
    /// Steps between kinetic-energy checks.
    pub energy_check_interval: u64,
    /// Consecutive checks at which kinetic energy at least doubled that
    /// count as unbounded growth (exponential growth, not the t² of free fall).
    pub energy_doublings: u32,
}

impl Default for BlowUpLimits {
    fn default() -> Self {
        Self {
            max_overlap_ratio: 0.5,
            energy_check_interval: 10,
            energy_doublings: 8,
        }
    }
}

/// Where a contact force acts, which sets the lever arm of the tangential
/// force and the spin part of the slip velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ContactPoint {
    /// At the middle of the overlap, `R − δ/2` from each centre (PFC). The
    /// two lever arms add up to the centre distance, so angular momentum is
    /// conserved exactly.
    #[default]
    MidOverlap,
    /// On each disk's undeformed surface, `R` from its centre (LAMMPS's
    /// `gran/*` styles). Angular momentum then drifts by `δ F_s` per contact.
    Surface,
}

/// Settings of the engine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineConfig {
    /// Out-of-plane thickness `t` of every disk (m): mass `ρπR²t`.
    pub thickness: f64,
    /// Gravitational acceleration (m/s²).
    pub gravity: DVec2,
    /// Neighbour-list skin (m).
    pub skin: f64,
    /// Gap (m) within which pairs must be in the neighbour list although
    /// not in contact: hooks that act across gaps (bonds that hold or form
    /// up to a reach, dashpots between near neighbours) need it. The list
    /// then holds every pair closer than `R₁ + R₂ + range` at every step.
    /// Default 0.
    #[serde(default)]
    pub interaction_range: f64,
    /// PFC local non-viscous damping coefficient `α ∈ [0, 1)`:
    /// `F ← F − α |F| sign(v)` per component. 0 turns it off.
    pub local_damping: f64,
    /// Where contact forces act.
    pub contact_point: ContactPoint,
    /// The time step.
    pub time_step: TimeStep,
    /// Largest `Δt / Δt_crit` a fixed step may have.
    pub max_step_fraction: f64,
    /// Blow-up detection bounds.
    pub blow_up: BlowUpLimits,
    /// Periodic in x with this period `L` (m): a disk near one side
    /// interacts with the disks near the other through their nearest image
    /// (`Δx − L·round(Δx/L)`), as in a cell repeated along x without end.
    /// Positions are not wrapped, so trajectories stay continuous (a disk
    /// that crossed the cell twice is `2L` further along). A periodic engine
    /// takes no walls (they would need images of their own): bound it with
    /// fixed particles. `L` must exceed `2 (2 R_max + skin +
    /// interaction_range)` so that a pair has one image in reach. Default
    /// `None`: not periodic.
    #[serde(default)]
    pub period_x: Option<f64>,
}

impl Default for EngineConfig {
    /// Thickness 1 m, gravity 9.81 m/s² down, skin 0.5 m, local damping 0.7
    /// (PFC's default), step 0.2 × critical.
    fn default() -> Self {
        Self {
            thickness: 1.0,
            gravity: DVec2::new(0.0, -9.81),
            skin: 0.5,
            interaction_range: 0.0,
            local_damping: 0.7,
            contact_point: ContactPoint::MidOverlap,
            time_step: TimeStep::Fraction(0.2),
            max_step_fraction: 1.0,
            blow_up: BlowUpLimits::default(),
            period_x: None,
        }
    }
}

impl EngineConfig {
    /// Check every field.
    pub fn validate(&self) -> Result<(), ContactError> {
        positive("config.thickness", self.thickness)?;
        finite("config.gravity.x", self.gravity.x)?;
        finite("config.gravity.y", self.gravity.y)?;
        positive("config.skin", self.skin)?;
        if !(self.interaction_range.is_finite() && self.interaction_range >= 0.0) {
            return Err(ContactError::InvalidValue {
                field: "config.interaction_range",
                value: self.interaction_range,
                allowed: "finite and >= 0 m",
            });
        }
        let a = self.local_damping;
        if !(a.is_finite() && (0.0..1.0).contains(&a)) {
            return Err(ContactError::InvalidValue {
                field: "config.local_damping",
                value: a,
                allowed: "in [0, 1)",
            });
        }
        match self.time_step {
            TimeStep::Fraction(f) => positive("config.time_step.fraction", f).map(|_| ())?,
            TimeStep::Fixed(dt) | TimeStep::Unchecked(dt) => {
                positive("config.time_step", dt).map(|_| ())?
            }
        }
        positive("config.max_step_fraction", self.max_step_fraction)?;
        positive(
            "config.blow_up.max_overlap_ratio",
            self.blow_up.max_overlap_ratio,
        )?;
        if self.blow_up.energy_check_interval == 0 {
            return Err(ContactError::InvalidValue {
                field: "config.blow_up.energy_check_interval",
                value: 0.0,
                allowed: ">= 1",
            });
        }
        if let Some(period) = self.period_x {
            let reach = 2.0 * (self.skin + self.interaction_range);
            if !(period.is_finite() && period > reach) {
                return Err(ContactError::InvalidValue {
                    field: "config.period_x",
                    value: period,
                    allowed: "finite and > 2 (2 R_max + skin + interaction_range) m",
                });
            }
        }
        Ok(())
    }
}

/// Why a step did not complete.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The set-up is invalid (e.g. the time step is above the stable limit).
    #[error(transparent)]
    Invalid(#[from] ContactError),
    /// The numbers stopped being physical.
    #[error(transparent)]
    BlowUp(#[from] BlowUp),
}

/// Per-contact history carried across steps and neighbour-list rebuilds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactHistory {
    /// Accumulated tangential spring displacement (m), along `perp(n)`.
    pub shear: f64,
    /// The contact carries an intact contact bond.
    pub bonded: bool,
    /// The pair's force slot holds a non-zero force (so a pair that stays
    /// apart costs no store). Kept in checkpoints: a pair that parts on the
    /// next step resets its spring only if it was loaded.
    #[serde(default)]
    pub(crate) loaded: bool,
}

/// The force on the first body of a contact, stored per contact for the
/// per-particle sums.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct PairForce {
    /// Force on the first body (N).
    force: DVec2,
    /// Tangential force component along `perp(n)` (N).
    ft: f64,
    /// `ft · c`, with `c` the cut of the lever arm below the radius (0 or
    /// `δ/2`): the torque on body k is `R_k ft − ft_cut`.
    ft_cut: f64,
}

/// Diagnostics of one step (not errors).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// The neighbour list was rebuilt this step.
    pub rebuilt: bool,
    /// Contact bonds that broke this step.
    pub bonds_broken: usize,
    /// Largest overlap over the smaller radius.
    pub max_overlap_ratio: f64,
}

/// When a disk may sleep and when it must wake ([`Engine::update_sleep`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SleepRule {
    /// A disk is calm while `|v| + |ω| R` is below this (m/s, ≥ 0).
    pub calm_speed: f64,
    /// Calm updates in a row before it sleeps (at least 1 is used).
    pub calm_updates: u32,
    /// A sleeper wakes when the net force on it exceeds this fraction of
    /// its weight (dimensionless, > 0).
    pub wake_imbalance: f64,
}

/// Counters over a run, for reports. Times are wall-clock seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EngineStats {
    /// Neighbour-list builds.
    pub neighbour_builds: u64,
    /// Building neighbour lists (broad phase, history carried over).
    pub broad_phase_seconds: f64,
    /// The contact law over all candidate pairs, and the force hook too
    /// where it ran beside them ([`Engine::step_with_concurrent_hook`] on
    /// more than one thread).
    pub pair_seconds: f64,
    /// Extra force hooks, where they ran after the contacts.
    pub hook_seconds: f64,
    /// The per-particle pass: wall contacts, force sums, local damping, kick and drift.
    pub integrate_seconds: f64,
}

/// Extra forces from another crate (bonds, conduit pushing), computed after
/// the contact forces of each step and added before integration.
pub trait ForceHook {
    /// False for a hook that never adds anything: the engine then skips
    /// the extra buffers.
    const ADDS_FORCES: bool = true;

    /// Add forces (N) and torques (N m) for the state in `view`, into
    /// `force` and `torque` (zeroed by the engine, one entry per particle).
    fn add_forces(&mut self, view: &EngineView<'_>, force: &mut [DVec2], torque: &mut [f64]);

    /// Add this hook's springs and dashpots to the critical-step estimate
    /// ([`Engine::critical_time_step_with`]), per particle: to `omega2` its
    /// part of Gershgorin's bound on the squared eigenfrequency (1/s²), to
    /// `damping_rate` its dashpots over the mobile mass, `Σ c/m` (1/s). The
    /// engine turns the rate into a damping ratio `rate/(2ω)` on the total
    /// `ω`, so that a pure dashpot is limited to `Δt < 2m/c`.
    fn add_stiffness(&self, view: &EngineView<'_>, omega2: &mut [f64], damping_rate: &mut [f64]) {
        let _ = (view, omega2, damping_rate);
    }

    /// Add `Σ x_c ⊗ f_c` (N m) of the forces this hook applied at the last
    /// evaluation, per particle (`x_c` the point of application relative to
    /// the centre), for [`Engine::particle_stress_with`]. The engine divides
    /// by the particle's volume.
    fn add_stress(&self, stress: &mut [[[f64; 2]; 2]]) {
        let _ = stress;
    }

    /// The damping ([`DampingBlock`]) of the dashpots whose forces the last
    /// [`ForceHook::add_forces`] added, one block per particle, if they are
    /// to be integrated implicitly: the engine then kicks the whole force
    /// on a particle with a non-zero block with `(M + 2 Δt D)⁻¹` instead of
    /// `M⁻¹`, and the critical step leaves [`ForceHook::add_stiffness`]'s
    /// damping rate out. `Some` (empty before the first step) for a hook
    /// whose dashpots are implicit; `None` (the default): explicit.
    fn damping(&self) -> Option<&[DampingBlock]> {
        None
    }
}

/// One particle's block of a dashpot network's damping matrix `D`, in its
/// velocity `(vx, vy, ω)`: `Σ c Gᵀ G` over its dashpots, for isotropic
/// dashpots of coefficient `c` on the slip velocity `w = v + ω ℓ + …`
/// (`G = [I | ℓ]`, `ℓ` the lever, [`DampingBlock::add`]), so that
/// `D = [[Σc I, Σcℓ], [Σcℓᵀ, Σc|ℓ|²]]`.
///
/// Explicitly, the dashpots of a network with damping matrix `C` are
/// stable only for `Δt` below about `m/c`. The engine instead kicks a
/// particle with dashpots by `(M + 2Δt D)⁻¹ F`, `F` its whole force and
/// `D` its block of `C`: leapfrog with the mass matrix `M + 2Δt D`, an
/// inertia added along the dashpots in proportion to `c Δt`. Why it is
/// stable: the dashpots alone iterate by `I − Δt (M + 2Δt D)⁻¹ C`, whose
/// eigenvalues lie in `(0, 1]` for any step because `C ≤ 2D` for any such
/// network (for one dashpot, `2(GᵢᵀGᵢ + GⱼᵀGⱼ) − (Gᵢ + Gⱼ)ᵀ(Gᵢ + Gⱼ) =
/// (Gᵢ − Gⱼ)ᵀ(Gᵢ − Gⱼ)`): velocity differences decay without overshoot, and
/// for two disks joined by one dashpot the step is backward Euler's. With
/// a spring `k` beside the dashpot, two disks are stable for
/// `Δt² ω² < 4 (1 + cΔt/m)` (ω² = 2k/m), never less than the spring's own
/// `2/ω`, so the engine's critical step leaves such dashpots out; that
/// bound is exact for a pair, not proven for a network (a run past it is
/// caught as a blow-up). What it costs: where `cΔt/m` is not small, the
/// particle's response along its dashpots is slower than its mass alone
/// would give (a mass scaling there of `1 + 2cΔt/m`); a steady state,
/// where the forces balance, is the explicit one. Kicking only the dashpot
/// force with `(M + 2Δt D)⁻¹` and the rest with `M⁻¹` is not stable: with
/// a spring beside the dashpot, two disks oscillated with a growing
/// amplitude at 30 times the explicit bound and blew up at 100 times it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DampingBlock {
    /// `Σ c` (N s/m): the translational block is `Σc I`.
    pub c: f64,
    /// `Σ c ℓ` (N s): translation against spin.
    pub lever: DVec2,
    /// `Σ c |ℓ|²` (N m s): spin.
    pub lever2: f64,
}

impl DampingBlock {
    /// Add a dashpot of coefficient `c` (N s/m, ≥ 0) acting on the slip
    /// velocity `v + ω ℓ` of this particle (plus the other end's terms),
    /// `lever` = `ℓ` (m): for a dashpot at a contact point, the tangent
    /// times the lever arm, signed as the slip velocity sees the spin.
    pub fn add(&mut self, c: f64, lever: DVec2) {
        self.c += c;
        self.lever += c * lever;
        self.lever2 += c * lever.length_squared();
    }

    /// The accelerations `(M + 2h D)⁻¹ F` for a particle of inverse mass
    /// `inv_mass` (1/kg) and inverse moment of inertia `inv_inertia`
    /// (1/(kg m²)), given `M⁻¹ F` as `accel` (m/s²) and `spin` (1/s²), `h`
    /// the kick (s): `(I + 2h M⁻¹ D) a = M⁻¹ F` solved by eliminating the
    /// translation, so that a particle of infinite mass (inverse 0) keeps
    /// its acceleration.
    ///
    /// ```
    /// use dome_contact::{glam::DVec2, DampingBlock};
    /// // Two dashpots on a 2 kg disk (moment of inertia 1 kg m²), kicked
    /// // for 0.1 s.
    /// let mut block = DampingBlock::default();
    /// block.add(10.0, DVec2::new(0.0, 0.5));
    /// block.add(4.0, DVec2::new(-0.3, 0.2));
    /// let (f, t) = (DVec2::new(3.0, -4.0), 0.7);
    /// let (a, w) = block.kick_accelerations(f / 2.0, t / 1.0, 0.5, 1.0, 0.1);
    /// // (M + 2h D)(a, w) gives back the force and torque.
    /// let h2 = 2.0 * 0.1;
    /// let back = 2.0 * a + h2 * (block.c * a + block.lever * w);
    /// let back_t = 1.0 * w + h2 * (block.lever.dot(a) + block.lever2 * w);
    /// assert!((back - f).length() < 1e-12 && (back_t - t).abs() < 1e-12);
    /// ```
    #[inline]
    pub fn kick_accelerations(
        &self,
        accel: DVec2,
        spin: f64,
        inv_mass: f64,
        inv_inertia: f64,
        h: f64,
    ) -> (DVec2, f64) {
        let (tm, ti) = (2.0 * h * inv_mass, 2.0 * h * inv_inertia);
        // Translation rows: α a + tm ℓ w = accel, α = 1 + tm Σc.
        let inv_alpha = 1.0 / (1.0 + tm * self.c);
        // Spin row: ti ℓ·a + (1 + ti Σc|ℓ|²) w = spin; a eliminated.
        let schur = 1.0 + ti * (self.lever2 - tm * self.lever.length_squared() * inv_alpha);
        let w = (spin - ti * self.lever.dot(accel) * inv_alpha) / schur;
        ((accel - tm * w * self.lever) * inv_alpha, w)
    }
}

/// No extra forces.
impl ForceHook for () {
    const ADDS_FORCES: bool = false;
    fn add_forces(&mut self, _: &EngineView<'_>, _: &mut [DVec2], _: &mut [f64]) {}
}

/// What a [`ForceHook`] may read.
#[derive(Debug, Clone, Copy)]
pub struct EngineView<'a> {
    /// Particle state at the force evaluation.
    pub bodies: &'a [Body],
    /// Masses (kg), per particle.
    pub mass: &'a [f64],
    /// Inverse moments of inertia (1/(kg m²)), per particle: a solid
    /// disk's `2/(m R²)` unless scaled ([`ParticleSpec::with_rotational_inertia`]).
    pub inv_inertia: &'a [f64],
    /// Candidate pairs `(i, j)` of the neighbour list, `i < j`, sorted, as `(i << 32) | j`.
    pub pair_keys: &'a [u64],
    /// Changes whenever `pair_keys` or a particle's material may have
    /// changed (a hook may cache what it derives from them until then). Not
    /// kept in checkpoints: caches restart with the engine.
    pub pair_list_version: u64,
    /// Simulated time (s).
    pub time: f64,
    /// The step (s) over which the velocities the bodies hold moved them to
    /// their positions: an incremental spring grows by `k v time_step`.
    /// The last step's length, which is the step about to be taken unless
    /// the step was changed between them; 0 on the first step, before
    /// anything has moved.
    pub time_step: f64,
    /// The engine's x period (m), if periodic ([`EngineConfig::period_x`]).
    pub period_x: Option<f64>,
}

impl EngineView<'_> {
    /// The vector from particle `i`'s centre to particle `j`'s (m), by the
    /// nearest periodic image: what every pair law must use.
    #[inline]
    pub fn separation(&self, i: usize, j: usize) -> DVec2 {
        separation(
            self.period_x,
            self.bodies[i].position,
            self.bodies[j].position,
        )
    }
}

/// The soft-particle engine: particles, walls, contact model, neighbour list.
#[derive(Debug, Clone)]
pub struct Engine {
    config: EngineConfig,
    model: ContactModel,
    laws: Vec<LawCoefficients>,
    particles: Particles,
    walls: Vec<Wall>,
    segments: Vec<Segment>,
    broad: BroadPhase,
    list: NeighbourList,
    history: Vec<ContactHistory>,
    wall_history: Vec<ContactHistory>,
    pair_force: Vec<PairForce>,
    wall_force: Vec<PairForce>,
    /// Each particle's pair sums from its own part's pairs, scattered by
    /// the pair loop on large systems without sleepers (else empty, and
    /// the per-particle pass gathers them from `pair_force`).
    pair_sum: Vec<PairForce>,
    extra_force: Vec<DVec2>,
    extra_torque: Vec<f64>,
    list_stale: bool,
    /// See [`EngineView::pair_list_version`].
    pair_list_version: u64,
    /// The pair-force buffer belongs to the current neighbour list.
    forces_valid: bool,
    dt: Option<f64>,
    /// The length of the last step taken (s; 0 before the first, when
    /// nothing has moved): the velocities the bodies hold moved them over
    /// it to where they are, so incremental springs grow by `k v` times it
    /// (it differs from the step about to be taken when the step is
    /// changed between steps, an adaptive step).
    last_step: f64,
    time: f64,
    steps: u64,
    stats: EngineStats,
    energy_last: f64,
    energy_doublings: u32,
}

/// An engine as a checkpoint stores it: everything but caches (the broad
/// phase's trees and grid, the hot-loop law table, the force buffers),
/// which are rebuilt on load. Resuming gives bit-identical steps: the
/// neighbour list, contact histories (with their `loaded` flags), the step
/// and the blow-up counters are all kept.
#[derive(Serialize)]
struct EngineStateRef<'a> {
    config: &'a EngineConfig,
    model: &'a ContactModel,
    particles: &'a Particles,
    walls: &'a [Wall],
    segments: &'a [Segment],
    list: &'a NeighbourList,
    history: &'a [ContactHistory],
    wall_history: &'a [ContactHistory],
    pair_force: &'a [PairForce],
    wall_force: &'a [PairForce],
    list_stale: bool,
    dt: Option<f64>,
    last_step: f64,
    time: f64,
    steps: u64,
    stats: EngineStats,
    energy_last: f64,
    energy_doublings: u32,
}

/// The owned form of [`EngineStateRef`]; `L` the last step's length's
/// form: `f64`, or `()` (nothing, in postcard) for a state written before
/// the engine kept it ([`read_engines_without_last_step`]).
#[derive(Deserialize)]
struct EngineState<L> {
    config: EngineConfig,
    model: ContactModel,
    particles: Particles,
    walls: Vec<Wall>,
    segments: Vec<Segment>,
    list: NeighbourList,
    history: Vec<ContactHistory>,
    wall_history: Vec<ContactHistory>,
    pair_force: Vec<PairForce>,
    wall_force: Vec<PairForce>,
    list_stale: bool,
    dt: Option<f64>,
    last_step: L,
    time: f64,
    steps: u64,
    stats: EngineStats,
    energy_last: f64,
    energy_doublings: u32,
}

/// The last step's length as a state holds it.
trait LastStep {
    /// The length (s) for a state of step `dt` after `steps` steps.
    fn length(self, dt: Option<f64>, steps: u64) -> f64;
}

impl LastStep for f64 {
    fn length(self, _: Option<f64>, _: u64) -> f64 {
        self
    }
}

/// Not kept (before session 36): the step in force, which was the last
/// step's unless the step was set again after it (an adaptive step's
/// check); 0 before the first step.
impl LastStep for () {
    fn length(self, dt: Option<f64>, steps: u64) -> f64 {
        if steps == 0 {
            0.0
        } else {
            dt.unwrap_or(0.0)
        }
    }
}

thread_local! {
    /// Set while [`read_engines_without_last_step`] runs its reader.
    static WITHOUT_LAST_STEP: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Run `read`, in which every [`Engine`] deserialized is read in the layout
/// of before session 36, which did not keep the last step's length (a
/// dome-sim checkpoint of format 5): it is taken to be the step in force,
/// exact for a constant step. Serde hands a deserializer no context, so
/// the layout is told to the engines read on this thread, for the length
/// of `read` (a panic in it included).
pub fn read_engines_without_last_step<R>(read: impl FnOnce() -> R) -> R {
    struct Reset(bool);
    impl Drop for Reset {
        fn drop(&mut self) {
            WITHOUT_LAST_STEP.with(|flag| flag.set(self.0));
        }
    }
    let _reset = Reset(WITHOUT_LAST_STEP.with(|flag| flag.replace(true)));
    read()
}

impl Serialize for Engine {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        EngineStateRef {
            config: &self.config,
            model: &self.model,
            particles: &self.particles,
            walls: &self.walls,
            segments: &self.segments,
            list: &self.list,
            history: &self.history,
            wall_history: &self.wall_history,
            pair_force: &self.pair_force,
            wall_force: &self.wall_force,
            list_stale: self.list_stale,
            dt: self.dt,
            last_step: self.last_step,
            time: self.time,
            steps: self.steps,
            // Wall-clock timers would make two checkpoints of the same
            // state differ: a resumed run's timers start again at zero.
            stats: EngineStats {
                neighbour_builds: self.stats.neighbour_builds,
                ..EngineStats::default()
            },
            energy_last: self.energy_last,
            energy_doublings: self.energy_doublings,
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Engine {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        if WITHOUT_LAST_STEP.with(std::cell::Cell::get) {
            Self::from_state(EngineState::<()>::deserialize(deserializer)?)
        } else {
            Self::from_state(EngineState::<f64>::deserialize(deserializer)?)
        }
    }
}

impl Engine {
    /// The engine of a checkpoint's state, checked for consistency.
    fn from_state<L: LastStep, E: serde::de::Error>(mut s: EngineState<L>) -> Result<Self, E> {
        let last_step = s.last_step.length(s.dt, s.steps);
        // The count the loops choose their variant by, from the flags
        // themselves (a damaged count must not leave sleepers integrated).
        s.particles.sleeping = s.particles.body.iter().filter(|b| b.asleep).count();
        s.config.validate().map_err(E::custom)?;
        let n = s.particles.len();
        let consistent = s.history.len() == s.list.keys.len()
            && s.wall_history.len() == s.list.wall_keys.len()
            && s.pair_force.len() == s.list.keys.len()
            && s.wall_force.len() == s.list.wall_keys.len()
            && (s.list_stale
                || (s.list.row_start.len() == n + 1
                    && s.list.col_start.len() == n + 1
                    && s.list.wall_start.len() == n + 1
                    && s.list.position_at_build.len() == n))
            && s.model.materials() > 0;
        if !consistent {
            return Err(E::custom(
                "engine state is inconsistent (histories or indices do not match the lists)",
            ));
        }
        if !(last_step.is_finite() && last_step >= 0.0) {
            return Err(E::custom(format!(
                "engine state is inconsistent (last step {last_step} s)"
            )));
        }
        if !s.list_stale {
            // Indexed again from the keys, not trusted from the file: the
            // parts suit this build's thread count, and damaged indices
            // cannot send the passes out of bounds.
            if !s.list.keys_are_valid(n, s.segments.len()) {
                return Err(E::custom(
                    "engine state is inconsistent (neighbour keys unsorted or out of range)",
                ));
            }
            s.list.index(n);
        }
        let mut broad = BroadPhase::default();
        broad.invalidate_walls();
        Ok(Self {
            laws: s.model.coefficient_table(),
            // Sleepers' contacts keep their forces: the slots are state.
            pair_force: s.pair_force,
            wall_force: s.wall_force,
            config: s.config,
            model: s.model,
            particles: s.particles,
            walls: s.walls,
            segments: s.segments,
            broad,
            list: s.list,
            history: s.history,
            wall_history: s.wall_history,
            pair_sum: Vec::new(),
            extra_force: Vec::new(),
            extra_torque: Vec::new(),
            list_stale: s.list_stale,
            pair_list_version: 0,
            forces_valid: false,
            dt: s.dt,
            last_step,
            time: s.time,
            steps: s.steps,
            stats: s.stats,
            energy_last: s.energy_last,
            energy_doublings: s.energy_doublings,
        })
    }

    /// An empty engine.
    pub fn new(config: EngineConfig, model: ContactModel) -> Result<Self, ContactError> {
        config.validate()?;
        Ok(Self {
            laws: model.coefficient_table(),
            config,
            model,
            particles: Particles::default(),
            walls: Vec::new(),
            segments: Vec::new(),
            broad: BroadPhase::default(),
            list: NeighbourList::default(),
            history: Vec::new(),
            wall_history: Vec::new(),
            pair_force: Vec::new(),
            wall_force: Vec::new(),
            pair_sum: Vec::new(),
            extra_force: Vec::new(),
            extra_torque: Vec::new(),
            list_stale: true,
            pair_list_version: 0,
            forces_valid: false,
            dt: None,
            last_step: 0.0,
            time: 0.0,
            steps: 0,
            stats: EngineStats::default(),
            energy_last: 0.0,
            energy_doublings: 0,
        })
    }

    /// The settings.
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }
    /// The contact model.
    pub fn model(&self) -> &ContactModel {
        &self.model
    }
    /// The particles.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    /// The particles, for setting velocities, loads and fixity.
    pub fn particles_mut(&mut self) -> &mut Particles {
        &mut self.particles
    }
    /// The walls, in the order added.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }
    /// Give segment `segment` of wall `wall` (the one from its vertex
    /// `segment` to the next) its own material: a polyline whose parts are
    /// of different rock (a conduit's walls and the floor around its vent).
    /// Refused, and nothing changed, for a wall or segment that does not
    /// exist or a material the contact model lacks. Its contacts follow the
    /// new law from the next step on; the step is resolved again then.
    ///
    /// ```
    /// use dome_contact::{glam::DVec2, ContactLaw, ContactModel, Engine, EngineConfig, Wall};
    ///
    /// let mut engine = Engine::new(EngineConfig::default(), ContactModel::new(2, ContactLaw::default()).unwrap()).unwrap();
    /// let corner = vec![DVec2::new(-5.0, 0.0), DVec2::ZERO, DVec2::new(0.0, -5.0)];
    /// engine.add_wall(Wall::polyline(corner, 0)).unwrap();
    /// engine.set_segment_material(0, 1, 1).unwrap();
    /// assert_eq!(engine.segment_material(0, 0), Some(0));
    /// assert_eq!(engine.segment_material(0, 1), Some(1));
    /// assert!(engine.set_segment_material(0, 2, 1).is_err());
    /// assert!(engine.set_segment_material(0, 0, 2).is_err());
    /// ```
    pub fn set_segment_material(
        &mut self,
        wall: usize,
        segment: usize,
        material: u16,
    ) -> Result<(), ContactError> {
        self.model
            .check_material("wall.material", material as usize)?;
        if wall >= self.walls.len() {
            return Err(ContactError::InvalidWall {
                wall,
                reason: "no such wall",
            });
        }
        let Some(k) = self.segment_index(wall, segment) else {
            return Err(ContactError::InvalidWall {
                wall,
                reason: "no such segment: a wall of n vertices has n - 1",
            });
        };
        self.segments[k].material = material;
        self.dt = None;
        Ok(())
    }

    /// The material of segment `segment` of wall `wall`
    /// ([`Engine::set_segment_material`]), or `None` if there is no such
    /// segment.
    pub fn segment_material(&self, wall: usize, segment: usize) -> Option<u16> {
        self.segment_index(wall, segment)
            .map(|k| self.segments[k].material)
    }

    /// Where segment `segment` of wall `wall` sits among all the walls'
    /// segments (they are stored in the order the walls were added).
    fn segment_index(&self, wall: usize, segment: usize) -> Option<usize> {
        let w = self.walls.get(wall)?;
        if segment + 1 >= w.vertices.len() {
            return None;
        }
        let first: usize = self.walls[..wall]
            .iter()
            .map(|w| w.vertices.len() - 1)
            .sum();
        Some(first + segment)
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Run counters.
    pub fn stats(&self) -> EngineStats {
        self.stats
    }
    /// The time step in use (s), once resolved by the first step or
    /// [`Self::resolve_time_step`].
    pub fn time_step(&self) -> Option<f64> {
        self.dt
    }
    /// Candidate pairs of the neighbour list as `(i, j)`, `i < j`, sorted.
    pub fn neighbour_pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.list.keys.iter().map(|&k| unpack(k))
    }
    /// Candidate particle–segment contacts `(particle, segment)`; segments are
    /// numbered through the walls in order.
    pub fn wall_candidates(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.list.wall_keys.iter().map(|&k| unpack(k))
    }
    /// History of each candidate pair, aligned with [`Self::neighbour_pairs`].
    pub fn contact_history(&self) -> &[ContactHistory] {
        &self.history
    }
    /// Pairs and particle–wall contacts that touch (or are bonded) now.
    pub fn touching_contacts(&self) -> usize {
        let b = &self.particles.body;
        let period = self.config.period_x;
        let pairs = self
            .list
            .keys
            .iter()
            .zip(&self.history)
            .filter(|(&k, h)| {
                let (i, j) = unpack(k);
                let reach = b[i].radius + b[j].radius;
                h.bonded
                    || separation(period, b[i].position, b[j].position).length_squared()
                        < reach * reach
            })
            .count();
        let walls = self
            .list
            .wall_keys
            .iter()
            .filter(|&&k| {
                let (i, s) = unpack(k);
                self.segments[s]
                    .closest_point(b[i].position)
                    .is_some_and(|c| (c - b[i].position).length_squared() < b[i].radius.powi(2))
            })
            .count();
        pairs + walls
    }

    /// History of each particle–wall candidate, aligned with [`Self::wall_candidates`].
    pub fn wall_contact_history(&self) -> &[ContactHistory] {
        &self.wall_history
    }

    /// Number of intact contact bonds.
    pub fn bond_count(&self) -> usize {
        self.history.iter().filter(|h| h.bonded).count()
            + self.wall_history.iter().filter(|h| h.bonded).count()
    }

    /// Add a disk; returns its index. Refused if a parameter is invalid, or
    /// if the disk is so light and stiffly contacted that the step in use
    /// would be unstable for it.
    pub fn add_particle(&mut self, spec: ParticleSpec) -> Result<usize, ContactError> {
        self.add_particle_heavier(spec, 1.0)
    }

    /// [`Engine::add_particle`] with the disk made `factor` times heavier,
    /// its weight kept as [`Engine::scale_particle_inertia`] keeps it,
    /// before the step in use is checked for it: a disk fed into a model
    /// whose step a local mass scaling holds above the disk's own limit at
    /// its own mass. The step in use is kept.
    ///
    /// ```
    /// use dome_contact::{glam::DVec2, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec, TimeStep};
    ///
    /// let config = EngineConfig { time_step: TimeStep::Fraction(0.9), ..EngineConfig::default() };
    /// let mut engine = Engine::new(config, ContactModel::uniform(ContactLaw::default()).unwrap()).unwrap();
    /// engine.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0)).unwrap();
    /// engine.scale_particle_inertia(0, 4.0).unwrap();
    /// let dt = engine.resolve_time_step().unwrap();
    /// // A twin at its own mass is refused at this step, four times heavier it enters.
    /// let twin = ParticleSpec::new(DVec2::new(5.0, 0.0), 1.0, 2500.0);
    /// assert!(engine.add_particle(twin).is_err());
    /// let i = engine.add_particle_heavier(twin, 4.0).unwrap();
    /// assert_eq!(engine.time_step(), Some(dt));
    /// let p = engine.particles();
    /// let weight = p.mass()[i] * engine.config().gravity + p.external_force(i);
    /// assert!((weight - p.mass()[0] / 4.0 * engine.config().gravity).length() < 1e-9);
    /// ```
    pub fn add_particle_heavier(
        &mut self,
        spec: ParticleSpec,
        factor: f64,
    ) -> Result<usize, ContactError> {
        spec.validate()?;
        positive("add_particle_heavier.factor", factor)?;
        self.model
            .check_material("particle.material", spec.material as usize)?;
        if let Some(period) = self.config.period_x {
            let reach = 2.0 * spec.radius + self.config.skin + self.config.interaction_range;
            if period <= 2.0 * reach {
                return Err(ContactError::InvalidValue {
                    field: "config.period_x",
                    value: period,
                    allowed: "> 2 (2 R + skin + interaction_range) for every disk R",
                });
            }
        }
        let i = self.particles.push(&spec, self.config.thickness);
        if factor != 1.0 {
            self.particles
                .scale_inertia_keeping_weight(i, factor, self.config.gravity);
        }
        if let Some(dt) = self.dt {
            let critical = self.lone_critical_step(i, 0.0, 0.0, false);
            if !matches!(self.config.time_step, TimeStep::Unchecked(_))
                && dt > self.config.max_step_fraction * critical
            {
                let keep: Vec<bool> = (0..self.particles.len()).map(|k| k != i).collect();
                self.particles.retain(&keep);
                return Err(ContactError::UnstableTimeStep {
                    requested: dt,
                    critical,
                    fraction: dt / critical,
                    max_fraction: self.config.max_step_fraction,
                });
            }
        }
        self.list_stale = true;
        self.forces_valid = false;
        Ok(i)
    }

    /// Add a rigid wall; returns its index.
    pub fn add_wall(&mut self, wall: Wall) -> Result<usize, ContactError> {
        let w = self.walls.len();
        if self.config.period_x.is_some() {
            return Err(ContactError::InvalidWall {
                wall: w,
                reason: "a periodic engine takes no walls (they have no periodic images): \
                         bound it with fixed particles",
            });
        }
        if wall.vertices.len() < 2 {
            return Err(ContactError::InvalidWall {
                wall: w,
                reason: "a wall needs at least two vertices",
            });
        }
        for v in &wall.vertices {
            finite("wall.vertex.x", v.x)?;
            finite("wall.vertex.y", v.y)?;
        }
        if wall.vertices.windows(2).any(|p| p[0] == p[1]) {
            return Err(ContactError::InvalidWall {
                wall: w,
                reason: "two consecutive vertices coincide (zero-length segment)",
            });
        }
        self.model
            .check_material("wall.material", wall.material as usize)?;
        let n = wall.vertices.len() - 1;
        for s in 0..n {
            let prev_edge = if s > 0 {
                wall.vertices[s] - wall.vertices[s - 1]
            } else {
                DVec2::ZERO
            };
            self.segments.push(Segment::new(
                wall.vertices[s],
                wall.vertices[s + 1],
                wall.material,
                s + 1 < n,
                prev_edge,
            ));
        }
        self.walls.push(wall);
        self.broad.invalidate_walls();
        self.list_stale = true;
        self.forces_valid = false;
        Ok(w)
    }

    /// Remove the particles for which `remove(index, body)` is true. Their
    /// contacts go with them; the others keep their history.
    pub fn remove_particles(&mut self, mut remove: impl FnMut(usize, &Body) -> bool) -> usize {
        let n = self.particles.len();
        let keep: Vec<bool> = (0..n)
            .map(|i| !remove(i, &self.particles.body[i]))
            .collect();
        let removed = keep.iter().filter(|k| !**k).count();
        if removed == 0 {
            return 0;
        }
        let mut new_index = vec![u32::MAX; n];
        let mut k = 0u32;
        for i in 0..n {
            if keep[i] {
                new_index[i] = k;
                k += 1;
            }
        }
        let remap = |keys: &mut Vec<u64>,
                     hist: &mut Vec<ContactHistory>,
                     force: &mut Vec<PairForce>,
                     both: bool| {
            let mut kept: Vec<(u64, ContactHistory, PairForce)> = keys
                .iter()
                .zip(hist.iter())
                .zip(force.iter())
                .filter_map(|((&key, &h), &f)| {
                    let (a, b) = unpack(key);
                    let a = new_index[a];
                    let b = if both { new_index[b] } else { b as u32 };
                    (a != u32::MAX && b != u32::MAX).then(|| (pack(a as usize, b as usize), h, f))
                })
                .collect();
            kept.sort_unstable_by_key(|e| e.0);
            *keys = kept.iter().map(|e| e.0).collect();
            *hist = kept.iter().map(|e| e.1).collect();
            *force = kept.iter().map(|e| e.2).collect();
        };
        remap(
            &mut self.list.keys,
            &mut self.history,
            &mut self.pair_force,
            true,
        );
        remap(
            &mut self.list.wall_keys,
            &mut self.wall_history,
            &mut self.wall_force,
            false,
        );
        self.particles.retain(&keep);
        self.list_stale = true;
        self.forces_valid = false;
        removed
    }

    /// Apply `rule` once (call it at regular intervals). First the
    /// sleepers on which the net force of the last step, contacts and
    /// weight, exceeds `rule.wake_imbalance` of their weight are woken: a
    /// sleeper is held by a constraint, and that force is what the
    /// constraint carries. (Right after particles were added or removed
    /// there are no such forces, and the wake-up waits for the next call.)
    /// Then each free disk that `eligible` admits counts a calm update
    /// while `|v| + |ω| R` is below `rule.calm_speed`, and falls asleep
    /// after `rule.calm_updates` in a row ([`Particles::sleep`]).
    ///
    /// `calm` holds the counts, one per particle (resized here); the
    /// caller keeps it with its other per-particle state, through removals
    /// and checkpoints.
    pub fn update_sleep(
        &mut self,
        rule: SleepRule,
        calm: &mut Vec<u32>,
        eligible: impl Fn(&Body) -> bool,
    ) -> Result<(), ContactError> {
        non_negative("sleep.calm_speed", rule.calm_speed)?;
        positive("sleep.wake_imbalance", rule.wake_imbalance)?;
        calm.resize(self.particles.len(), 0);
        if self.particles.sleeping() > 0 {
            if let Some((force, _)) = self.forces() {
                let g = self.config.gravity.length();
                let p = &self.particles;
                let wake: Vec<usize> = (0..p.len())
                    .filter(|&i| {
                        p.body[i].asleep && force[i].length() > rule.wake_imbalance * p.mass[i] * g
                    })
                    .collect();
                for i in wake {
                    self.particles.wake(i)?;
                    calm[i] = 0;
                }
            }
        }
        let mut fall_asleep = Vec::new();
        for (i, (b, calm)) in self.particles.body.iter().zip(calm.iter_mut()).enumerate() {
            if b.asleep || b.fixity.translation || b.fixity.rotation || !eligible(b) {
                continue;
            }
            if b.velocity.length() + b.angular_velocity.abs() * b.radius < rule.calm_speed {
                *calm += 1;
                if *calm >= rule.calm_updates.max(1) {
                    fall_asleep.push(i);
                }
            } else {
                *calm = 0;
            }
        }
        for i in fall_asleep {
            self.particles.sleep(i)?;
        }
        Ok(())
    }

    /// Change how the time step is chosen; it is resolved again (and
    /// checked) at the next step. The scheme stays second order across the
    /// change (the module's docs: the kick spans half of each step, the
    /// springs grow over the step taken).
    pub fn set_time_step(&mut self, time_step: TimeStep) -> Result<(), ContactError> {
        let config = EngineConfig {
            time_step,
            ..self.config
        };
        config.validate()?;
        self.config = config;
        self.dt = None;
        Ok(())
    }

    /// Change the mass scaling by `factor`: every mass and moment of
    /// inertia times `factor`, gravity over it, so that weights, contact
    /// forces and stresses are unchanged and only inertia grows (or
    /// shrinks). Velocities are kept. The step is resolved again at the
    /// next step (the critical step grows as `√factor`); with a
    /// [`TimeStep::Fixed`] step that check may refuse it.
    ///
    /// ```
    /// use dome_contact::{glam::DVec2, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec};
    ///
    /// let mut engine = Engine::new(EngineConfig::default(), ContactModel::uniform(ContactLaw::default()).unwrap()).unwrap();
    /// engine.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0)).unwrap();
    /// let weight = engine.particles().mass()[0] * engine.config().gravity;
    /// engine.scale_inertia(100.0).unwrap();
    /// assert_eq!(engine.particles().mass()[0] * engine.config().gravity, weight);
    /// assert!(engine.scale_inertia(-1.0).is_err());
    /// ```
    pub fn scale_inertia(&mut self, factor: f64) -> Result<(), ContactError> {
        positive("scale_inertia.factor", factor)?;
        let config = EngineConfig {
            gravity: self.config.gravity / factor,
            ..self.config
        };
        config.validate()?;
        self.config = config;
        let p = &mut self.particles;
        for ((body, mass), inv_inertia) in
            p.body.iter_mut().zip(&mut p.mass).zip(&mut p.inv_inertia)
        {
            *mass *= factor;
            body.inv_mass /= factor;
            *inv_inertia /= factor;
        }
        self.dt = None;
        Ok(())
    }

    /// Multiply every disk's moment of inertia by `factor` (rotational
    /// inertia scaling; masses unchanged): [`ParticleSpec::with_rotational_inertia`]
    /// for the disks already in. Spins are kept. The step is resolved again
    /// at the next step; with a [`TimeStep::Fixed`] step that check may
    /// refuse it.
    ///
    /// ```
    /// use dome_contact::{glam::DVec2, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec};
    ///
    /// let mut engine = Engine::new(EngineConfig::default(), ContactModel::uniform(ContactLaw::default()).unwrap()).unwrap();
    /// engine.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0)).unwrap();
    /// let solid = engine.particles().inertia(0);
    /// engine.scale_rotational_inertia(4.0).unwrap();
    /// assert!((engine.particles().inertia(0) / solid - 4.0).abs() < 1e-12);
    /// assert!(engine.scale_rotational_inertia(0.0).is_err());
    /// ```
    pub fn scale_rotational_inertia(&mut self, factor: f64) -> Result<(), ContactError> {
        positive("scale_rotational_inertia.factor", factor)?;
        for inv_inertia in &mut self.particles.inv_inertia {
            *inv_inertia /= factor;
        }
        self.dt = None;
        Ok(())
    }

    /// Local mass scaling: particle `i`'s mass and moment of inertia times
    /// `factor`, its weight kept. The weight of the added mass is carried by
    /// an opposing external force, `m (1 − factor) g` added to the
    /// particle's ([`Particles::external_force`]), so contact forces at rest
    /// and stresses are unchanged; only the disk's inertia grows (a free
    /// fall goes at `g / factor`) and with it its own stable step, as
    /// `√factor`. Velocities are kept. A later [`Engine::scale_inertia`]
    /// keeps both weights, the external force included. The step is
    /// resolved again at the next step.
    ///
    /// ```
    /// use dome_contact::{glam::DVec2, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec};
    ///
    /// let mut engine = Engine::new(EngineConfig::default(), ContactModel::uniform(ContactLaw::default()).unwrap()).unwrap();
    /// engine.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0)).unwrap();
    /// let weight = engine.particles().mass()[0] * engine.config().gravity;
    /// engine.scale_particle_inertia(0, 1.5).unwrap();
    /// let p = engine.particles();
    /// let kept = p.mass()[0] * engine.config().gravity + p.external_force(0);
    /// assert!((kept - weight).length() < 1e-12 * weight.length());
    /// assert!(engine.scale_particle_inertia(0, f64::NAN).is_err());
    /// assert!(engine.scale_particle_inertia(1, 2.0).is_err());
    /// ```
    pub fn scale_particle_inertia(&mut self, i: usize, factor: f64) -> Result<(), ContactError> {
        self.particles.check_index(i)?;
        positive("scale_particle_inertia.factor", factor)?;
        self.particles
            .scale_inertia_keeping_weight(i, factor, self.config.gravity);
        self.dt = None;
        Ok(())
    }

    /// Give particle `i` another material (a phase change): its contacts
    /// follow the new material's laws from the next step on. Refused, and
    /// nothing changed, if the new material's laws make the step in use
    /// unstable for the particle (as [`Engine::add_particle`] checks).
    pub fn set_material(&mut self, i: usize, material: u16) -> Result<(), ContactError> {
        self.particles.check_index(i)?;
        if material as usize >= self.model.materials() {
            return Err(ContactError::UnknownMaterial {
                field: "material",
                index: material as usize,
                count: self.model.materials(),
            });
        }
        let old = std::mem::replace(&mut self.particles.body[i].material, material);
        self.pair_list_version += 1;
        if let Some(dt) = self.dt {
            let critical = self.lone_critical_step(i, 0.0, 0.0, false);
            if !matches!(self.config.time_step, TimeStep::Unchecked(_))
                && dt > self.config.max_step_fraction * critical
            {
                self.particles.body[i].material = old;
                return Err(ContactError::UnstableTimeStep {
                    requested: dt,
                    critical,
                    fraction: dt / critical,
                    max_fraction: self.config.max_step_fraction,
                });
            }
        }
        Ok(())
    }

    /// Bond every pair (and particle–wall contact) that touches now, or is
    /// within `gap` (m), where the contact law allows a bond. Returns the
    /// number of bonds made.
    pub fn bond_touching_pairs(&mut self, gap: f64) -> Result<usize, ContactError> {
        non_negative("gap", gap)?;
        self.ensure_neighbours();
        let bodies = &self.particles.body;
        let nm = self.model.materials();
        let mut made = 0;
        for (k, &key) in self.list.keys.iter().enumerate() {
            let (i, j) = unpack(key);
            let (p, q) = (&bodies[i], &bodies[j]);
            let law = &self.laws[p.material as usize * nm + q.material as usize];
            let d = separation(self.config.period_x, p.position, q.position).length()
                - p.radius
                - q.radius;
            if law.bondable && d <= gap && !self.history[k].bonded {
                self.history[k].bonded = true;
                made += 1;
            }
        }
        for (k, &key) in self.list.wall_keys.iter().enumerate() {
            let (i, s) = unpack(key);
            let p = &bodies[i];
            let seg = &self.segments[s];
            let law = &self.laws[p.material as usize * nm + seg.material as usize];
            if law.bondable
                && seg.distance(p.position) - p.radius <= gap
                && !self.wall_history[k].bonded
            {
                self.wall_history[k].bonded = true;
                made += 1;
            }
        }
        Ok(made)
    }

    /// Estimate of the critical time step (s) for the current contacts.
    ///
    /// Per particle, a block form of Gershgorin's bound on the largest
    /// eigenvalue of the mass-normalised stiffness, with each disk's three
    /// degrees of freedom (x, y and the rotation, scaled by `√I`) kept
    /// together: `ω_i² ≤ λ_max(D_i) + Σ_c k_c/√(m_i m_j)`, where `D_i` is the
    /// disk's own 3 × 3 block (each contact's normal spring along `n/√m_i`,
    /// its shear spring along `(t/√m_i, R_i/√I_i)`) and `k_c = max(k_n, 3 k_s)`
    /// the norm of a contact's coupling block (a disk's contact point is three
    /// times as mobile tangentially as its centre, `1/m + R²/I = 3/m`). Walls
    /// add to `D_i` only. The block's largest eigenvalue is below the plain
    /// row sum `Σ_c k_c/m_i` as soon as a disk's contacts point different
    /// ways (by 1.1 × in the step on a dense talus); for one contact it is the
    /// same. A particle without contacts counts one contact with a twin of
    /// itself.
    ///
    /// Then `Δt_crit = min_i (2/ω'_i)(√(1+ζ'²) − ζ')` with `ω'² = (1+α) ω_i²`
    /// and `ζ' = √(1+α) ζ`: `ζ` the largest normal damping ratio of its
    /// contacts, `α` the local damping ([`EngineConfig::local_damping`]). In
    /// the mode that limits central differences every velocity component
    /// flips sign each step against its force, so `F − α|F| sign(v)` is
    /// `(1+α) F` there: local damping stiffens the fastest mode by `1 + α`
    /// and lowers the stable step by `√(1+α)` (1.30 × at the default 0.7).
    /// Exact for two equal disks, a disk on a wall and a chain between walls
    /// (`tests/stability.rs`, with and without local damping).
    pub fn critical_time_step(&mut self) -> f64 {
        self.critical_time_step_with(&())
    }

    /// Each disk's stiffness and damping, and the cheap lower bound of its
    /// limit, for the estimates below.
    fn disk_limits<H: ForceHook>(&mut self, hook: &H) -> DiskLimits {
        self.ensure_neighbours();
        let n = self.particles.len();
        let bodies = &self.particles.body;
        let mass = &self.particles.mass;
        let inv_inertia = &self.particles.inv_inertia;
        let mut own = vec![StiffnessBlock::default(); n];
        let mut coupling = vec![0.0f64; n];
        let mut zeta = vec![0.0f64; n];
        let mut touched = vec![false; n];
        // Per disk once, not per contact: `1/√m` and `R/√I`.
        let scale: Vec<(f64, f64)> = bodies
            .iter()
            .zip(mass)
            .zip(inv_inertia)
            .map(|((b, &m), &ii)| (1.0 / m.sqrt(), b.radius * ii.sqrt()))
            .collect();
        // A disk's mass-normalised displacements of a contact point, per unit
        // normal and shear stretch: `n/√m` and `(t/√m, R/√I)`.
        let arms = |i: usize, n: DVec2| {
            let (sm, spin) = scale[i];
            let t = n.perp();
            ([n.x * sm, n.y * sm, 0.0], [t.x * sm, t.y * sm, spin])
        };
        for &key in &self.list.keys {
            let (i, j) = unpack(key);
            let (p, q) = (&bodies[i], &bodies[j]);
            let reach = p.radius + q.radius;
            let d = separation(self.config.period_x, p.position, q.position);
            let r2 = d.length_squared();
            if r2 >= reach * reach {
                continue;
            }
            let law = self.model.law(p.material as usize, q.material as usize);
            let (kn, ks) = (law.normal_stiffness, law.shear_stiffness);
            // Coincident centres: any direction bounds as well as another.
            let normal = if r2 > 0.0 { d / r2.sqrt() } else { DVec2::X };
            for (k, sign) in [(i, 1.0), (j, -1.0)] {
                let (along, across) = arms(k, sign * normal);
                own[k].add(along, kn);
                own[k].add(across, ks);
            }
            let (tan_i, tan_j) = (arms(i, normal).1, arms(j, normal).1);
            let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            let cross = (kn / (mass[i] * mass[j]).sqrt()).max(ks * norm(tan_i) * norm(tan_j));
            coupling[i] += cross;
            coupling[j] += cross;
            let meff = mass[i] * mass[j] / (mass[i] + mass[j]);
            let z = law.normal_damping_ratio(meff);
            zeta[i] = zeta[i].max(z);
            zeta[j] = zeta[j].max(z);
            touched[i] = true;
            touched[j] = true;
        }
        for &key in &self.list.wall_keys {
            let (i, s) = unpack(key);
            let p = &bodies[i];
            let segment = &self.segments[s];
            let Some(c) = segment.closest_point(p.position) else {
                continue;
            };
            let d = c - p.position;
            let r2 = d.length_squared();
            if r2 >= p.radius * p.radius {
                continue;
            }
            let law = self
                .model
                .law(p.material as usize, segment.material as usize);
            let normal = if r2 > 0.0 { d / r2.sqrt() } else { DVec2::Y };
            let (along, across) = arms(i, normal);
            own[i].add(along, law.normal_stiffness);
            own[i].add(across, law.shear_stiffness);
            zeta[i] = zeta[i].max(law.normal_damping_ratio(mass[i]));
            touched[i] = true;
        }
        let mut hook_omega2 = vec![0.0f64; n];
        let mut hook_rate = vec![0.0f64; n];
        if H::ADDS_FORCES {
            let view = EngineView {
                bodies,
                mass,
                inv_inertia,
                pair_keys: &self.list.keys,
                pair_list_version: self.pair_list_version,
                time: self.time,
                time_step: self.dt.unwrap_or(0.0),
                period_x: self.config.period_x,
            };
            hook.add_stiffness(&view, &mut hook_omega2, &mut hook_rate);
        }
        let implicit = H::ADDS_FORCES && hook.damping().is_some();
        let alpha = self.config.local_damping;
        let mut limits = DiskLimits {
            own,
            coupling,
            zeta,
            touched,
            hook_omega2,
            hook_rate,
            implicit,
            alpha,
            floor: Vec::new(),
        };
        // The block's trace bounds its largest eigenvalue (it is positive
        // semi-definite), so the limit at the trace is a lower bound of the
        // disk's, cheap (no cubic to solve).
        limits.floor = (0..n)
            .map(|i| {
                if limits.touched[i] {
                    limits.limit_at(i, limits.w2_of(i, limits.own[i].trace()))
                } else {
                    self.lone_critical_step(i, limits.hook_omega2[i], limits.hook_rate[i], implicit)
                }
            })
            .collect();
        limits
    }

    /// [`Engine::critical_time_step`] with the springs and dashpots of a
    /// force hook added ([`ForceHook::add_stiffness`]); a hook's dashpots
    /// are left out when it integrates them implicitly
    /// ([`ForceHook::damping`], [`DampingBlock`]).
    pub fn critical_time_step_with<H: ForceHook>(&mut self, hook: &H) -> f64 {
        let limits = self.disk_limits(hook);
        let (floor, n) = (&limits.floor, limits.floor.len());
        let exact = |i: usize| limits.exact(i);
        // The smallest of the lower bounds first: its disk is likely the
        // stiffest.
        let first = (0..n).min_by(|&a, &b| floor[a].total_cmp(&floor[b]));
        // `f64::min` drops a NaN, as the fold over every disk did.
        let mut critical = first.map_or(f64::INFINITY, |i| f64::INFINITY.min(exact(i)));
        for (i, &bound) in floor.iter().enumerate() {
            // A disk whose lower bound stands above the smallest limit so
            // far cannot lower it (the margin covers rounding), so the
            // minimum is the one every disk's cubic would give.
            if bound <= critical * (1.0 + 1e-9) {
                critical = critical.min(exact(i));
            } else {
                // Test builds check the skip against the cubic.
                debug_assert!(
                    exact(i) >= critical || exact(i).is_nan(),
                    "disk {i}: {} below {critical}",
                    exact(i)
                );
            }
        }
        critical
    }

    /// Each disk's own stable step (s), in particle order: the limit that
    /// [`Engine::critical_time_step_with`] takes the smallest of. It tells
    /// which disks set the step and by how much the others could take more:
    /// a disk `f` times heavier would take about `√f` times its limit.
    pub fn critical_time_steps_with<H: ForceHook>(&mut self, hook: &H) -> Vec<f64> {
        let limits = self.disk_limits(hook);
        (0..limits.floor.len()).map(|i| limits.exact(i)).collect()
    }

    /// Critical step of particle `i` as if it touched one twin of itself
    /// with the stiffest law its material has, besides the hook's springs
    /// (`omega2`, 1/s²) and dashpots (`rate`, Σ c/m in 1/s; left out if
    /// `implicit`), under the engine's local damping.
    fn lone_critical_step(&self, i: usize, omega2: f64, rate: f64, implicit: bool) -> f64 {
        let m = self.particles.mass[i];
        let body = &self.particles.body[i];
        let mat = body.material as usize;
        // A contact point's mobility under a shear push over the centre's:
        // 3 for a solid disk.
        let shear_mobility = 1.0 + m * body.radius * body.radius * self.particles.inv_inertia[i];
        let alpha = self.config.local_damping;
        (0..self.model.materials())
            .map(|o| {
                let law = self.model.law(mat, o);
                let k = law
                    .normal_stiffness
                    .max(shear_mobility * law.shear_stiffness);
                let w2 = 2.0 * k / m + omega2;
                let zeta = law.normal_damping_ratio(0.5 * m);
                let z = if implicit {
                    zeta
                } else {
                    zeta.max(rate / (2.0 * w2.sqrt()))
                };
                damped_step_limit(w2, z, alpha)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Resolve and check the time step from the configuration; returns it (s).
    pub fn resolve_time_step(&mut self) -> Result<f64, ContactError> {
        self.resolve_time_step_with(&())
    }

    /// [`Engine::resolve_time_step`] counting a force hook's springs and
    /// dashpots in the critical step.
    pub fn resolve_time_step_with<H: ForceHook>(&mut self, hook: &H) -> Result<f64, ContactError> {
        let critical = self.critical_time_step_with(hook);
        let dt = match self.config.time_step {
            TimeStep::Fraction(f) => {
                if f > self.config.max_step_fraction {
                    return Err(ContactError::UnstableTimeStep {
                        requested: f * critical,
                        critical,
                        fraction: f,
                        max_fraction: self.config.max_step_fraction,
                    });
                }
                f * critical
            }
            TimeStep::Fixed(dt) => {
                if dt > self.config.max_step_fraction * critical {
                    return Err(ContactError::UnstableTimeStep {
                        requested: dt,
                        critical,
                        fraction: dt / critical,
                        max_fraction: self.config.max_step_fraction,
                    });
                }
                dt
            }
            TimeStep::Unchecked(dt) => dt,
        };
        if !dt.is_finite() {
            // No particles: nothing limits the step, but nothing can run either.
            return Err(ContactError::InvalidValue {
                field: "time_step",
                value: dt,
                allowed: "finite: add particles before resolving a fractional step",
            });
        }
        self.dt = Some(dt);
        Ok(dt)
    }

    /// Bring the neighbour list up to date now (the next step would do it
    /// first thing): rebuilt if particles were added or removed, or if the
    /// last drift moved one more than half the skin. Returns whether it was
    /// rebuilt. The list then holds every pair closer than
    /// `R₁ + R₂ + skin + interaction_range`.
    pub fn update_neighbours(&mut self) -> bool {
        let stale = self.list_stale;
        self.ensure_neighbours();
        stale
    }

    fn ensure_neighbours(&mut self) {
        if self.list_stale {
            self.rebuild_neighbours();
        }
    }

    /// Rebuild the neighbour list, carrying contact history over.
    fn rebuild_neighbours(&mut self) {
        let started = std::time::Instant::now();
        let old_keys = std::mem::take(&mut self.list.keys);
        let old_hist = std::mem::take(&mut self.history);
        let old_wall_keys = std::mem::take(&mut self.list.wall_keys);
        let old_wall_hist = std::mem::take(&mut self.wall_history);
        self.broad.build(
            &self.particles.body,
            &self.segments,
            self.config.skin,
            self.config.interaction_range,
            self.config.period_x,
            &mut self.list,
        );
        let kept_pairs = keep_bonded(&mut self.list.keys, &old_keys, &old_hist);
        let kept_walls = keep_bonded(&mut self.list.wall_keys, &old_wall_keys, &old_wall_hist);
        if kept_pairs || kept_walls {
            self.list.index(self.particles.len());
        }
        self.history = carry_history(&self.list.keys, &old_keys, &old_hist);
        self.wall_history = carry_history(&self.list.wall_keys, &old_wall_keys, &old_wall_hist);
        // Force slots follow their pairs (a pair of sleepers is not
        // re-evaluated); a new pair's slot is zero, as its `loaded` flag says.
        let old_force = std::mem::take(&mut self.pair_force);
        let old_wall_force = std::mem::take(&mut self.wall_force);
        self.pair_force = carry_history(&self.list.keys, &old_keys, &old_force);
        self.wall_force = carry_history(&self.list.wall_keys, &old_wall_keys, &old_wall_force);
        self.list_stale = false;
        self.pair_list_version += 1;
        self.forces_valid = false;
        self.stats.neighbour_builds += 1;
        self.stats.broad_phase_seconds += started.elapsed().as_secs_f64();
    }

    /// Advance one step without extra forces.
    pub fn step(&mut self) -> Result<StepInfo, StepError> {
        self.step_with(&mut ())
    }

    /// Advance `n` steps without extra forces, on a worker of the rayon
    /// pool ([`crate::on_pool_worker`]).
    pub fn run(&mut self, n: u64) -> Result<(), StepError> {
        crate::on_pool_worker(|| {
            for _ in 0..n {
                self.step()?;
            }
            Ok(())
        })
    }

    /// Advance one step, with `hook` adding forces after the contacts.
    pub fn step_with<H: ForceHook>(&mut self, hook: &mut H) -> Result<StepInfo, StepError> {
        let (dt, mut info) = self.begin_step(hook)?;
        // 2. pair forces at x(t), with the velocities of t − Δt/2; then hooks.
        let clock = std::time::Instant::now();
        let spring_step = self.last_step;
        let (pass, view, force, torque) = self.split_for_hook(spring_step, H::ADDS_FORCES);
        let (max_ratio, broken) = pass.run(spring_step);
        let contacts_done = std::time::Instant::now();
        if H::ADDS_FORCES {
            hook.add_forces(&view, force, torque);
        }
        info.max_overlap_ratio = max_ratio;
        info.bonds_broken += broken;
        self.stats.pair_seconds += (contacts_done - clock).as_secs_f64();
        self.stats.hook_seconds += contacts_done.elapsed().as_secs_f64();
        self.finish_step(hook, dt, info)
    }

    /// [`Engine::step_with`] with the hook's forces computed while the
    /// contacts' are: on a pool of more than one thread, the hook runs
    /// beside the contact pass's parts (`rayon::join`), so that a second
    /// worker is not idle while a serial hook runs. On the 2,600-disk SHV
    /// dome (about 250 bonds) on two threads that took 0.92 × the time of
    /// [`Engine::step_with`] (the median of five alternating stretches,
    /// docs/speed-accuracy.md). The hook sees the bodies, not the
    /// contacts, so the numbers are [`Engine::step_with`]'s to the bit. The
    /// time of both goes to [`EngineStats::pair_seconds`].
    pub fn step_with_concurrent_hook<H: ForceHook + Send>(
        &mut self,
        hook: &mut H,
    ) -> Result<StepInfo, StepError> {
        if !H::ADDS_FORCES || rayon::current_num_threads() == 1 {
            return self.step_with(hook);
        }
        let (dt, mut info) = self.begin_step(hook)?;
        let clock = std::time::Instant::now();
        let spring_step = self.last_step;
        let (pass, view, force, torque) = self.split_for_hook(spring_step, true);
        let ((max_ratio, broken), ()) = rayon::join(
            || pass.run(spring_step),
            || hook.add_forces(&view, force, torque),
        );
        info.max_overlap_ratio = max_ratio;
        info.bonds_broken += broken;
        self.stats.pair_seconds += clock.elapsed().as_secs_f64();
        self.finish_step(hook, dt, info)
    }

    /// The contact pass, the hook's view and its force and torque buffers:
    /// disjoint borrows of the engine, for a step whose velocities moved
    /// the particles over `dt` (s, the last step's length). The
    /// buffers are zeroed for a hook that adds forces, else emptied (no
    /// stale hook forces for `forces()` to report).
    fn split_for_hook(
        &mut self,
        dt: f64,
        hook_adds_forces: bool,
    ) -> (ContactPass<'_>, EngineView<'_>, &mut [DVec2], &mut [f64]) {
        let n = if hook_adds_forces {
            self.particles.len()
        } else {
            0
        };
        self.extra_force.clear();
        self.extra_force.resize(n, DVec2::ZERO);
        self.extra_torque.clear();
        self.extra_torque.resize(n, 0.0);
        let arm_cut = self.arm_cut();
        let view = EngineView {
            bodies: &self.particles.body,
            mass: &self.particles.mass,
            inv_inertia: &self.particles.inv_inertia,
            pair_keys: &self.list.keys,
            pair_list_version: self.pair_list_version,
            time: self.time,
            time_step: dt,
            period_x: self.config.period_x,
        };
        let pass = ContactPass {
            laws: &self.laws,
            materials: self.model.materials(),
            arm_cut,
            bodies: &self.particles.body,
            sleepers: self.particles.sleeping() > 0,
            period: self.config.period_x,
            list: &self.list,
            history: &mut self.history,
            pair_force: &mut self.pair_force,
            pair_sum: &mut self.pair_sum,
        };
        (pass, view, &mut self.extra_force, &mut self.extra_torque)
    }

    /// The step's start: its length (resolved on the first step) and the
    /// neighbour list, rebuilt if the last drift or a change asks for it.
    fn begin_step<H: ForceHook>(&mut self, hook: &H) -> Result<(f64, StepInfo), StepError> {
        let dt = match self.dt {
            Some(dt) => dt,
            None => self.resolve_time_step_with(hook)?,
        };
        let mut info = StepInfo::default();
        // 1. neighbours, if the last drift or a change of particles asks for it.
        if self.list_stale {
            self.rebuild_neighbours();
            info.rebuilt = true;
        }
        Ok((dt, info))
    }

    /// The step's end, once every force is in: the per-particle pass, the
    /// clock, the checks for a blow-up.
    fn finish_step<H: ForceHook>(
        &mut self,
        hook: &H,
        dt: f64,
        mut info: StepInfo,
    ) -> Result<StepInfo, StepError> {
        // 3. per particle: walls, sums, damping, kick to t + Δt/2, drift to t + Δt.
        let clock = std::time::Instant::now();
        // The kick from t − Δt₋/2 to t + Δt/2 spans half of each step
        // (velocity Verlet's two half kicks), so that a step changed between
        // steps keeps the scheme second order; for a constant step, Δt. The
        // first is a half kick (Δt₋ = 0): the velocities a scene starts from
        // are those of t = 0, not of −Δt/2.
        let kick = 0.5 * (self.last_step + dt);
        let spring_step = self.last_step;
        // A hook's implicit dashpots, one block per particle (else none).
        let n = self.particles.len();
        let damping = hook.damping().filter(|d| d.len() == n).unwrap_or(&[]);
        let sums = if !self.pair_sum.is_empty() {
            SCATTERED
        } else if self.list.part_bounds.len() > 2 {
            GATHERED_IN_PARTS
        } else {
            GATHERED
        };
        let extra = H::ADDS_FORCES;
        let pass = match (self.particles.sleeping() > 0, sums) {
            (true, GATHERED) => {
                self.sum_and_integrate::<true, GATHERED>(dt, kick, spring_step, extra, damping)
            }
            (true, _) => self.sum_and_integrate::<true, GATHERED_IN_PARTS>(
                dt,
                kick,
                spring_step,
                extra,
                damping,
            ),
            (false, GATHERED) => {
                self.sum_and_integrate::<false, GATHERED>(dt, kick, spring_step, extra, damping)
            }
            (false, GATHERED_IN_PARTS) => self.sum_and_integrate::<false, GATHERED_IN_PARTS>(
                dt,
                kick,
                spring_step,
                extra,
                damping,
            ),
            (false, _) => {
                self.sum_and_integrate::<false, SCATTERED>(dt, kick, spring_step, extra, damping)
            }
        };
        let (drift_max, finite) = (pass.drift, pass.finite);
        info.max_overlap_ratio = info.max_overlap_ratio.max(pass.wall_overlap_ratio);
        info.bonds_broken += pass.wall_bonds_broken;
        self.forces_valid = true;
        self.stats.integrate_seconds += clock.elapsed().as_secs_f64();
        self.time += dt;
        self.last_step = dt;
        self.steps += 1;
        if !finite {
            return Err(self.non_finite_error().into());
        }
        let limits = self.config.blow_up;
        if info.max_overlap_ratio > limits.max_overlap_ratio || info.max_overlap_ratio.is_nan() {
            return Err(self.overlap_error().into());
        }
        // A disk that moves more than the overlap bound (of the smallest
        // radius) in one step jumps over the contacts it should resolve:
        // the step no longer follows it. One speed per step, not a ratio per
        // disk: the check costs the loop almost nothing.
        if dt * pass.fastest > limits.max_overlap_ratio * self.particles.smallest_radius() {
            return Err(self.leap_error().into());
        }
        let half_skin = 0.5 * self.config.skin;
        if drift_max > half_skin * half_skin {
            self.list_stale = true;
        }
        // 4. kinetic-energy growth.
        if self.steps.is_multiple_of(limits.energy_check_interval) {
            let e = self.kinetic_energy_deterministic();
            if !e.is_finite() {
                return Err(self.non_finite_error().into());
            }
            if e > 2.0 * self.energy_last && self.energy_last > 0.0 {
                self.energy_doublings += 1;
            } else {
                self.energy_doublings = 0;
            }
            self.energy_last = e;
            if self.energy_doublings >= limits.energy_doublings {
                let fastest = (0..self.particles.len())
                    .max_by(|&a, &b| {
                        self.particles
                            .kinetic_energy_of(a)
                            .total_cmp(&self.particles.kinetic_energy_of(b))
                    })
                    .unwrap_or(0);
                return Err(BlowUp {
                    particle: self.particles.id.get(fastest).copied().unwrap_or(0),
                    position: self.position_of(fastest),
                    quantity: BlowUpQuantity::KineticEnergy,
                    value: 2f64.powi(self.energy_doublings as i32),
                    time: self.time,
                    step: self.steps,
                }
                .into());
            }
        }
        Ok(info)
    }

    /// Velocities and angular velocities at the engine's time `t`, where the
    /// stored ones are those of `t − Δt₋/2`: between the stored ones and
    /// those one step ahead (of `t + Δt/2`), which a copy of the engine
    /// computes (contacts, gravity, loads and damping; no force hook), at
    /// `Δt₋/(Δt₋ + Δt)` of the way (the mean for a constant step). For
    /// outputs, not for the loop: it costs a step and a copy.
    pub fn synchronized_velocities(&self) -> Result<Vec<(DVec2, f64)>, StepError> {
        if self.steps == 0 {
            // Before the first step the velocities are those of t = 0.
            return Ok(self
                .particles
                .body
                .iter()
                .map(|b| (b.velocity, b.angular_velocity))
                .collect());
        }
        let mut ahead = self.clone();
        ahead.step()?;
        let w = self.last_step / (self.last_step + ahead.last_step);
        Ok(self
            .particles
            .body
            .iter()
            .zip(&ahead.particles.body)
            .map(|(now, next)| {
                (
                    (1.0 - w) * now.velocity + w * next.velocity,
                    (1.0 - w) * now.angular_velocity + w * next.angular_velocity,
                )
            })
            .collect())
    }

    /// Kinetic energy summed in fixed-size chunks, so the value does not
    /// depend on the thread count.
    fn kinetic_energy_deterministic(&self) -> f64 {
        let p = &self.particles;
        let chunk_sum = |((b, m), ii): ((&[Body], &[f64]), &[f64])| -> f64 {
            b.iter()
                .zip(m)
                .zip(ii)
                .map(|((b, &m), &ii)| {
                    0.5 * m * b.velocity.length_squared()
                        + 0.5 * b.angular_velocity * b.angular_velocity / ii
                })
                .sum()
        };
        let partial: Vec<f64> = if p.len() <= 4 * PARTICLE_CHUNK {
            p.body
                .chunks(PARTICLE_CHUNK)
                .zip(p.mass.chunks(PARTICLE_CHUNK))
                .zip(p.inv_inertia.chunks(PARTICLE_CHUNK))
                .map(chunk_sum)
                .collect()
        } else {
            p.body
                .par_chunks(PARTICLE_CHUNK)
                .zip(p.mass.par_chunks(PARTICLE_CHUNK))
                .zip(p.inv_inertia.par_chunks(PARTICLE_CHUNK))
                .map(chunk_sum)
                .collect()
        };
        partial.iter().sum()
    }

    /// Particle `i`'s position, NaN if there is no such particle.
    fn position_of(&self, i: usize) -> DVec2 {
        self.particles
            .body
            .get(i)
            .map_or(DVec2::NAN, |b| b.position)
    }

    fn non_finite_error(&self) -> BlowUp {
        let p = &self.particles;
        for i in 0..p.len() {
            let b = &p.body[i];
            let quantity = if !b.position.is_finite() {
                BlowUpQuantity::Position
            } else if !b.velocity.is_finite()
                || !b.angular_velocity.is_finite()
                || !p.kinetic_energy_of(i).is_finite()
            {
                BlowUpQuantity::Velocity
            } else {
                continue;
            };
            return BlowUp {
                particle: p.id[i],
                position: b.position,
                quantity,
                value: f64::NAN,
                time: self.time,
                step: self.steps,
            };
        }
        BlowUp {
            particle: 0,
            position: DVec2::NAN,
            quantity: BlowUpQuantity::KineticEnergy,
            value: f64::NAN,
            time: self.time,
            step: self.steps,
        }
    }

    fn leap_error(&self) -> BlowUp {
        let p = &self.particles;
        let speed = |i: usize| p.body[i].velocity.length_squared();
        let worst = (0..p.len())
            .max_by(|&a, &b| speed(a).total_cmp(&speed(b)))
            .unwrap_or(0);
        BlowUp {
            particle: p.id.get(worst).copied().unwrap_or(0),
            position: self.position_of(worst),
            quantity: BlowUpQuantity::Velocity,
            value: p.body.get(worst).map_or(f64::NAN, |b| b.velocity.length()),
            time: self.time,
            step: self.steps,
        }
    }

    fn overlap_error(&self) -> BlowUp {
        let bodies = &self.particles.body;
        let mut worst = (f64::NEG_INFINITY, 0usize);
        for &key in &self.list.keys {
            let (i, j) = unpack(key);
            let (p, q) = (&bodies[i], &bodies[j]);
            let r = separation(self.config.period_x, p.position, q.position).length();
            let ratio = (p.radius + q.radius - r) / p.radius.min(q.radius);
            if ratio.is_nan() || ratio > worst.0 {
                worst = (ratio, i);
            }
        }
        for &key in &self.list.wall_keys {
            let (i, s) = unpack(key);
            let p = &bodies[i];
            let ratio = (p.radius - self.segments[s].distance(p.position)) / p.radius;
            if ratio.is_nan() || ratio > worst.0 {
                worst = (ratio, i);
            }
        }
        if !worst.0.is_finite() {
            return self.non_finite_error();
        }
        BlowUp {
            particle: self.particles.id[worst.1],
            position: self.position_of(worst.1),
            quantity: BlowUpQuantity::Overlap,
            value: worst.0,
            time: self.time,
            step: self.steps,
        }
    }

    /// The per-particle pass: total force (gravity, loads, pairs in pair
    /// order, walls, hooks), local damping, kick and drift: `kick` and
    /// `dt` (s) the kick's and the drift's lengths, `spring_step` (s) the
    /// step the velocities last drifted over (the last step's), for the
    /// wall contacts' springs. Returns the
    /// largest squared displacement since the last neighbour build and
    /// whether every position and velocity is finite.
    fn sum_and_integrate<const SLEEPERS: bool, const SUMS: u8>(
        &mut self,
        dt: f64,
        kick: f64,
        spring_step: f64,
        with_extra: bool,
        damping: &[DampingBlock],
    ) -> PassResult {
        let gravity = self.config.gravity;
        let alpha = self.config.local_damping;
        let list = &self.list;
        let pf = &self.pair_force[..];
        let col_pairs = &list.col_pairs[..];
        let segments = &self.segments[..];
        let laws = &self.laws[..];
        let nm = self.model.materials();
        let arm_cut = self.arm_cut();
        let wall_bounds: Vec<u32> = list
            .part_bounds
            .iter()
            .map(|&p| list.wall_start[p as usize])
            .collect();
        let (extra_f, extra_t) = (&self.extra_force[..], &self.extra_torque[..]);
        let scattered = &self.pair_sum[..];
        let with_damping = !damping.is_empty();
        let Particles {
            body,
            rotation,
            inv_inertia,
            external_force,
            external_torque,
            has_loads,
            ..
        } = &mut self.particles;
        let with_loads = *has_loads;
        let inv_inertia = &inv_inertia[..];
        let (ext_f, ext_t) = (&external_force[..], &external_torque[..]);
        let bounds = &list.part_bounds;
        let parts: Vec<_> = split_at_bounds(body, bounds)
            .into_iter()
            .zip(split_at_bounds(rotation, bounds))
            .zip(split_at_bounds(&mut self.wall_history, &wall_bounds))
            .zip(split_at_bounds(&mut self.wall_force, &wall_bounds))
            .zip(bounds.iter())
            .collect();
        run_parts(
            parts,
            PassResult::default(),
            PassResult::merge,
            |((((b, rot), wall_hist), wall_out), &start)| {
                let (s, e) = (start as usize, start as usize + b.len());
                let w_base = list.wall_start[s] as usize;
                let mut drift = 0.0f64;
                let mut fastest = 0.0f64;
                let mut finite = true;
                let (mut worst, mut worst_r, mut broken) = (0.0f64, 1.0f64, 0usize);
                // Zipped part-local slices: no bounds checks in the loop.
                let per_particle = b
                    .iter_mut()
                    .zip(rot.iter_mut())
                    .zip(&inv_inertia[s..e])
                    .zip(&list.position_at_build[s..e])
                    .zip(list.col_start[s..=e].windows(2))
                    .zip(&list.col_local_start[s..e])
                    .zip(list.row_start[s..=e].windows(2))
                    .zip(list.wall_start[s..=e].windows(2));
                for (k, row) in per_particle.enumerate() {
                    let (((((((body, rot), &ii), &built), col), &local), own), walls) = row;
                    let rows = PairRows { col, local, own };
                    let i = s + k;
                    if SLEEPERS && body.asleep {
                        // At rest where it is: its wall contacts keep their
                        // slots (it does not move), nothing else to do.
                        continue;
                    }
                    let pairs = match SUMS {
                        SCATTERED => {
                            let own = scattered.get(i).copied().unwrap_or_default();
                            with_earlier_parts(col_pairs, pf, rows, own)
                        }
                        GATHERED_IN_PARTS => pair_sums(col_pairs, pf, rows),
                        // One part: none from earlier parts.
                        _ => own_part_sums(
                            col_pairs,
                            pf,
                            PairRows {
                                local: col[0],
                                ..rows
                            },
                        ),
                    };
                    let (mut sum, mut ft_sum, mut cut_sum) = (pairs.force, pairs.ft, pairs.ft_cut);
                    // Walls touch only this particle: evaluated here, before it moves.
                    for w in walls[0] as usize..walls[1] as usize {
                        let seg = &segments[unpack(list.wall_keys[w]).1];
                        let law = &laws[body.material as usize * nm + seg.material as usize];
                        let (c, overlap, broke) = wall_contact(
                            body,
                            seg,
                            law,
                            &mut wall_hist[w - w_base],
                            arm_cut,
                            spring_step,
                        );
                        wall_out[w - w_base] = c;
                        if overlap * worst_r > worst * body.radius {
                            (worst, worst_r) = (overlap, body.radius);
                        }
                        broken += broke as usize;
                        sum += c.force;
                        ft_sum += c.ft;
                        cut_sum += c.ft_cut;
                    }
                    let mut moment = body.radius * ft_sum - cut_sum;
                    if with_loads {
                        sum += ext_f[i];
                        moment += ext_t[i];
                    }
                    if with_extra {
                        sum += extra_f[i];
                        moment += extra_t[i];
                    }
                    // In accelerations, gravity needs no mass; PFC's damping
                    // of the force, α|F|sign(v), is α|a|sign(v) times m.
                    let mut accel = gravity + body.inv_mass * sum;
                    let mut spin_accel = ii * moment;
                    if with_damping && damping[i].c > 0.0 {
                        // The whole force kicked with (M + 2Δt D)⁻¹.
                        (accel, spin_accel) = damping[i].kick_accelerations(
                            accel,
                            spin_accel,
                            body.inv_mass,
                            ii,
                            kick,
                        );
                    }
                    if alpha > 0.0 {
                        accel = local_damping(accel, body.velocity, alpha);
                        spin_accel -= alpha * spin_accel.abs() * sign0(body.angular_velocity);
                    }
                    if !body.fixity.translation {
                        body.velocity += kick * accel;
                    }
                    if !body.fixity.rotation {
                        body.angular_velocity += kick * spin_accel;
                    }
                    body.position += dt * body.velocity;
                    *rot += dt * body.angular_velocity;
                    let moved = (body.position - built).length_squared();
                    if moved > drift {
                        drift = moved;
                    }
                    let v2 = body.velocity.length_squared();
                    if v2 > fastest {
                        fastest = v2;
                    }
                    // A non-finite force or velocity reaches the position in
                    // this very drift; x + y is finite only if both are.
                    finite &= (body.position.x + body.position.y).is_finite();
                }
                PassResult {
                    drift,
                    fastest: fastest.sqrt(),
                    finite,
                    wall_overlap_ratio: worst / worst_r,
                    wall_bonds_broken: broken,
                }
            },
        )
    }

    fn arm_cut(&self) -> f64 {
        match self.config.contact_point {
            ContactPoint::MidOverlap => 0.5,
            ContactPoint::Surface => 0.0,
        }
    }

    /// The total force (N) and torque (N m) on each particle at the last
    /// force evaluation, at `x(t − Δt)`: gravity, loads, contacts, walls and
    /// force hooks, before local damping. `None` before the first step or
    /// after particles were added or removed.
    pub fn forces(&self) -> Option<(Vec<DVec2>, Vec<f64>)> {
        (0..self.particles.len())
            .map(|i| self.force_on(i))
            .collect::<Option<Vec<_>>>()
            .map(|pairs| pairs.into_iter().unzip())
    }

    /// [`Engine::forces`] for particle `i` alone: for a caller that needs a
    /// few particles' forces every step (a loaded wall of disks), without
    /// summing them all. `None` as for `forces`, or if `i` is out of range.
    pub fn force_on(&self, i: usize) -> Option<(DVec2, f64)> {
        let p = &self.particles;
        if !self.forces_valid || i >= p.len() {
            return None;
        }
        let list = &self.list;
        let pairs = pair_sums(&list.col_pairs, &self.pair_force, PairRows::of(list, i));
        let (mut sum, mut ft_sum, mut cut_sum) = (pairs.force, pairs.ft, pairs.ft_cut);
        for c in &self.wall_force[list.wall_start[i] as usize..list.wall_start[i + 1] as usize] {
            sum += c.force;
            ft_sum += c.ft;
            cut_sum += c.ft_cut;
        }
        let mut moment = p.body[i].radius * ft_sum - cut_sum + p.external_torque[i];
        sum += p.external_force[i];
        if self.extra_force.len() == p.len() {
            sum += self.extra_force[i];
            moment += self.extra_torque[i];
        }
        Some((sum + p.mass[i] * self.config.gravity, moment))
    }

    /// Each disk's speed (m/s) relative to the mean velocity of its listed
    /// neighbours (the neighbour list's candidates, so neighbours a gap
    /// apart within the skin and the interaction range count): `γ̇ d` of a
    /// granular flow. NaN for a disk with no neighbour.
    pub fn relative_speeds(&self) -> Vec<f64> {
        let bodies = &self.particles.body;
        let mut sum = vec![DVec2::ZERO; bodies.len()];
        let mut count = vec![0u32; bodies.len()];
        for (i, j) in self.neighbour_pairs() {
            sum[i] += bodies[j].velocity;
            sum[j] += bodies[i].velocity;
            count[i] += 1;
            count[j] += 1;
        }
        bodies
            .iter()
            .zip(sum.iter().zip(&count))
            .map(|(b, (s, &n))| {
                if n == 0 {
                    f64::NAN
                } else {
                    (b.velocity - *s / f64::from(n)).length()
                }
            })
            .collect()
    }

    /// The area-weighted mean of a per-particle quantity over each disk and
    /// the disks it touches now (weights `R²`): a measurement circle one
    /// ring wide, for fields a single disk samples poorly (in a packing a
    /// weakly loaded disk sits beside a force chain). `None` if `values`
    /// does not have one entry per particle.
    pub fn touching_average(&self, values: &[f64]) -> Option<Vec<f64>> {
        let bodies = &self.particles.body;
        if values.len() != bodies.len() {
            return None;
        }
        let weight: Vec<f64> = bodies.iter().map(|b| b.radius * b.radius).collect();
        let mut sum: Vec<f64> = weight.iter().zip(values).map(|(w, v)| w * v).collect();
        let mut total = weight.clone();
        for (i, j) in self.neighbour_pairs() {
            let (a, b) = (&bodies[i], &bodies[j]);
            if separation(self.config.period_x, a.position, b.position).length()
                <= a.radius + b.radius
            {
                sum[i] += weight[j] * values[j];
                total[i] += weight[j];
                sum[j] += weight[i] * values[i];
                total[j] += weight[i];
            }
        }
        Some(sum.iter().zip(&total).map(|(s, t)| s / t).collect())
    }

    /// Per-particle stress tensor from its contacts, `σ = (1/V) Σ_c x_c ⊗ f_c`
    /// (Pa), with `x_c` the contact point relative to the centre (at the
    /// radius along the normal), `f_c` the contact force on the particle and
    /// `V = π R² t`. Tension positive; rows `[[σxx, σxy], [σyx, σyy]]`.
    /// From the forces of the last step, at the positions they were computed
    /// for; `None` before the first step or after particles were added or
    /// removed.
    pub fn particle_stress(&self) -> Option<Vec<[[f64; 2]; 2]>> {
        self.particle_stress_with(&())
    }

    /// [`Engine::particle_stress`] with the forces of a hook (bonds) added
    /// ([`ForceHook::add_stress`]).
    pub fn particle_stress_with<H: ForceHook>(&self, hook: &H) -> Option<Vec<[[f64; 2]; 2]>> {
        if !self.forces_valid {
            return None;
        }
        let p = &self.particles;
        let dt = self.last_step;
        // Positions at the force evaluation: one drift back.
        let at: Vec<DVec2> = p
            .body
            .iter()
            .map(|b| b.position - dt * b.velocity)
            .collect();
        let radius = |i: usize| p.body[i].radius;
        let mut s = vec![[[0.0; 2]; 2]; p.len()];
        let add = |s: &mut [[f64; 2]; 2], x: DVec2, f: DVec2| {
            s[0][0] += x.x * f.x;
            s[0][1] += x.x * f.y;
            s[1][0] += x.y * f.x;
            s[1][1] += x.y * f.y;
        };
        for (k, &key) in self.list.keys.iter().enumerate() {
            let (i, j) = unpack(key);
            let f = self.pair_force[k].force;
            if f == DVec2::ZERO {
                continue;
            }
            let n = separation(self.config.period_x, at[i], at[j]).normalize_or_zero();
            add(&mut s[i], radius(i) * n, f);
            add(&mut s[j], -radius(j) * n, -f);
        }
        for (k, &key) in self.list.wall_keys.iter().enumerate() {
            let (i, seg) = unpack(key);
            let f = self.wall_force[k].force;
            if f == DVec2::ZERO {
                continue;
            }
            if let Some(c) = self.segments[seg].closest_point(at[i]) {
                add(&mut s[i], radius(i) * (c - at[i]).normalize_or_zero(), f);
            }
        }
        if H::ADDS_FORCES {
            hook.add_stress(&mut s);
        }
        for (i, si) in s.iter_mut().enumerate() {
            let v = std::f64::consts::PI * radius(i) * radius(i) * self.config.thickness;
            for x in si.iter_mut().flatten() {
                *x /= v;
            }
        }
        Some(s)
    }
}

/// How the per-particle pass finds each particle's pair sums: gathered
/// from the pair slots (one part of pairs, or several), or scattered by
/// the pair loop (see [`SCATTER_FROM_PARTICLES`]).
const GATHERED: u8 = 0;
/// See [`GATHERED`].
const GATHERED_IN_PARTS: u8 = 1;
/// See [`GATHERED`].
const SCATTERED: u8 = 2;

/// Pairs per block of [`pair_loop`]: small enough that a block's bodies
/// stay in the first-level cache between its two stages.
const PAIR_BLOCK: usize = 256;

/// Fewest particles for which the pair loop scatters its forces into the
/// particles' sums rather than the per-particle pass gathering them: the
/// column benchmark's first N disks on one thread, scatter against gather,
/// two alternating rounds: −4 % at 500, −2 % at 1,000, ±1 % at 2,000,
/// +5 % at 4,000 and +8 % at 10,000 particle-steps/s.
const SCATTER_FROM_PARTICLES: usize = 2000;

/// The contact law over a run of candidate pairs (one part), into their
/// force slots `out` and, with `SCATTER`, added to `sums`, the pair sums of
/// the part's particles (the first at index `first`), where both particles
/// are in the part. Returns the largest overlap over the smaller radius and
/// the bonds broken.
///
/// Most listed pairs do not touch (the skin), and which do is data that a
/// branch predictor cannot learn. So each block of pairs is done in two
/// stages: a branch-free sweep marks the touching (or bonded) pairs and
/// clears the ones that just parted, then the contact law runs on the marked
/// pairs only, [`LANES`] at a time in SIMD registers ([`contacts_at_once`];
/// the same numbers as one at a time).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_loop<'a, const SLEEPERS: bool, const SCATTER: bool>(
    bodies: &[Body],
    keys: &[u64],
    hist: &mut [ContactHistory],
    out: &mut [PairForce],
    sums: &mut [PairForce],
    first: usize,
    dt: f64,
    arm_cut: f64,
    law_of: impl Fn(u16, u16) -> &'a LawCoefficients,
    image: impl Fn(DVec2) -> DVec2,
) -> (f64, usize) {
    sums.fill(PairForce::default());
    // Largest overlap/radius, kept as a fraction (overlap, radius) and
    // compared without dividing.
    let mut worst = (0.0f64, 1.0f64);
    let mut broken = 0usize;
    let mut marked = [0u16; PAIR_BLOCK];
    let blocks = keys
        .chunks(PAIR_BLOCK)
        .zip(hist.chunks_mut(PAIR_BLOCK))
        .zip(out.chunks_mut(PAIR_BLOCK));
    for ((keys, hist), out) in blocks {
        let mut count = 0usize;
        for (k, ((&key, h), slot)) in keys
            .iter()
            .zip(hist.iter_mut())
            .zip(out.iter_mut())
            .enumerate()
        {
            let (i, j) = unpack(key);
            let (p, q) = (&bodies[i], &bodies[j]);
            let r2 = image(q.position - p.position).length_squared();
            let rsum = p.radius + q.radius;
            let acts = (r2 < rsum * rsum) | h.bonded;
            // Two sleepers keep the force last computed for them.
            let frozen = SLEEPERS && (p.asleep & q.asleep & h.loaded);
            // Always written, kept only if it acts: no branch on the test.
            marked[count % PAIR_BLOCK] = k as u16;
            count += (acts & !frozen) as usize;
            // Rare (a pair parting), so this branch predicts well.
            if h.loaded & !acts {
                h.shear = 0.0;
                h.loaded = false;
                *slot = PairForce::default();
            }
        }
        // The touching pairs `LANES` at a time, one in each lane of the
        // SIMD registers (the same operations as one at a time, so the same
        // numbers); a group where a pair is bonded, or just touches, and
        // the block's last few pairs take the one-at-a-time path.
        let run = PairRunOf {
            bodies,
            keys,
            first,
            dt,
            arm_cut,
            law_of: &law_of,
            image: &image,
        };
        let mut groups = marked[..count].chunks_exact(LANES);
        for group in &mut groups {
            let k: [usize; LANES] = std::array::from_fn(|l| group[l] as usize);
            let ij: [(usize, usize); LANES] = std::array::from_fn(|l| unpack(keys[k[l]]));
            let p: [&Body; LANES] = std::array::from_fn(|l| &bodies[ij[l].0]);
            let q: [&Body; LANES] = std::array::from_fn(|l| &bodies[ij[l].1]);
            let at_once = if k.iter().any(|&k| hist[k].bonded) {
                None
            } else {
                contacts_at_once(
                    p,
                    q,
                    std::array::from_fn(|l| image(q[l].position - p[l].position)),
                    std::array::from_fn(|l| law_of(p[l].material, q[l].material)),
                    std::array::from_fn(|l| hist[k[l]].shear),
                    dt,
                    arm_cut,
                )
            };
            let Some((forces, overlaps, springs)) = at_once else {
                for k in k {
                    broken += one_contact::<SCATTER>(k, &run, hist, out, sums, &mut worst) as usize;
                }
                continue;
            };
            for l in 0..LANES {
                // Radii are finite and positive: no NaN for `min` to order.
                let min_r = if p[l].radius < q[l].radius {
                    p[l].radius
                } else {
                    q[l].radius
                };
                if overlaps[l] * worst.1 > worst.0 * min_r {
                    worst = (overlaps[l], min_r);
                }
                let h = &mut hist[k[l]];
                h.loaded = true;
                h.shear = springs[l];
                out[k[l]] = forces[l];
                if SCATTER {
                    scatter_pair(sums, ij[l].0, ij[l].1, first, forces[l]);
                }
            }
        }
        for &k in groups.remainder() {
            broken +=
                one_contact::<SCATTER>(k as usize, &run, hist, out, sums, &mut worst) as usize;
        }
    }
    (worst.0 / worst.1, broken)
}

/// Add a pair's force to its two particles' sums (the first body gets
/// `force`, the second `-force`), where they are in the part from `first`.
#[inline(always)]
fn scatter_pair(sums: &mut [PairForce], i: usize, j: usize, first: usize, c: PairForce) {
    // `i` is in the part; `j` (above `i`) may be past its end.
    if let Some(s) = sums.get_mut(i.wrapping_sub(first)) {
        s.force += c.force;
        s.ft += c.ft;
        s.ft_cut += c.ft_cut;
    }
    if let Some(s) = sums.get_mut(j.wrapping_sub(first)) {
        s.force -= c.force;
        s.ft += c.ft;
        s.ft_cut += c.ft_cut;
    }
}

/// What the pairs of a run share: the bodies, the pairs' keys, the part's
/// first particle, the step (s), the lever arm's cut, the law by materials
/// and the separation's image.
struct PairRunOf<'b, L, I> {
    bodies: &'b [Body],
    keys: &'b [u64],
    first: usize,
    dt: f64,
    arm_cut: f64,
    law_of: L,
    image: I,
}

/// One touching (or bonded) pair `k` of the run, one at a time: its force
/// into its slot (and the sums if `SCATTER`), its history updated, the
/// largest overlap ratio kept in `worst` (overlap, radius). Whether its
/// contact bond broke.
#[inline(always)]
fn one_contact<'a, const SCATTER: bool>(
    k: usize,
    run: &PairRunOf<'_, impl Fn(u16, u16) -> &'a LawCoefficients, impl Fn(DVec2) -> DVec2>,
    hist: &mut [ContactHistory],
    out: &mut [PairForce],
    sums: &mut [PairForce],
    worst: &mut (f64, f64),
) -> bool {
    let PairRunOf {
        bodies,
        keys,
        first,
        dt,
        arm_cut,
        ref law_of,
        ref image,
    } = *run;
    let (Some(&key), Some(h), Some(slot)) = (keys.get(k), hist.get_mut(k), out.get_mut(k)) else {
        return false;
    };
    let (i, j) = unpack(key);
    let (p, q) = (&bodies[i], &bodies[j]);
    let d = image(q.position - p.position);
    h.loaded = true;
    let r = d.length();
    // One division for both components.
    let n = d * (1.0 / r);
    let overlap = p.radius + q.radius - r;
    let min_r = p.radius.min(q.radius);
    if overlap * worst.1 > worst.0 * min_r {
        *worst = (overlap, min_r);
    }
    let vrel = p.velocity - q.velocity;
    let t = n.perp();
    let vn = vrel.dot(n);
    let cut = arm_cut * overlap;
    let vt =
        vrel.dot(t) + p.angular_velocity * (p.radius - cut) + q.angular_velocity * (q.radius - cut);
    let meff = 1.0 / (p.inv_mass + q.inv_mass);
    let (fnorm, ft, broke) =
        contact_kernel(law_of(p.material, q.material), overlap, vn, vt, meff, dt, h);
    let c = PairForce {
        force: ft * t - fnorm * n,
        ft,
        ft_cut: ft * cut,
    };
    *slot = c;
    if SCATTER {
        scatter_pair(sums, i, j, first, c);
    }
    broke
}

/// Pairs evaluated at once by [`contacts_at_once`], one per SIMD lane.
const LANES: usize = 4;

/// A SIMD register of `LANES` f64.
type Lanes = f64x4;

/// One value per pair, packed into a register.
#[inline(always)]
fn lanes<T>(items: &[T; LANES], value: impl Fn(&T) -> f64) -> Lanes {
    Lanes::from_array(std::array::from_fn(|l| value(&items[l])))
}

/// `LANES` unbonded touching pairs at once, lane by lane the operations of
/// [`one_contact`] and [`contact_kernel`] in their order (IEEE arithmetic
/// per lane, no fused multiply-add: the same numbers). `p`, `q` the bodies,
/// `d` their separations, `shear` the springs' displacements before the
/// step. The forces, the overlaps (m) and the springs after the step; or
/// `None` if a pair does not overlap (a pair just touching, which the
/// kernel treats apart), with nothing changed.
#[inline(always)]
fn contacts_at_once(
    p: [&Body; LANES],
    q: [&Body; LANES],
    d: [DVec2; LANES],
    law: [&LawCoefficients; LANES],
    shear: [f64; LANES],
    dt: f64,
    arm_cut: f64,
) -> Option<([PairForce; LANES], [f64; LANES], [f64; LANES])> {
    let (dx, dy) = (lanes(&d, |d| d.x), lanes(&d, |d| d.y));
    let r = (dx * dx + dy * dy).sqrt();
    let inv = Lanes::splat(1.0) / r;
    let (nx, ny) = (dx * inv, dy * inv);
    let (pr, qr) = (lanes(&p, |b| b.radius), lanes(&q, |b| b.radius));
    let overlap = pr + qr - r;
    if !overlap.simd_gt(Lanes::ZERO).all() {
        return None;
    }
    let vrel: [DVec2; LANES] = std::array::from_fn(|l| p[l].velocity - q[l].velocity);
    let (vx, vy) = (lanes(&vrel, |v| v.x), lanes(&vrel, |v| v.y));
    let (tx, ty) = (-ny, nx);
    let vn = vx * nx + vy * ny;
    let cut = Lanes::splat(arm_cut) * overlap;
    let (pw, qw) = (
        lanes(&p, |b| b.angular_velocity),
        lanes(&q, |b| b.angular_velocity),
    );
    let vt = vx * tx + vy * ty + pw * (pr - cut) + qw * (qr - cut);
    let meff = Lanes::splat(1.0) / (lanes(&p, |b| b.inv_mass) + lanes(&q, |b| b.inv_mass));
    let coefficient = |f: fn(&LawCoefficients) -> f64| lanes(&law, |&c| f(c));
    let (kn, ks) = (coefficient(|c| c.kn), coefficient(|c| c.ks));
    let mut cn = meff * coefficient(|c| c.gamma_n);
    let mut ct = meff * coefficient(|c| c.gamma_t);
    let (zn, zs) = (
        coefficient(|c| c.two_zeta_sqrt_kn),
        coefficient(|c| c.two_zeta_sqrt_ks),
    );
    let with_zeta = zn.simd_ne(Lanes::ZERO) | zs.simd_ne(Lanes::ZERO);
    if with_zeta.any() {
        let s = meff.sqrt();
        cn = with_zeta.select(cn + zn * s, cn);
        ct = with_zeta.select(ct + zs * s, ct);
    }
    let fnorm = kn * overlap + cn * vn;
    let mut spring = Lanes::from_array(shear) + vt * Lanes::splat(dt);
    let mut ft = -(ks * spring + ct * vt);
    let limit = coefficient(|c| c.cohesion) + coefficient(|c| c.mu) * fnorm.abs();
    let mag = ft.abs();
    let slides = mag.simd_gt(limit);
    if slides.any() {
        // Where a lane does not slide, `ratio` and `viscous` are dropped.
        let ratio = limit / mag;
        let viscous = ct * vt / ks;
        let slid = ratio * (spring + viscous) - viscous;
        spring = (slides & ks.simd_gt(Lanes::ZERO)).select(slid, spring);
        ft = slides.select(ft * ratio, ft);
    }
    let (fx, fy) = (
        (ft * tx - fnorm * nx).to_array(),
        (ft * ty - fnorm * ny).to_array(),
    );
    let (ft_cut, ft) = ((ft * cut).to_array(), ft.to_array());
    let forces = std::array::from_fn(|l| PairForce {
        force: DVec2::new(fx[l], fy[l]),
        ft: ft[l],
        ft_cut: ft_cut[l],
    });
    Some((forces, overlap.to_array(), spring.to_array()))
}

/// The arguments of [`pair_loop`] but its law and image.
type PairRun<'b> = (
    &'b [Body],
    &'b [u64],
    &'b mut [ContactHistory],
    &'b mut [PairForce],
    &'b mut [PairForce],
    usize,
    f64,
    f64,
);

/// [`pair_loop`] for the variant in use: with sleepers (which never
/// scatters), or without, scattering into `sums` unless they are empty.
#[inline(always)]
fn pair_loop_for<'a>(
    sleepers: bool,
    (bodies, keys, hist, out, sums, first, dt, arm_cut): PairRun<'_>,
    image: impl Fn(DVec2) -> DVec2,
    law_of: impl Fn(u16, u16) -> &'a LawCoefficients,
) -> (f64, usize) {
    let (b, k) = (bodies, keys);
    match (sleepers, sums.is_empty()) {
        (true, _) => {
            pair_loop::<true, false>(b, k, hist, out, sums, first, dt, arm_cut, law_of, image)
        }
        (false, true) => {
            pair_loop::<false, false>(b, k, hist, out, sums, first, dt, arm_cut, law_of, image)
        }
        (false, false) => {
            pair_loop::<false, true>(b, k, hist, out, sums, first, dt, arm_cut, law_of, image)
        }
    }
}

/// Where a particle's pairs are: `col_pairs[col[0]..local]` from earlier
/// parts and `col_pairs[local..col[1]]` from its own, where it is second;
/// `own[0]..own[1]`, where it is first (see [`NeighbourList`]).
#[derive(Clone, Copy)]
struct PairRows<'l> {
    col: &'l [u32],
    local: u32,
    own: &'l [u32],
}

impl<'l> PairRows<'l> {
    fn of(list: &'l NeighbourList, p: usize) -> Self {
        Self {
            col: &list.col_start[p..p + 2],
            local: list.col_local_start[p],
            own: &list.row_start[p..p + 2],
        }
    }
}

/// The pair forces on a particle, gathered from the pair slots in the
/// order the scattering pair loop sums them: [`own_part_sums`], and the
/// pairs from earlier parts added to that by [`with_earlier_parts`].
#[inline(always)]
fn pair_sums(col_pairs: &[u32], pf: &[PairForce], rows: PairRows<'_>) -> PairForce {
    with_earlier_parts(col_pairs, pf, rows, own_part_sums(col_pairs, pf, rows))
}

/// The pair forces on a particle from the pairs of its own part, in pair
/// order: those where it is second (smaller pair indices), then those
/// where it is first. The force, `Σ f_t` and `Σ f_t c` (see [`PairForce`]).
#[inline(always)]
fn own_part_sums(col_pairs: &[u32], pf: &[PairForce], rows: PairRows<'_>) -> PairForce {
    let mut sum = PairForce::default();
    for &pair in &col_pairs[rows.local as usize..rows.col[1] as usize] {
        let c = &pf[pair as usize];
        sum.force -= c.force;
        sum.ft += c.ft;
        sum.ft_cut += c.ft_cut;
    }
    for c in &pf[rows.own[0] as usize..rows.own[1] as usize] {
        sum.force += c.force;
        sum.ft += c.ft;
        sum.ft_cut += c.ft_cut;
    }
    sum
}

/// `own` (a particle's sums from its own part) with the pairs from earlier
/// parts, where it is second, added: their sum in pair order, plus `own`.
/// Most particles have none, and `own` is returned as it is.
#[inline(always)]
fn with_earlier_parts(
    col_pairs: &[u32],
    pf: &[PairForce],
    rows: PairRows<'_>,
    own: PairForce,
) -> PairForce {
    if rows.local == rows.col[0] {
        return own;
    }
    let mut sum = PairForce::default();
    for &pair in &col_pairs[rows.col[0] as usize..rows.local as usize] {
        let c = &pf[pair as usize];
        sum.force -= c.force;
        sum.ft += c.ft;
        sum.ft_cut += c.ft_cut;
    }
    PairForce {
        force: sum.force + own.force,
        ft: sum.ft + own.ft,
        ft_cut: sum.ft_cut + own.ft_cut,
    }
}

/// Run `work` on each part, in parallel when there is more than one, and
/// fold the results with `merge` (associative, so any grouping is the same).
fn run_parts<P: Send, R: Send + Copy + Sync>(
    parts: Vec<P>,
    identity: R,
    merge: impl Fn(R, R) -> R + Sync + Send,
    work: impl Fn(P) -> R + Sync + Send,
) -> R {
    if parts.len() == 1 || rayon::current_num_threads() == 1 {
        // One part or one worker: stay on this thread (no hand-over).
        parts.into_iter().map(work).fold(identity, merge)
    } else {
        parts.into_par_iter().map(work).reduce(|| identity, merge)
    }
}

/// The contact pass's share of the engine: the laws, the bodies and the
/// list to read, the pair buffers to write. A force hook sees none of the
/// buffers, so the two can run at once.
struct ContactPass<'e> {
    laws: &'e [LawCoefficients],
    materials: usize,
    arm_cut: f64,
    bodies: &'e [Body],
    sleepers: bool,
    period: Option<f64>,
    list: &'e NeighbourList,
    history: &'e mut [ContactHistory],
    pair_force: &'e mut [PairForce],
    pair_sum: &'e mut Vec<PairForce>,
}

impl ContactPass<'_> {
    /// Every candidate pair's force at step `dt` (s); the largest overlap
    /// over the radius and the contact bonds broken.
    fn run(self, dt: f64) -> (f64, usize) {
        // Contact pairs, in parallel, into the pair-indexed buffer.
        // Contiguous parts, the same rows until the next build.
        let ContactPass {
            laws,
            materials: nm,
            arm_cut,
            bodies,
            sleepers,
            period,
            list,
            history,
            pair_force,
            pair_sum,
        } = self;
        let pair_bounds: Vec<u32> = list
            .part_bounds
            .iter()
            .map(|&p| list.row_start[p as usize])
            .collect();
        let keys = &list.keys[..];
        // On large systems the loop scatters each pair's force into its two
        // particles' sums as it goes (the second particle's only if it is
        // in the same part), in pair order: the order the per-particle pass
        // would gather them in, so the same numbers, without the gather's
        // short loops, whose exits the branch predictor misses (cachegrind:
        // 82 % of the column benchmark's mispredicted branches). On a few
        // thousand disks the predictor learns them and the gather is the
        // faster. A sleeper's pairs keep forces the loop does not visit, so
        // with sleepers the pass gathers.
        let scatter = !sleepers && bodies.len() >= SCATTER_FROM_PARTICLES;
        // Zeroed by each part in its loop, in parallel and while its lines
        // are wanted; here only sized (empty: the pass gathers).
        let n = if scatter { bodies.len() } else { 0 };
        pair_sum.resize(n, PairForce::default());
        let particle_bounds = &list.part_bounds;
        let sums = if scatter {
            split_at_bounds(pair_sum, particle_bounds)
        } else {
            particle_bounds.windows(2).map(|_| &mut [][..]).collect()
        };
        let parts: Vec<_> = split_at_bounds(history, &pair_bounds)
            .into_iter()
            .zip(split_at_bounds(pair_force, &pair_bounds))
            .zip(sums)
            .zip(pair_bounds.windows(2).zip(particle_bounds.iter()))
            .map(|(((hist, out), sums), (w, &first))| {
                let keys = &keys[w[0] as usize..w[1] as usize];
                (keys, hist, out, sums, first as usize)
            })
            .collect();
        run_parts(
            parts,
            (0.0f64, 0usize),
            |a, b| (a.0.max(b.0), a.1 + b.1),
            |(keys, hist, out, sums, first)| {
                // One material: the law is a constant of the loop. Without
                // sleepers the loop does not test for them.
                // Not periodic: the separation is the plain difference.
                let one = |_: u16, _: u16| &laws[0];
                let many = |a: u16, b: u16| &laws[a as usize * nm + b as usize];
                let plain = |d: DVec2| d;
                let at = (bodies, keys, hist, out, sums, first, dt, arm_cut);
                match (nm == 1, period) {
                    (true, None) => pair_loop_for(sleepers, at, plain, one),
                    (false, None) => pair_loop_for(sleepers, at, plain, many),
                    (true, Some(l)) => {
                        pair_loop_for(sleepers, at, move |d| nearest_image(d, l), one)
                    }
                    (false, Some(l)) => {
                        pair_loop_for(sleepers, at, move |d| nearest_image(d, l), many)
                    }
                }
            },
        )
    }
}

/// What the per-particle pass reports.
#[derive(Debug, Clone, Copy)]
struct PassResult {
    /// Largest squared displacement since the last neighbour build (m²).
    drift: f64,
    /// Largest speed (m/s).
    fastest: f64,
    /// Every position is finite.
    finite: bool,
    /// Largest wall overlap over the radius.
    wall_overlap_ratio: f64,
    /// Wall bonds broken.
    wall_bonds_broken: usize,
}

impl Default for PassResult {
    fn default() -> Self {
        Self {
            drift: 0.0,
            fastest: 0.0,
            finite: true,
            wall_overlap_ratio: 0.0,
            wall_bonds_broken: 0,
        }
    }
}

impl PassResult {
    fn merge(self, o: Self) -> Self {
        Self {
            drift: self.drift.max(o.drift),
            fastest: self.fastest.max(o.fastest),
            finite: self.finite & o.finite,
            wall_overlap_ratio: self.wall_overlap_ratio.max(o.wall_overlap_ratio),
            wall_bonds_broken: self.wall_bonds_broken + o.wall_bonds_broken,
        }
    }
}

/// The contact of body `b` with a wall segment: the force (on the body),
/// the overlap, and whether a bond broke.
#[inline(always)]
fn wall_contact(
    b: &Body,
    seg: &Segment,
    law: &LawCoefficients,
    h: &mut ContactHistory,
    arm_cut: f64,
    dt: f64,
) -> (PairForce, f64, bool) {
    let Some(c) = seg.closest_point(b.position) else {
        h.shear = 0.0;
        return (PairForce::default(), 0.0, false);
    };
    // Normal from the particle towards the wall, as from i to j for pairs.
    let d = c - b.position;
    let r2 = d.length_squared();
    if (r2 >= b.radius * b.radius && !h.bonded) || r2 == 0.0 {
        h.shear = 0.0;
        return (PairForce::default(), 0.0, false);
    }
    let r = r2.sqrt();
    let n = d * (1.0 / r);
    let overlap = b.radius - r;
    let t = n.perp();
    let vn = b.velocity.dot(n);
    let cut = arm_cut * overlap;
    let vt = b.velocity.dot(t) + b.angular_velocity * (b.radius - cut);
    let (fnorm, ft, broke) = contact_kernel(law, overlap, vn, vt, 1.0 / b.inv_mass, dt, h);
    let force = PairForce {
        force: ft * t - fnorm * n,
        ft,
        ft_cut: ft * cut,
    };
    (force, overlap, broke)
}

/// `2/ω · (√(1+ζ²) − ζ)`: the stability limit of central differences on a
/// damped oscillator.
fn step_limit(omega2: f64, zeta: f64) -> f64 {
    2.0 / omega2.sqrt() * ((1.0 + zeta * zeta).sqrt() - zeta)
}

/// The largest stable step (s) of central differences on one oscillator of
/// angular frequency² `omega2` (1/s²) and damping ratio `zeta` (viscous
/// dashpots), under PFC local damping `alpha`.
///
/// Without local damping it is `2/ω · (√(1+ζ²) − ζ)`. In the mode that
/// limits the step every velocity component flips sign each step against
/// its force, so local damping multiplies the whole force, springs and
/// dashpots, by `1 + α`: `ω² → (1+α) ω²`, `ζ → √(1+α) ζ`. Checked against
/// the iteration of one damped oscillator to four digits for α up to 0.7
/// and ζ up to 0.5. The engine's critical step applies it disk by disk;
/// layers with springs of their own (the bonds) check theirs with it.
///
/// ```
/// use dome_contact::damped_step_limit;
/// // Undamped: the textbook 2/ω.
/// assert!((damped_step_limit(4.0, 0.0, 0.0) - 1.0).abs() < 1e-15);
/// // PFC's default α = 0.7 lowers it by √1.7.
/// assert!((damped_step_limit(4.0, 0.0, 0.7) - 1.0 / 1.7f64.sqrt()).abs() < 1e-15);
/// ```
pub fn damped_step_limit(omega2: f64, zeta: f64, alpha: f64) -> f64 {
    let gain = 1.0 + alpha;
    step_limit(gain * omega2, gain.sqrt() * zeta)
}

/// The parts of each disk's stable step, gathered once per estimate.
struct DiskLimits {
    own: Vec<StiffnessBlock>,
    coupling: Vec<f64>,
    zeta: Vec<f64>,
    touched: Vec<bool>,
    hook_omega2: Vec<f64>,
    hook_rate: Vec<f64>,
    implicit: bool,
    alpha: f64,
    /// The limit at each block's trace: a lower bound of the disk's (s).
    floor: Vec<f64>,
}

impl DiskLimits {
    /// A touching disk's limit at frequency² `w2`; it falls as `w2` grows.
    fn limit_at(&self, i: usize, w2: f64) -> f64 {
        // Implicit dashpots leave the springs' limit (`DampingBlock`).
        let z = if self.implicit {
            self.zeta[i]
        } else {
            self.zeta[i].max(self.hook_rate[i] / (2.0 * w2.sqrt()))
        };
        damped_step_limit(w2, z, self.alpha)
    }

    /// The hook's part is its own row sum, which bounds its block's
    /// eigenvalue and couplings together.
    fn w2_of(&self, i: usize, block: f64) -> f64 {
        block + self.coupling[i] + self.hook_omega2[i]
    }

    /// Disk `i`'s limit at its block's largest eigenvalue (s).
    fn exact(&self, i: usize) -> f64 {
        if self.touched[i] {
            self.limit_at(i, self.w2_of(i, self.own[i].largest_eigenvalue()))
        } else {
            self.floor[i]
        }
    }
}

/// The symmetric 3 × 3 block of one disk's own degrees of freedom in the
/// mass-normalised stiffness (x, y, rotation), summed from rank-one springs.
#[derive(Debug, Clone, Copy, Default)]
struct StiffnessBlock {
    /// `xx, xy, xθ, yy, yθ, θθ` (1/s²).
    entries: [f64; 6],
}

impl StiffnessBlock {
    /// Add the spring `k a aᵀ` (`k` in N/m, `a` in 1/√kg).
    fn add(&mut self, a: [f64; 3], k: f64) {
        let e = &mut self.entries;
        e[0] += k * a[0] * a[0];
        e[1] += k * a[0] * a[1];
        e[2] += k * a[0] * a[2];
        e[3] += k * a[1] * a[1];
        e[4] += k * a[1] * a[2];
        e[5] += k * a[2] * a[2];
    }

    /// The trace (1/s²): the sum of the eigenvalues, so no smaller than
    /// the largest of them (all are ≥ 0).
    fn trace(&self) -> f64 {
        let [a, _, _, d, _, f] = self.entries;
        a + d + f
    }

    /// The largest eigenvalue (1/s²), by the trigonometric solution of the
    /// characteristic cubic; never below the largest diagonal entry (as the
    /// true one is not), nor above the trace (the block is positive
    /// semi-definite): rounding cannot take it outside what the true value
    /// obeys.
    fn largest_eigenvalue(&self) -> f64 {
        let [a, b, c, d, e, f] = self.entries;
        let trace = a + d + f;
        let diagonal = a.max(d).max(f);
        let off = b * b + c * c + e * e;
        if off == 0.0 {
            return diagonal;
        }
        let q = trace / 3.0;
        let p = (((a - q).powi(2) + (d - q).powi(2) + (f - q).powi(2) + 2.0 * off) / 6.0).sqrt();
        let (a, d, f) = ((a - q) / p, (d - q) / p, (f - q) / p);
        let (b, c, e) = (b / p, c / p, e / p);
        let det = a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c);
        let phi = (0.5 * det).clamp(-1.0, 1.0).acos() / 3.0;
        let largest = q + 2.0 * p * phi.cos();
        if largest.is_finite() {
            largest.max(diagonal).min(trace)
        } else {
            trace
        }
    }
}

/// Sign with `sign0(0) = 0` (f64::signum gives ±1 at zero).
#[inline(always)]
fn sign0(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// PFC local damping of one force vector, per component.
#[inline(always)]
fn local_damping(f: DVec2, v: DVec2, alpha: f64) -> DVec2 {
    DVec2::new(
        f.x - alpha * f.x.abs() * sign0(v.x),
        f.y - alpha * f.y.abs() * sign0(v.y),
    )
}

/// Add to the sorted `keys` the bonded contacts of the old list that the
/// broad phase no longer sees (a bond holds across a gap wider than the
/// skin). Returns whether any was added.
fn keep_bonded(keys: &mut Vec<u64>, old_keys: &[u64], old_hist: &[ContactHistory]) -> bool {
    let missing: Vec<u64> = old_keys
        .iter()
        .zip(old_hist)
        .filter(|(k, h)| h.bonded && keys.binary_search(k).is_err())
        .map(|(k, _)| *k)
        .collect();
    if missing.is_empty() {
        return false;
    }
    keys.extend(missing);
    keys.sort_unstable();
    true
}

/// History for the sorted `keys`, copied from the sorted old list where a
/// contact was already there (merge join, in parallel chunks), fresh otherwise.
fn carry_history<T: Copy + Default + Send + Sync>(
    keys: &[u64],
    old_keys: &[u64],
    old_hist: &[T],
) -> Vec<T> {
    let mut out = vec![T::default(); keys.len()];
    out.par_chunks_mut(4096)
        .zip(keys.par_chunks(4096))
        .for_each(|(out, keys)| {
            let mut o = old_keys.partition_point(|&k| k < keys[0]);
            for (slot, &k) in out.iter_mut().zip(keys) {
                while o < old_keys.len() && old_keys[o] < k {
                    o += 1;
                }
                if o < old_keys.len() && old_keys[o] == k {
                    *slot = old_hist[o];
                }
            }
        });
    out
}

/// The contact law for one contact: returns the normal force (repulsive
/// positive), the tangential force on the first body along `perp(n)`, and
/// whether a bond broke. `vn` is the approach speed, `vt` the tangential
/// slip speed of the first body relative to the second.
#[inline(always)]
fn contact_kernel(
    law: &LawCoefficients,
    overlap: f64,
    vn: f64,
    vt: f64,
    meff: f64,
    dt: f64,
    h: &mut ContactHistory,
) -> (f64, f64, bool) {
    let mut cn = meff * law.gamma_n;
    let mut ct = meff * law.gamma_t;
    if law.two_zeta_sqrt_kn != 0.0 || law.two_zeta_sqrt_ks != 0.0 {
        let s = meff.sqrt();
        cn += law.two_zeta_sqrt_kn * s;
        ct += law.two_zeta_sqrt_ks * s;
    }
    let fn_spring = law.kn * overlap;
    let fnorm = fn_spring + cn * vn;
    h.shear += vt * dt;
    let fs_spring = law.ks * h.shear;
    let mut ft = -(fs_spring + ct * vt);
    let mut broke = false;
    if h.bonded {
        if -fn_spring >= law.bond_tensile || fs_spring.abs() >= law.bond_shear {
            h.bonded = false;
            broke = true;
        } else {
            return (fnorm, ft, false);
        }
    }
    if overlap <= 0.0 {
        // A bond just broke across a gap: nothing touches any more.
        h.shear = 0.0;
        return (0.0, 0.0, broke);
    }
    let limit = law.cohesion + law.mu * fnorm.abs();
    let mag = ft.abs();
    if mag > limit {
        // Slide: scale the total shear force to the limit and set the spring
        // so that it is consistent (as LAMMPS's gran/hooke/history does).
        let ratio = limit / mag;
        if law.ks > 0.0 {
            let viscous = ct * vt / law.ks;
            h.shear = ratio * (h.shear + viscous) - viscous;
        }
        ft *= ratio;
    }
    (fnorm, ft, broke)
}

/// Split `data` into the pieces `[bounds[b], bounds[b + 1])`, where `bounds`
/// starts at 0 and ends at `data.len()`.
fn split_at_bounds<'a, T>(mut data: &'a mut [T], bounds: &[u32]) -> Vec<&'a mut [T]> {
    let mut parts = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = std::mem::take(&mut data).split_at_mut((w[1] - w[0]) as usize);
        parts.push(head);
        data = tail;
    }
    parts
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::law::{ContactLaw, Dashpot};
    use crate::particles::Fixity;

    /// Three disks in a row on a floor, stepped until their list is built.
    fn row() -> Engine {
        let mut e = Engine::new(
            EngineConfig::default(),
            ContactModel::uniform(ContactLaw::default()).unwrap(),
        )
        .unwrap();
        e.add_wall(Wall::segment(
            DVec2::new(-10.0, 0.0),
            DVec2::new(10.0, 0.0),
            0,
        ))
        .unwrap();
        for x in [0.0, 1.99, 3.98] {
            e.add_particle(ParticleSpec::new(DVec2::new(x, 1.0), 1.0, 2500.0))
                .unwrap();
        }
        e.run(10).unwrap();
        assert!(e.list.keys.len() >= 2 && !e.list_stale);
        e
    }

    #[test]
    fn a_loaded_engine_indexes_its_list_again_from_the_keys() {
        let mut e = row();
        let mut damaged = e.clone_via_bytes();
        // Damaged indices are not trusted: rebuilt, the same steps follow.
        damaged.list.row_start[1] = 999;
        let mut loaded: Engine =
            postcard::from_bytes(&postcard::to_stdvec(&damaged).unwrap()).unwrap();
        assert_eq!(loaded.list.row_start, e.list.row_start);
        assert_eq!(loaded.list.part_bounds, e.list.part_bounds);
        e.run(50).unwrap();
        loaded.run(50).unwrap();
        assert_eq!(e.particles.body, loaded.particles.body);
    }

    #[test]
    fn a_loaded_engine_with_bad_neighbour_keys_is_refused() {
        let bad_keys: [fn(&mut Vec<u64>); 2] = [
            |k| k.swap(0, 1),      // unsorted
            |k| k[0] = pack(0, 7), // a particle that does not exist
        ];
        for damage in bad_keys {
            let mut e = row().clone_via_bytes();
            damage(&mut e.list.keys);
            let bytes = postcard::to_stdvec(&e).unwrap();
            // Indexed unchecked, the first would give wrong sums, the
            // second an index out of bounds.
            assert!(postcard::from_bytes::<Engine>(&bytes).is_err());
        }
    }

    impl Engine {
        fn clone_via_bytes(&self) -> Engine {
            postcard::from_bytes(&postcard::to_stdvec(self).unwrap()).unwrap()
        }
    }

    /// One test pair for [`contacts_at_once`]: the disks' radii (m), the
    /// gap between their surfaces (m, negative: overlap), the direction,
    /// the velocities (m/s, rad/s), the spring before the step (m) and
    /// which of the test laws applies.
    type TestPair = (f64, f64, f64, f64, [f64; 6], f64, usize);

    fn test_pair() -> impl proptest::strategy::Strategy<Value = TestPair> {
        use proptest::prelude::*;
        (
            1.0..2.0f64,
            1.0..2.0f64,
            // Mostly overlapping; now and then exactly touching (gap 0).
            prop_oneof![9 => -0.05..-1e-6f64, 1 => Just(0.0)],
            0.0..std::f64::consts::TAU,
            proptest::array::uniform6(-2.0..2.0f64),
            // Small springs stick, large ones slide.
            -0.02..0.02f64,
            0..4usize,
        )
    }

    proptest::proptest! {
        /// The pair loop's SIMD lanes give, to the bit, what one pair at a
        /// time gives: sticking and sliding, dashpots by rate and by
        /// restitution, cohesion, no shear spring, each lane's own law or
        /// one for all; a group with a pair just touching is left
        /// to the one-at-a-time path.
        #[test]
        fn pairs_at_once_match_one_at_a_time_to_the_bit(
            pairs in proptest::array::uniform4(test_pair()),
            shared_law in proptest::bool::ANY,
        ) {
            let laws = [
                ContactLaw::default(),
                ContactLaw {
                    cohesion: 2.0e8,
                    normal_dashpot: Dashpot::Rate(30.0),
                    shear_dashpot: Dashpot::Rate(10.0),
                    ..ContactLaw::default()
                },
                ContactLaw {
                    friction: 0.0,
                    normal_dashpot: Dashpot::Restitution(0.5),
                    shear_dashpot: Dashpot::Restitution(0.8),
                    ..ContactLaw::default()
                },
                ContactLaw {
                    shear_stiffness: 0.0,
                    normal_dashpot: Dashpot::Restitution(0.3),
                    ..ContactLaw::default()
                },
            ]
            .map(|l| l.coefficients());
            let law_of_lane = |l: usize| &laws[if shared_law { 1 } else { pairs[l].6 }];
            let mut bodies = Vec::new();
            for (l, &(r1, r2, gap, angle, v, _, _)) in pairs.iter().enumerate() {
                let at = DVec2::new(100.0 * l as f64, 0.0);
                let body = |position, radius, velocity, spin| Body {
                    position,
                    velocity,
                    angular_velocity: spin,
                    radius,
                    inv_mass: 1.0 / (2500.0 * std::f64::consts::PI * radius * radius),
                    material: 0,
                    fixity: Fixity::default(),
                    asleep: false,
                };
                let n = DVec2::from_angle(angle);
                bodies.push(body(at, r1, DVec2::new(v[0], v[1]), v[2]));
                bodies.push(body(at + (r1 + r2 + gap) * n, r2, DVec2::new(v[3], v[4]), v[5]));
            }
            let keys: Vec<u64> = (0..LANES).map(|l| pack(2 * l, 2 * l + 1)).collect();
            let start: Vec<ContactHistory> = pairs
                .iter()
                .map(|p| ContactHistory { shear: p.5, bonded: false, loaded: true })
                .collect();
            let (dt, arm_cut) = (1e-4, 0.5);
            // One at a time, each lane with its own law.
            let (mut hist, mut out) = (start.clone(), vec![PairForce::default(); LANES]);
            let mut worst = (0.0, 1.0);
            for k in 0..LANES {
                let run = PairRunOf {
                    bodies: &bodies,
                    keys: &keys,
                    first: 0,
                    dt,
                    arm_cut,
                    law_of: |_: u16, _: u16| law_of_lane(k),
                    image: |d: DVec2| d,
                };
                one_contact::<false>(k, &run, &mut hist, &mut out, &mut [], &mut worst);
            }
            let p: [&Body; LANES] = std::array::from_fn(|l| &bodies[2 * l]);
            let q: [&Body; LANES] = std::array::from_fn(|l| &bodies[2 * l + 1]);
            let at_once = contacts_at_once(
                p,
                q,
                std::array::from_fn(|l| q[l].position - p[l].position),
                std::array::from_fn(law_of_lane),
                std::array::from_fn(|l| start[l].shear),
                dt,
                arm_cut,
            );
            // Exactly touching, or apart by rounding: no overlap.
            let touching_only = (0..LANES)
                .any(|l| p[l].radius + q[l].radius - (q[l].position - p[l].position).length() <= 0.0);
            match at_once {
                None => proptest::prop_assert!(touching_only),
                Some((forces, overlaps, springs)) => {
                    proptest::prop_assert!(!touching_only);
                    for l in 0..LANES {
                        let bits = |c: &PairForce| [c.force.x, c.force.y, c.ft, c.ft_cut].map(f64::to_bits);
                        proptest::prop_assert_eq!(bits(&forces[l]), bits(&out[l]), "lane {}", l);
                        proptest::prop_assert_eq!(springs[l].to_bits(), hist[l].shear.to_bits());
                        let r = (q[l].position - p[l].position).length();
                        proptest::prop_assert_eq!(overlaps[l].to_bits(), (p[l].radius + q[l].radius - r).to_bits());
                    }
                }
            }
        }
    }
}
