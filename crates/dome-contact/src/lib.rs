//! # dome-contact: a soft-particle engine for 2D disks
//!
//! The discrete element method of Cundall & Strack (1979) for disks of
//! thickness `t` (a 2D slice of cylinders, mass `ρπR²t`), knowing nothing
//! of magma: particles carry a material index, contact laws are parameters.
//!
//! ## The laws (MODEL.md §4)
//! For two disks with centres `x₁, x₂`, radii `R₁, R₂`, normal
//! `n = (x₂ − x₁)/|x₂ − x₁|` and overlap `δ = R₁ + R₂ − |x₂ − x₁|`:
//! - normal force `F_n = k_n δ + c_n v_n` (repulsive positive; Eq. 7), with
//!   the approach speed `v_n` and a dashpot `c_n` ([`Dashpot`]);
//! - incremental shear: `u_s ← u_s + v_t Δt`, `F_s = −(k_s u_s + c_s v_t)`
//!   (Eq. 8), `v_t` the slip speed of the contact point including spin;
//! - Coulomb slip with cohesion: `|F_s| ≤ C + μ|F_n|` (Eq. 11); when it
//!   slides, the force is held at the limit and the spring is reset to match;
//! - a linear contact bond carries tension and unlimited-friction shear until
//!   either spring force reaches its strength (Eqs. 12–13), then breaks.
//!
//! Walls are rigid segments and polylines with the same laws. The neighbour
//! list is a Verlet list with a skin, built on a uniform grid of cells (a
//! parry2d BVH for the wall segments and for periodic cells). Integration
//! is the central-difference (leapfrog) scheme, velocity Verlet with fused
//! half kicks, with optional PFC local damping. The critical step is
//! estimated from masses and stiffnesses ([`Engine::critical_time_step`]);
//! a step above it is refused. A run that blows up stops with [`BlowUp`].
//!
//! Forces are computed in parallel with rayon and are bit-identical whatever
//! the number of threads: pair forces go to a pair-indexed buffer, and each
//! particle sums its pairs in a fixed order, which depends on the neighbour
//! list alone.
//!
//! ## Example: a disk dropped on the floor bounces back to e = 0.5
//! ```
//! use dome_contact::{ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, TimeStep, Wall};
//! use dome_contact::glam::DVec2;
//!
//! let law = ContactLaw { normal_dashpot: Dashpot::Restitution(0.5), friction: 0.0, ..ContactLaw::default() };
//! let config = EngineConfig { gravity: DVec2::ZERO, local_damping: 0.0, time_step: TimeStep::Fraction(0.02), ..EngineConfig::default() };
//! let mut engine = Engine::new(config, ContactModel::uniform(law)?)?;
//! engine.add_wall(Wall::segment(DVec2::new(-10.0, 0.0), DVec2::new(10.0, 0.0), 0))?;
//! engine.add_particle(ParticleSpec::new(DVec2::new(0.0, 1.6), 1.5, 2500.0).with_velocity(DVec2::new(0.0, -1.0)))?;
//! for _ in 0..20_000 {
//!     engine.step()?;
//! }
//! let v = engine.particles().velocity(0).y;
//! assert!((v - 0.5).abs() < 0.005, "rebound speed {v}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod bench;
mod broad;
mod engine;
mod error;
mod law;
mod particles;
mod pool;
mod space;
mod wall;

pub use engine::{
    damped_step_limit, read_engines_without_last_step, BlowUpLimits, ContactHistory, ContactPoint,
    DampingBlock, Engine, EngineConfig, EngineStats, EngineView, ForceHook, SleepRule, StepError,
    StepInfo, TimeStep,
};
pub use error::{BlowUp, BlowUpQuantity, ContactError};
pub use glam;
pub use law::{ContactBondStrength, ContactLaw, ContactModel, Dashpot};
pub use particles::{Body, Fixity, ParticleSpec, Particles};
pub use pool::on_pool_worker;
pub use space::separation;
pub use wall::Wall;
