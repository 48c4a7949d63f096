//! The scene: everything a run needs, as TOML (unknown fields refused).

use dome_bond::{DashpotScheme, Rheology};
use dome_conduit::{DiskRows, FlowHistory};
use serde::{Deserialize, Serialize};

use crate::error::SceneError;

/// A whole scene. See `scenes/quick.toml` for a commented example.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A name for outputs.
    pub name: String,
    /// Floor and conduit.
    pub geometry: Geometry,
    /// Core and talus.
    pub materials: Materials,
    /// The core's bonds (the Bingham rheology).
    pub bonds: Bonds,
    /// Particle sizes.
    pub particles: ParticleSizes,
    /// The eruption rate history (3D, m³/s).
    pub feeding: FlowHistory,
    /// The core→talus rule.
    pub phase: PhaseSettings,
    /// Regions filled with disks at the start (`[[regions]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<Region>,
    /// Duration, step and outputs.
    pub run: RunSettings,
}

/// Floor and conduit (MODEL.md §2). The conduit axis is at x = 0 and the
/// floor at y = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Floor extent each side of the axis (m).
    pub floor_half_width: f64,
    /// Conduit width in 2D, `L` (m).
    pub conduit_width: f64,
    /// Depth of conduit that is modelled (m): magma fills it at the start.
    pub conduit_depth: f64,
    /// Equivalent 3D conduit radius `r` (m): the out-of-plane width of every
    /// disk is `w_c = π r² / L` (Eq. A.12).
    pub conduit_radius_3d: f64,
    /// Floor topography: `[x, y]` vertices (m), x increasing, spanning the
    /// floor; the floor is this polyline, cut by the conduit, whose walls
    /// drop from where it crosses `x = ±L/2`. Absent: flat at y = 0. The
    /// conduit is modelled below y = 0, so the vent should stay near it;
    /// dome heights, the profile and the phase rule's "above the floor"
    /// are measured from the local floor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topography: Option<Vec<[f64; 2]>>,
}

impl Geometry {
    /// The floor and conduit walls as two polylines `(x, y)` (m): from the
    /// left end of the floor to the left conduit wall's foot at `bottom`,
    /// and from the right wall's foot to the right end.
    pub fn walls(&self, bottom: f64) -> [Vec<(f64, f64)>; 2] {
        let half = 0.5 * self.conduit_width;
        let w = self.floor_half_width;
        let vertices = self.topography.iter().flatten();
        let mut left = vec![(-w, self.floor_height(-w))];
        left.extend(
            vertices
                .clone()
                .filter(|p| p[0] > -w && p[0] < -half)
                .map(|p| (p[0], p[1])),
        );
        left.extend([(-half, self.floor_height(-half)), (-half, bottom)]);
        let mut right = vec![(half, bottom), (half, self.floor_height(half))];
        right.extend(
            vertices
                .filter(|p| p[0] > half && p[0] < w)
                .map(|p| (p[0], p[1])),
        );
        right.push((w, self.floor_height(w)));
        [left, right]
    }

    /// The floor's height (m) at `x`: the topography, linear between
    /// vertices and flat beyond them, or 0.
    pub fn floor_height(&self, x: f64) -> f64 {
        let Some(points) = &self.topography else {
            return 0.0;
        };
        match points.iter().position(|p| p[0] >= x) {
            None => points.last().map_or(0.0, |p| p[1]),
            Some(0) => points[0][1],
            Some(k) => {
                let (a, b) = (points[k - 1], points[k]);
                a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0])
            }
        }
    }
}

/// A region packed with disks of one material at the start: a rectangle or
/// a polygon, filled on a hexagonal lattice of pitch `2R(1 + spread)`
/// (radii drawn as the conduit's), so no two disks overlap. Scenes other
/// than domes are built from these: a granular column, a slump test, a
/// pre-existing dome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// `"core"` (bonded to its core neighbours) or `"talus"`.
    pub material: RegionMaterial,
    /// Lower-left and upper-right corners `[x0, y0, x1, y1]` (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rectangle: Option<[f64; 4]>,
    /// Polygon vertices `[x, y]` (m), in order, at least 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polygon: Option<Vec<[f64; 2]>>,
}

/// The material a region is filled with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionMaterial {
    /// Bonded magma.
    Core,
    /// Unbonded talus.
    Talus,
}

impl Region {
    /// The region as a polygon (m).
    pub fn vertices(&self) -> Vec<[f64; 2]> {
        match (&self.rectangle, &self.polygon) {
            (Some([x0, y0, x1, y1]), _) => vec![[*x0, *y0], [*x1, *y0], [*x1, *y1], [*x0, *y1]],
            (None, Some(p)) => p.clone(),
            (None, None) => Vec::new(),
        }
    }

    /// Whether `(x, y)` is inside (even–odd rule).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let v = self.vertices();
        let mut inside = false;
        for k in 0..v.len() {
            let (a, b) = (v[k], v[(k + 1) % v.len()]);
            if (a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]) {
                inside = !inside;
            }
        }
        inside
    }
}

/// One material's mechanics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Density (kg/m³).
    pub density: f64,
    /// Young's modulus of the contacts (Pa): `k_n = E w_c / 2` (Eq. 9),
    /// `k_s = k_n`.
    pub youngs_modulus: f64,
    /// Friction angle (degrees); `μ = tan φ`.
    pub friction_angle: f64,
    /// Coefficient of restitution of the contacts' normal dashpot (in
    /// (0, 1]; none by default, as the paper's model). A physical
    /// dissipation for rock on rock, beside or instead of the local damping,
    /// which is not Galilean invariant and brakes a free fall to
    /// `(1 − α) g` (docs/speed-accuracy.md, "Local damping α and the
    /// dome"). The talus's also sets the contacts with the floor and the
    /// unlike ones (core on talus or floor), under either `mixing`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f64>,
}

/// Core and talus (Table 3), and how contacts between unlike materials
/// (core–talus, and either against the floor and conduit walls, which are
/// rock with the talus's properties) are set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Materials {
    /// Ductile bonded magma.
    pub core: Material,
    /// Frictional carapace.
    pub talus: Material,
    /// The law of unlike contacts. Default `talus`.
    #[serde(default)]
    pub mixing: Mixing,
    /// Friction angle (degrees) of the conduit's two walls, against
    /// whatever touches them; their stiffness stays the floor's. Default:
    /// the floor's (rock with the talus's friction under either `mixing`).
    /// The paper's conduit has rigid walls and names no friction for them.
    /// The magma's ascent is imposed by the piston, so the walls' friction
    /// changes what the piston must push, not the flux: against frictional
    /// walls the bonded column jams and slips, and the disks over the piston
    /// carry several times the overburden. It does change the young dome:
    /// with frictionless walls SHV's 3 m dome stood 5.6 % higher at 10 days
    /// (four seeds; docs/speed-accuracy.md, "Rotational inertia scaling and
    /// the conduit's walls").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conduit_wall_friction_angle: Option<f64>,
}

/// The law of a contact between unlike materials.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mixing {
    /// The talus's law (stiffness and friction) for every unlike contact.
    #[default]
    Talus,
    /// PFC2D's rule for ball properties: the two stiffnesses in series,
    /// `k = k₁k₂/(k₁+k₂)` with each ball's `k = E w_c`, and the smaller
    /// friction, `μ = min(μ₁, μ₂)`. Like contacts keep Eq. 9, `E w_c / 2`,
    /// which is this rule for two equal balls. With a frictionless core, core
    /// slides on talus and on the floor.
    Pfc,
}

/// The core's parallel bonds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bonds {
    /// Bond shear strength `τ_max` (Pa).
    pub shear_strength: f64,
    /// Bond tensile strength over the shear strength (dimensionless, > 0).
    /// Default 1; the paper gives none. A core that holds together in
    /// shear (`dome_bond::rheometer::holding_law`) has 10.
    #[serde(default = "one")]
    pub tensile_ratio: f64,
    /// Bond stiffness per unit area (Pa/m), normal and shear.
    pub stiffness: f64,
    /// What the bond does at its strength.
    pub rheology: Rheology,
    /// Reach (gap over the radius) within which bonds hold (dimensionless,
    /// in [0, 1]), and form unless `form_gap_ratio` says otherwise.
    pub reach_ratio: f64,
    /// Gap over the radius up to which bonds form and re-form
    /// (dimensionless, in [0, reach_ratio]); default: the reach.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub form_gap_ratio: Option<f64>,
    /// How the rate mode's viscous element is integrated: `"explicit"`
    /// (the default: its bound `η Δt < m L₀ / (3A)` may set the step) or
    /// `"implicit"` (stable at any `η Δt`: the step is the springs', at the
    /// price of an inertia `2cΔt` added along the dashpots; see
    /// docs/speed-accuracy.md).
    #[serde(default, skip_serializing_if = "is_explicit")]
    pub dashpots: DashpotScheme,
    /// Changes of the strength given to magma injected after a trigger
    /// (the Pelean experiment: 40 MPa once R_2D reaches 105 m). Triggers are
    /// checked at output times.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub schedule: Vec<StrengthChange>,
}

impl Bonds {
    /// The gap over the radius up to which bonds form and re-form.
    pub fn form_gap(&self) -> f64 {
        self.form_gap_ratio.unwrap_or(self.reach_ratio)
    }
}

/// A change of the injected magma's bond strength.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrengthChange {
    /// Trigger: the dome's mean 2D radius reaches this (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_2d_above: Option<f64>,
    /// Trigger: the simulated time reaches this (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_after: Option<f64>,
    /// New bond shear strength for magma injected from then on (Pa); its
    /// tensile strength is [`Bonds::tensile_ratio`] times it.
    pub shear_strength: f64,
}

/// Particle radii: uniform in `radius × (1 ± spread)`, seeded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSizes {
    /// Mean radius (m).
    pub radius: f64,
    /// Relative half-width of the radius range (dimensionless, in [0, 0.3]).
    pub spread: f64,
    /// Seed of the draw.
    pub seed: u64,
    /// Disk area the conduit's rows deliver per area of magma erupted
    /// (dimensionless, in (0, 0.9]). Absent (the default, which keeps the
    /// scenes' results): the piston rises at the history's ascent speed,
    /// and the delivered area is the fill of a row, whole disks of
    /// spacing `2R(1 + spread)` across the conduit (`Scene::conduit_rows`).
    /// That fill depends on how many disks fit: in a 30 m conduit 0.645
    /// at R = 1.5, 2.25 and 4.5 m, but 0.573 at 3 m, so a 3 m dome gets
    /// 11 % less magma. Given: the piston rises `feed_fill / row_fill`
    /// times faster, so every radius delivers the same area. A dome's
    /// disks fill about 0.81 of the area under its profile, so 0.81 makes
    /// the dome's volume about the erupted volume (MODEL.md §2: 2D
    /// volumes equal 3D volumes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feed_fill: Option<f64>,
}

/// The core→talus rule (MODEL.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSettings {
    /// Solidus pressure (Pa): core above the floor whose largest principal
    /// compressive stress falls to it turns to talus. Give this or
    /// `temperature`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solidus_pressure: Option<f64>,
    /// Magma temperature (K): the solidus pressure is where the
    /// Melnik–Sparks solidus reaches it, on the branch above the fit's
    /// maximum at 0.393 MPa (searched in 0.4–200 MPa).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
    /// Steps between checks.
    pub interval: u64,
    /// Checks over which each particle's pressure is averaged (an
    /// exponential mean, weight `1/n`); the pressure is also averaged over
    /// the particle and the disks it touches. Default 20.
    #[serde(default = "default_smoothing")]
    pub smoothing_checks: u32,
    /// Which stress the rule compares with the solidus pressure. Default
    /// `slab`, the true stress.
    #[serde(default)]
    pub stress_reading: StressReading,
}

/// The stress the phase rule reads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StressReading {
    /// Not a particle's stress but the overburden above it: `φ ρ g d`, with
    /// `d` the depth of its centre below the dome's surface at its `x`, `ρ`
    /// the core density and `φ` the dome's solid fraction (disk area over
    /// the area under the surface profile). The pressure a magma would feel
    /// under its own roof: free of the force-chain scatter of a granular
    /// packing, where a disk off the chains reads almost nothing at any
    /// depth (docs/facade.md). A corrected form, not the paper's.
    Overburden,
    /// The true stress of the disk as a slab of thickness `w_c`:
    /// `σ = Σ x ⊗ f / (π R² w_c)` (Pa).
    #[default]
    Slab,
    /// PFC2D's ball stress, which takes every disk as 1 m thick while the
    /// forces are those of a `w_c`-thick slab (Eq. 9): the true stress times
    /// `w_c / 1 m` (23.56 for the paper's geometry). A possible reading of
    /// the paper's rule (MODEL.md §6; docs/facade.md): with it, 0.4 MPa is
    /// reached about 0.7 m below the surface instead of 16 m, and far fewer
    /// disks turn; but a disk off the force chains still reads almost
    /// nothing, so core and talus end up mixed (docs/facade.md).
    UnitThickness,
}

/// How the time step follows the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepControl {
    /// The fraction of the first step's critical step, kept: a growing dome
    /// gains contacts, bonds and stiffer talus, and its critical step
    /// shrinks (to about half in the quick scene); the run stops with
    /// `UnstableTimeStep` once the step passes the current estimate.
    #[default]
    Fixed,
    /// At every phase check the step is set again to the fraction of the
    /// current critical step (down as the dome stiffens, up if it softens).
    Adaptive,
}

impl StepControl {
    fn is_fixed(&self) -> bool {
        *self == StepControl::Fixed
    }
}

/// Duration, step, acceleration and outputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Simulated duration (s).
    pub duration: f64,
    /// Time step as a fraction of the critical step (bonds and the local
    /// damping included: `local_damping` α lowers it by `√(1+α)`).
    pub time_step_fraction: f64,
    /// Whether the step is kept or follows the critical step as the dome
    /// grows (`"fixed"`, the default, or `"adaptive"`).
    #[serde(default, skip_serializing_if = "StepControl::is_fixed")]
    pub time_step_control: StepControl,
    /// PFC local damping coefficient α (`F ← F − α|F| sign(v)`, gravity in
    /// `F`: a free fall goes at `(1 − α) g`); it also lowers the critical
    /// step by `√(1+α)`. The paper does not give it; the built-in scenes
    /// take PFC's default 0.7, and the dome's shape depends on it
    /// (docs/speed-accuracy.md, "Local damping α and the dome").
    pub local_damping: f64,
    /// Inertial mass over true mass (≥ 1). Gravity is divided by it, so
    /// weights and stresses are unchanged; only inertia grows, which lets the
    /// step grow by its square root (quasi-static acceleration, MODEL.md §10).
    /// With `adaptive_mass_scaling`, the starting and smallest value.
    pub mass_scaling: f64,
    /// Eruption time per mechanical time (≥ 1): the flow history is played
    /// this much faster and the plastic viscosity of `rate` bonds divided by
    /// it, so the Bingham number `τ₀/(η γ̇)` is kept while every strain rate
    /// grows by it (MODEL.md §10). Durations, output times and triggers stay
    /// in eruption time. Default 1. Not with the `paper` rheology, whose
    /// viscosity is tied to the step.
    #[serde(default = "one")]
    pub time_compression: f64,
    /// Every disk's moment of inertia over a solid disk's `m R²/2` (≥ 1;
    /// rotational inertia scaling, on top of `mass_scaling`). With equal
    /// normal and shear contact stiffness a disk's fastest mode is its
    /// contacts' shear with its spin (a contact point moves `1 + 2/f` as
    /// far as the centre), so the step grows by up to `√(3/(1 + 2/f))`:
    /// 1.22 × at 2, 1.41 × at 4, `√3` at most. A dome that grows
    /// quasi-statically barely spins; a rolling disk accelerates as `g sin
    /// θ / (1 + f/2)` (docs/speed-accuracy.md). Default 1.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub rotational_inertia_scaling: f64,
    /// Local mass scaling: the largest factor `f` (≥ 1) by which a disk's
    /// mass and moment of inertia may grow beyond `mass_scaling` where its
    /// own stable step is among the shortest. Every tenth phase check, each
    /// disk whose limit at its own mass stands below `1.1 √f` times the
    /// shortest is made heavier, by `(1.1 √f × shortest / limit)²` and at
    /// most `f`, so that its limit reaches that much (the headroom of 1.1
    /// keeps a contact gained before the next setting from setting the
    /// step); its weight is kept (dome-contact's
    /// `Engine::scale_particle_inertia`), so only inertia grows, and only
    /// where the step is set, as PFC's density scaling and explicit
    /// finite-element codes do. The step grows by up to `√f` where the
    /// disks' limits are narrow (`shv_0.6_spin` at 2: 1.28 × fewer steps).
    /// The quasi-static guard reads `mass_scaling` alone. With
    /// `time_step_control = "adaptive"` only. Default off
    /// (docs/speed-accuracy.md, "Heavier where the step is set").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local_mass_scaling: Option<f64>,
    /// Neighbour-list skin over the mean radius (> 0). The list is rebuilt
    /// when a disk has moved half the skin, and never misses a contact: the
    /// skin trades rebuilds against candidate pairs, not accuracy. Default
    /// 0.3.
    #[serde(default = "default_skin")]
    pub skin_ratio: f64,
    /// Bounds on the extrusion's inertial number (quasi-static guard).
    /// Default warn at 1e-3, stop at 1e-2.
    #[serde(default)]
    pub quasi_static: QuasiStatic,
    /// Talus at rest put to sleep ("model no more than the scene needs").
    /// Default off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sleep: Option<Sleep>,
    /// The mass scaling raised as the dome grows, to hold the extrusion's
    /// inertial number at a target (`run.mass_scaling` is then the
    /// smallest value). Default off: `run.mass_scaling` throughout.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive_mass_scaling: Option<AdaptiveMassScaling>,
    /// Simulated time between outputs (s).
    pub output_interval: f64,
}

/// The quasi-static guard on the inertial number of the extrusion,
/// `I = γ̇ d √(ρ s / p)` (MiDi 2004; see `Simulation::inertial_number`),
/// checked at every phase check. It grows as `c √s` with time compression
/// `c` and mass scaling `s`: gravity-driven motion is only slowed by the
/// devices, the feed is not, and `I` is the ratio of the two rates. Below
/// about 1e-3 a granular flow is quasi-static (MiDi 2004), and the default
/// warns there and stops at 1e-2. The bounds mark the regime, not an
/// error: in the quick scene's ladder (`cargo xtask tradeoff quick`,
/// docs/speed-accuracy.md) H and R_2D already move by 16–25 % from the
/// reference (I = 2.6e-4) at I = 5e-4–8e-4, and by 35–100 % at 3e-3–8e-3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuasiStatic {
    /// Above this, an event records that the run left the quasi-static
    /// regime (dimensionless).
    pub warn: f64,
    /// Above this, the run stops with an error (dimensionless).
    pub stop: f64,
}

/// Sleeping talus: a talus disk that has stayed at rest is frozen where it
/// is (dome-contact's `Engine::update_sleep`), so that neither it nor its
/// contacts with other sleepers cost anything, until the forces on it say
/// it is being disturbed. Decided at every phase check, from the state
/// alone (deterministic, and kept in checkpoints). Core never sleeps.
///
/// A sleeper is held in place by a constraint; the net force on it (its
/// contacts and its weight) is what the constraint carries. A disk put to
/// sleep at rest carries almost nothing; a disk that a flowing neighbour
/// pushes, or whose support went, carries a fraction of its weight and is
/// woken. Fields left out of `[run.sleep]` take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sleep {
    /// A talus disk falls asleep when its speed, `|v| + |ω| R`, has stayed
    /// below this fraction of the history's current ascent speed in the
    /// conduit for `checks` phase checks in a row (dimensionless, > 0).
    pub speed_ratio: f64,
    /// Consecutive calm phase checks before a disk sleeps (≥ 1).
    pub checks: u32,
    /// A sleeper wakes when the net force on it exceeds this fraction of
    /// its weight (dimensionless, > 0).
    pub wake_imbalance: f64,
}

/// Mass scaling that follows the quasi-static guard's inertial number,
/// `I = γ̇ d √(ρ s / p)` (`Simulation::inertial_number`), instead of being
/// fixed. `I` falls as the dome grows (the pressure `ρ g H` grows, and a
/// waning feed slows the shear), so a scaling that is safe on the first
/// day leaves the later, larger and costlier dome with far more inertia
/// headroom than it needs. At every record the scaling is set to
/// `s = (I_target / I₁)²`, `I₁` the inertial number at `s = 1`, bounded
/// to `[run.mass_scaling, max]`, and changed only when that differs from
/// the scaling in use by more than 5 % (each change is an event). The
/// masses and inertias follow and gravity is divided by the new scaling
/// (`Engine::scale_inertia`: weights and stresses unchanged). An adaptive
/// step is set to the scene's fraction of the new critical step; a fixed
/// one grows by `√` of the change, as the critical step does, and is
/// checked against it. Not with the `paper` rheology, whose viscosity is
/// tied to the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveMassScaling {
    /// The inertial number to hold (dimensionless, > 0 and below
    /// `run.quasi_static.stop`). Default 5e-4: the SHV runs at 3 m that
    /// stayed within 5 % of the reference ran at 4–7e-4 after the first day
    /// (docs/speed-accuracy.md).
    pub inertial_number: f64,
    /// The largest mass scaling allowed (≥ `run.mass_scaling`). Default 1e5.
    pub max: f64,
}

impl Default for AdaptiveMassScaling {
    fn default() -> Self {
        Self {
            inertial_number: 5e-4,
            max: 1e5,
        }
    }
}

impl Default for Sleep {
    fn default() -> Self {
        Self {
            speed_ratio: 0.01,
            checks: 10,
            wake_imbalance: 0.1,
        }
    }
}

impl Default for QuasiStatic {
    fn default() -> Self {
        Self {
            warn: 1e-3,
            stop: 1e-2,
        }
    }
}

impl Scene {
    /// Parse a scene from TOML text and check it.
    pub fn from_toml(text: &str) -> Result<Self, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// The scene as TOML text.
    pub fn to_toml(&self) -> Result<String, SceneError> {
        toml::to_string(self).map_err(|e| SceneError::Parse(e.to_string()))
    }

    /// Change one setting by its dotted path in the TOML form, e.g.
    /// `("particles.radius", "4.5")` or `("run.sleep.checks", "20")`; the
    /// value is TOML (a bare word is taken as a string). Missing optional
    /// tables (`run.sleep`) are created. The changed scene is checked as a
    /// whole: an unknown field or an invalid value is refused with the
    /// scene's own errors, and `self` is then left unchanged.
    ///
    /// ```
    /// use dome_sim::Scene;
    /// let mut scene = Scene::builtin("shv_0.6")?;
    /// scene.set("particles.radius", "4.5")?;
    /// assert_eq!(scene.particles.radius, 4.5);
    /// assert!(scene.set("particles.radius", "-1").is_err());
    /// assert!(scene.set("particles.radus", "2").is_err());
    /// assert_eq!(scene.particles.radius, 4.5);
    /// # Ok::<(), dome_sim::SceneError>(())
    /// ```
    pub fn set(&mut self, path: &str, value: &str) -> Result<(), SceneError> {
        let bad = |reason: String| SceneError::BadSetting {
            path: path.to_string(),
            value: value.to_string(),
            reason,
        };
        let mut root: toml::Table =
            toml::from_str(&self.to_toml()?).map_err(|e| bad(e.to_string()))?;
        let mut new = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let keys: Vec<&str> = path.split('.').collect();
        let (last, tables) = keys
            .split_last()
            .filter(|(last, _)| !last.is_empty())
            .ok_or_else(|| bad("empty path".to_string()))?;
        let mut table = &mut root;
        for key in tables {
            let entry = table
                .entry(key.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry
                .as_table_mut()
                .ok_or_else(|| bad(format!("{key} is a value, not a table")))?;
        }
        // `radius = 4` means 4.0 where the scene holds a float.
        if let (Some(toml::Value::Float(_)), toml::Value::Integer(i)) = (table.get(*last), &new) {
            new = toml::Value::Float(*i as f64);
        }
        table.insert(last.to_string(), new);
        *self = Self::from_toml(&toml::to_string(&root).map_err(|e| bad(e.to_string()))?)?;
        Ok(())
    }

    /// The settings whose values differ between `self` and `other`, as
    /// the dotted paths that [`Self::set`] takes (a table present in only
    /// one is one path; an array, such as a flow history, is compared
    /// whole), in the TOML form's order.
    ///
    /// ```
    /// use dome_sim::Scene;
    /// let scene = Scene::builtin("shv_0.6")?;
    /// let mut other = scene.clone();
    /// other.set("particles.radius", "4.5")?;
    /// other.set("run.duration", "86400")?;
    /// assert_eq!(scene.differences(&other)?, ["particles.radius", "run.duration"]);
    /// assert!(scene.differences(&scene)?.is_empty());
    /// # Ok::<(), dome_sim::SceneError>(())
    /// ```
    pub fn differences(&self, other: &Scene) -> Result<Vec<String>, SceneError> {
        let table = |scene: &Scene| {
            toml::from_str::<toml::Table>(&scene.to_toml()?)
                .map_err(|e| SceneError::Parse(e.to_string()))
        };
        let mut paths = Vec::new();
        table_differences(&table(self)?, &table(other)?, "", &mut paths);
        Ok(paths)
    }

    /// The built-in scenes, by name.
    pub fn builtin(name: &str) -> Result<Self, SceneError> {
        Self::from_toml(Self::builtin_source(name)?)
    }

    /// A built-in scene's TOML text, with the comments that say what it
    /// reproduces and why its settings are what they are.
    ///
    /// ```
    /// use dome_sim::Scene;
    /// let text = Scene::builtin_source("shv_0.6").unwrap();
    /// assert!(text.starts_with("# Fig. 13-15, SHV October 1996"));
    /// assert_eq!(Scene::from_toml(text).unwrap(), Scene::builtin("shv_0.6").unwrap());
    /// ```
    pub fn builtin_source(name: &str) -> Result<&'static str, SceneError> {
        Ok(match name {
            "quick" => include_str!("../scenes/quick.toml"),
            "fig6_endogenous" => include_str!("../scenes/fig6_endogenous.toml"),
            "fig6_pelean" => include_str!("../scenes/fig6_pelean.toml"),
            "fig9_s4.8" => include_str!("../scenes/fig9_s4.8.toml"),
            "fig9_s3.425" => include_str!("../scenes/fig9_s3.425.toml"),
            "fig9_s1.96" => include_str!("../scenes/fig9_s1.96.toml"),
            "fig10_tau0.2" => include_str!("../scenes/fig10_tau0.2.toml"),
            "fig10_tau0.6" => include_str!("../scenes/fig10_tau0.6.toml"),
            "fig10_tau0.9" => include_str!("../scenes/fig10_tau0.9.toml"),
            "fig10_tau0.6_local_mass" => include_str!("../scenes/fig10_tau0.6_local_mass.toml"),
            "fig12_radius" => include_str!("../scenes/fig12_radius.toml"),
            "shv_0.6" => include_str!("../scenes/shv_0.6.toml"),
            "shv_0.9" => include_str!("../scenes/shv_0.9.toml"),
            "shv_0.6_coarse" => include_str!("../scenes/shv_0.6_coarse.toml"),
            "shv_0.9_coarse" => include_str!("../scenes/shv_0.9_coarse.toml"),
            "shv_0.6_fast" => include_str!("../scenes/shv_0.6_fast.toml"),
            "shv_0.6_adaptive" => include_str!("../scenes/shv_0.6_adaptive.toml"),
            "shv_0.6_soft" => include_str!("../scenes/shv_0.6_soft.toml"),
            "shv_0.6_spin" => include_str!("../scenes/shv_0.6_spin.toml"),
            "shv_0.6_local_mass" => include_str!("../scenes/shv_0.6_local_mass.toml"),
            other => return Err(SceneError::UnknownScene(other.to_string())),
        })
    }

    /// Names of the built-in scenes: `quick` for tests and the README, one
    /// per experiment of MODEL.md §9, the SHV scenes with three times
    /// larger disks (`shv_0.6_coarse`, `shv_0.9_coarse`: R = 4.5 m), and
    /// `shv_0.6_coarse` at its fastest safe setting (`shv_0.6_fast`: mass
    /// scaling 10³, implicit bond dashpots, talus contacts at 1 GPa, an
    /// adaptive step at 0.96 of the stable estimate; docs/speed-accuracy.md),
    /// and `shv_0.6_fast` with 3 m disks fed at the 1.5 m rows' fill and a
    /// mass scaling that follows the inertial number (`shv_0.6_adaptive`:
    /// slower, but its single runs scatter less, and its six-seed mean came
    /// within 5 % of the seed-7 paper-resolution reference at 5, 10 and 23
    /// days; against the mean of that and a second reference seed it is
    /// 5.7 % low in H at 5 days), and `shv_0.6_adaptive` with every
    /// stiffness halved (`shv_0.6_soft`: 1.42 × fewer steps; its six-seed
    /// mean within 4.6 % of the seed-7 reference at 5, 10 and 23 days), and
    /// `shv_0.6_adaptive` with every stiffness at 0.7 and disks four times
    /// harder to spin (`shv_0.6_spin`: 1.70 × fewer steps than
    /// `shv_0.6_adaptive`, session 28), and `shv_0.6_spin` with the disks
    /// whose own step is shortest made up to twice as heavy
    /// (`shv_0.6_local_mass`: 1.28 × fewer steps than `shv_0.6_spin`, its
    /// six-seed mean within 4.5 % of the reference at 5, 10 and 23 days,
    /// both reference seeds at 5 and 10, session 30), and `fig10_tau0.6`
    /// with that scene's devices on the paper's disks and a mass scaling
    /// of 300 instead of 10⁴ (`fig10_tau0.6_local_mass`, session 35).
    pub const BUILTIN: &'static [&'static str] = &[
        "quick",
        "fig6_endogenous",
        "fig6_pelean",
        "fig9_s4.8",
        "fig9_s3.425",
        "fig9_s1.96",
        "fig10_tau0.2",
        "fig10_tau0.6",
        "fig10_tau0.9",
        "fig10_tau0.6_local_mass",
        "fig12_radius",
        "shv_0.6",
        "shv_0.9",
        "shv_0.6_coarse",
        "shv_0.9_coarse",
        "shv_0.6_fast",
        "shv_0.6_adaptive",
        "shv_0.6_soft",
        "shv_0.6_spin",
        "shv_0.6_local_mass",
    ];

    /// The solidus pressure (Pa) the phase rule uses: given, or from the
    /// temperature through the Melnik–Sparks solidus.
    pub fn solidus_pressure(&self) -> Result<f64, SceneError> {
        match (self.phase.solidus_pressure, self.phase.temperature) {
            (Some(p), None) => {
                if p.is_finite() && p >= 0.0 {
                    Ok(p)
                } else {
                    Err(SceneError::InvalidValue {
                        field: "phase.solidus_pressure",
                        value: p,
                        allowed: "finite and >= 0 Pa",
                    })
                }
            }
            (None, Some(t)) => dome_phase::MeltingCurve::SOLIDUS
                .closure_pressure(t, (0.4e6, 200e6))
                .map_err(|_| SceneError::InvalidValue {
                    field: "phase.temperature",
                    value: t,
                    allowed: "a temperature (K) the solidus reaches between 0.4 and 200 MPa (about 1004-1264 K)",
                }),
            (p, _) => Err(SceneError::InvalidValue {
                field: "phase",
                value: p.unwrap_or(f64::NAN),
                allowed: "exactly one of solidus_pressure and temperature",
            }),
        }
    }

    /// The out-of-plane width of every disk, `w_c = π r² / L` (m).
    pub fn thickness(&self) -> f64 {
        std::f64::consts::PI * self.geometry.conduit_radius_3d.powi(2) / self.geometry.conduit_width
    }

    /// The conduit's rows of core disks (`dome_conduit::DiskRows`): their
    /// spacing, disks per row, and the share of the swept area they fill
    /// when `particles.feed_fill` is absent.
    pub fn conduit_rows(&self) -> DiskRows {
        let p = self.particles;
        DiskRows::new(self.geometry.conduit_width, p.radius, p.spread)
    }

    /// Check every value; the error names the field, the value and what is allowed.
    pub fn validate(&self) -> Result<(), SceneError> {
        let g = &self.geometry;
        positive("geometry.floor_half_width", g.floor_half_width)?;
        positive("geometry.conduit_width", g.conduit_width)?;
        positive("geometry.conduit_depth", g.conduit_depth)?;
        positive("geometry.conduit_radius_3d", g.conduit_radius_3d)?;
        if g.floor_half_width <= 0.5 * g.conduit_width {
            return Err(SceneError::InvalidValue {
                field: "geometry.floor_half_width",
                value: g.floor_half_width,
                allowed:
                    "more than half the conduit width (the floor and conduit walls would overlap)",
            });
        }
        if let Some(points) = &g.topography {
            if points.len() < 2 {
                return Err(SceneError::InvalidValue {
                    field: "geometry.topography",
                    value: points.len() as f64,
                    allowed: "at least 2 vertices",
                });
            }
            finite_coordinates("geometry.topography", points.iter().flatten())?;
            for w in points.windows(2) {
                if w[1][0] <= w[0][0] {
                    return Err(SceneError::InvalidValue {
                        field: "geometry.topography",
                        value: w[1][0],
                        allowed: "x strictly increasing",
                    });
                }
            }
            let (first, last) = (points[0][0], points[points.len() - 1][0]);
            if first > -0.5 * g.conduit_width || last < 0.5 * g.conduit_width {
                return Err(SceneError::InvalidValue {
                    field: "geometry.topography",
                    value: if first > -0.5 * g.conduit_width {
                        first
                    } else {
                        last
                    },
                    allowed: "vertices on both sides of the conduit (x < -L/2 and x > L/2)",
                });
            }
        }
        for region in &self.regions {
            match (&region.rectangle, &region.polygon) {
                (Some([x0, y0, x1, y1]), None) => {
                    finite_coordinates("regions.rectangle", [x0, y0, x1, y1])?;
                    if x1 <= x0 || y1 <= y0 {
                        return Err(SceneError::InvalidValue {
                            field: "regions.rectangle",
                            value: (x1 - x0).min(y1 - y0),
                            allowed: "[x0, y0, x1, y1] with x1 > x0 and y1 > y0",
                        });
                    }
                }
                (None, Some(p)) => {
                    if p.len() < 3 || p.iter().flatten().any(|v| !v.is_finite()) {
                        return Err(SceneError::InvalidValue {
                            field: "regions.polygon",
                            value: p.len() as f64,
                            allowed: "at least 3 vertices with finite coordinates (m)",
                        });
                    }
                }
                _ => {
                    return Err(SceneError::InvalidValue {
                        field: "regions",
                        value: f64::NAN,
                        allowed: "exactly one of rectangle and polygon per region",
                    })
                }
            }
        }
        let materials = [
            (
                &self.materials.core,
                [
                    "materials.core.density",
                    "materials.core.youngs_modulus",
                    "materials.core.friction_angle",
                    "materials.core.restitution",
                ],
            ),
            (
                &self.materials.talus,
                [
                    "materials.talus.density",
                    "materials.talus.youngs_modulus",
                    "materials.talus.friction_angle",
                    "materials.talus.restitution",
                ],
            ),
        ];
        for (m, [density, modulus, angle, restitution]) in materials {
            if let Some(e) = m.restitution {
                if !(e.is_finite() && e > 0.0 && e <= 1.0) {
                    return Err(SceneError::InvalidValue {
                        field: restitution,
                        value: e,
                        allowed: "in (0, 1]",
                    });
                }
            }
            positive(density, m.density)?;
            positive(modulus, m.youngs_modulus)?;
            friction_angle(angle, m.friction_angle)?;
        }
        if let Some(phi) = self.materials.conduit_wall_friction_angle {
            friction_angle("materials.conduit_wall_friction_angle", phi)?;
        }
        positive("bonds.shear_strength", self.bonds.shear_strength)?;
        positive("bonds.stiffness", self.bonds.stiffness)?;
        if let Rheology::Rate { viscosity } = self.bonds.rheology {
            positive("bonds.rheology.viscosity", viscosity)?;
        }
        positive("bonds.tensile_ratio", self.bonds.tensile_ratio)?;
        let reach = self.bonds.reach_ratio;
        if !(reach.is_finite() && (0.0..=1.0).contains(&reach)) {
            return Err(SceneError::InvalidValue {
                field: "bonds.reach_ratio",
                value: reach,
                allowed: "in [0, 1]",
            });
        }
        if let Some(gap) = self.bonds.form_gap_ratio {
            if !(gap.is_finite() && (0.0..=reach).contains(&gap)) {
                return Err(SceneError::InvalidValue {
                    field: "bonds.form_gap_ratio",
                    value: gap,
                    allowed: "in [0, bonds.reach_ratio]",
                });
            }
        }
        positive("particles.radius", self.particles.radius)?;
        let spread = self.particles.spread;
        if !(spread.is_finite() && (0.0..=0.3).contains(&spread)) {
            return Err(SceneError::InvalidValue {
                field: "particles.spread",
                value: spread,
                allowed: "in [0, 0.3]",
            });
        }
        if let Some(fill) = self.particles.feed_fill {
            if !(fill.is_finite() && fill > 0.0 && fill <= 0.9) {
                return Err(SceneError::InvalidValue {
                    field: "particles.feed_fill",
                    value: fill,
                    allowed: "in (0, 0.9]",
                });
            }
        }
        if 2.0 * self.particles.radius * (1.0 + spread) >= g.conduit_width {
            return Err(SceneError::InvalidValue {
                field: "particles.radius",
                value: self.particles.radius,
                allowed: "small enough that a disk fits the conduit",
            });
        }
        self.feeding
            .validate()
            .map_err(|e| SceneError::Feeding(e.to_string()))?;
        self.solidus_pressure()?;
        for change in &self.bonds.schedule {
            positive("bonds.schedule.shear_strength", change.shear_strength)?;
            match (change.radius_2d_above, change.time_after) {
                (Some(r), None) => positive("bonds.schedule.radius_2d_above", r)?,
                (None, Some(t)) => {
                    if !(t.is_finite() && t >= 0.0) {
                        return Err(SceneError::InvalidValue {
                            field: "bonds.schedule.time_after",
                            value: t,
                            allowed: "finite and >= 0 s",
                        });
                    }
                }
                _ => {
                    return Err(SceneError::InvalidValue {
                        field: "bonds.schedule",
                        value: f64::NAN,
                        allowed: "exactly one trigger per change: radius_2d_above or time_after",
                    })
                }
            }
        }
        if self.phase.smoothing_checks == 0 {
            return Err(SceneError::InvalidValue {
                field: "phase.smoothing_checks",
                value: 0.0,
                allowed: ">= 1 (1: no time averaging)",
            });
        }
        if self.phase.interval == 0 {
            return Err(SceneError::InvalidValue {
                field: "phase.interval",
                value: 0.0,
                allowed: ">= 1 step",
            });
        }
        let r = &self.run;
        positive("run.duration", r.duration)?;
        positive("run.output_interval", r.output_interval)?;
        let f = r.time_step_fraction;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(SceneError::InvalidValue {
                field: "run.time_step_fraction",
                value: f,
                allowed: "in (0, 1]: above 1 the explicit scheme is unstable",
            });
        }
        let a = r.local_damping;
        if !(a.is_finite() && (0.0..1.0).contains(&a)) {
            return Err(SceneError::InvalidValue {
                field: "run.local_damping",
                value: a,
                allowed: "in [0, 1)",
            });
        }
        let s = r.mass_scaling;
        at_least_one("run.mass_scaling", s)?;
        let c = r.time_compression;
        at_least_one("run.time_compression", c)?;
        at_least_one(
            "run.rotational_inertia_scaling",
            r.rotational_inertia_scaling,
        )?;
        if let Some(f) = r.local_mass_scaling {
            at_least_one("run.local_mass_scaling", f)?;
            if r.time_step_control == StepControl::Fixed {
                return Err(SceneError::Conflict {
                    field: "run.local_mass_scaling",
                    value: "set",
                    reason: "the masses follow the step's limits at each phase check: use time_step_control = \"adaptive\"",
                });
            }
        }
        if c > 1.0 && matches!(self.bonds.rheology, Rheology::Paper) {
            return Err(SceneError::InvalidValue {
                field: "run.time_compression",
                value: c,
                allowed:
                    "1 with the paper's rheology (Eq. 5 ties its viscosity to the step); use rate",
            });
        }
        if r.time_step_control == StepControl::Adaptive
            && matches!(self.bonds.rheology, Rheology::Paper)
        {
            return Err(SceneError::Conflict {
                field: "run.time_step_control",
                value: "adaptive",
                reason: "the paper's rheology ties its viscosity to the step (Eq. 5); use fixed, or rate",
            });
        }
        let k = r.skin_ratio;
        if !(k.is_finite() && k > 0.0 && k <= 5.0) {
            return Err(SceneError::InvalidValue {
                field: "run.skin_ratio",
                value: k,
                allowed: "in (0, 5] radii",
            });
        }
        let q = r.quasi_static;
        positive("run.quasi_static.warn", q.warn)?;
        positive("run.quasi_static.stop", q.stop)?;
        if q.stop < q.warn {
            return Err(SceneError::InvalidValue {
                field: "run.quasi_static.stop",
                value: q.stop,
                allowed: "at least run.quasi_static.warn",
            });
        }
        if let Some(a) = r.adaptive_mass_scaling {
            let i = a.inertial_number;
            if !(i.is_finite() && i > 0.0 && i < q.stop) {
                return Err(SceneError::InvalidValue {
                    field: "run.adaptive_mass_scaling.inertial_number",
                    value: i,
                    allowed: "> 0 and below run.quasi_static.stop",
                });
            }
            if !(a.max.is_finite() && a.max >= s) {
                return Err(SceneError::InvalidValue {
                    field: "run.adaptive_mass_scaling.max",
                    value: a.max,
                    allowed: "finite and at least run.mass_scaling",
                });
            }
            if matches!(self.bonds.rheology, Rheology::Paper) {
                return Err(SceneError::Conflict {
                    field: "run.adaptive_mass_scaling",
                    value: "set",
                    reason: "the paper's rheology ties its viscosity to the step (Eq. 5); use rate",
                });
            }
        }
        if let Some(sleep) = r.sleep {
            positive("run.sleep.speed_ratio", sleep.speed_ratio)?;
            positive("run.sleep.wake_imbalance", sleep.wake_imbalance)?;
            if sleep.checks == 0 {
                return Err(SceneError::InvalidValue {
                    field: "run.sleep.checks",
                    value: 0.0,
                    allowed: "at least 1",
                });
            }
        }
        Ok(())
    }
}

fn one() -> f64 {
    1.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

fn is_explicit(scheme: &DashpotScheme) -> bool {
    *scheme == DashpotScheme::Explicit
}

fn default_skin() -> f64 {
    0.3
}

fn default_smoothing() -> u32 {
    20
}

/// Every coordinate finite, or the first that is not, named by `field`.
fn finite_coordinates<'a>(
    field: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<(), SceneError> {
    match values.into_iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(SceneError::InvalidValue {
            field,
            value,
            allowed: "finite coordinates (m)",
        }),
        None => Ok(()),
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), SceneError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            field,
            value,
            allowed: "finite and > 0",
        })
    }
}

/// A scaling factor: finite and at least 1.
fn at_least_one(field: &'static str, value: f64) -> Result<(), SceneError> {
    if value.is_finite() && value >= 1.0 {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            field,
            value,
            allowed: "finite and >= 1",
        })
    }
}

/// A friction angle (degrees): in [0, 90).
fn friction_angle(field: &'static str, value: f64) -> Result<(), SceneError> {
    if value.is_finite() && (0.0..90.0).contains(&value) {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            field,
            value,
            allowed: "degrees in [0, 90)",
        })
    }
}

/// The paths below `prefix` where `a` and `b` differ, into `paths`.
fn table_differences(a: &toml::Table, b: &toml::Table, prefix: &str, paths: &mut Vec<String>) {
    let keys = a.keys().chain(b.keys().filter(|k| !a.contains_key(*k)));
    for key in keys {
        let path = format!("{prefix}{key}");
        match (a.get(key), b.get(key)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                table_differences(x, y, &format!("{path}."), paths)
            }
            (x, y) if x != y => paths.push(path),
            _ => {}
        }
    }
}
