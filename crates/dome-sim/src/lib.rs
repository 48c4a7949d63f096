//! # dome-sim: a lava-dome growth simulator
//!
//! The facade over the dome-* crates (Husain et al. 2019): a dome of disks
//! over a rigid floor, fed through a conduit, with a bonded Bingham core and
//! a frictional talus carapace. A [`Scene`] (TOML) describes a run; a
//! [`Simulation`] builds it and steps it; [`output`] writes its time series
//! and pictures. It also re-exports the layer crates and the math stack, so
//! that a user depends on one crate.
//!
//! This is the first cut of the facade (issue 5): built-in scenes (`quick`,
//! and one per experiment of the paper: [`Scene::BUILTIN`]), a piston feed,
//! the phase rule, bond-strength schedules, CSV, SVG, PNG and VTK outputs,
//! and checkpoints that resume bit-identically. Figures against the paper
//! and the validation report come next.
//!
//! ```
//! use dome_sim::metrics::{apparent_yield_strength, G};
//! // The SHV dome observed at 23 days: H = 91 m; R_3D = 116 m from Eq. 21.
//! let tau = apparent_yield_strength(91.0, 116.0, 2500.0, G)?;
//! assert!((tau / 5.65e5 - 1.0).abs() < 0.01);
//! # Ok::<(), dome_sim::metrics::MetricsError>(())
//! ```
//!
//! ```
//! use dome_sim::{Scene, Simulation};
//! let scene = Scene::builtin("quick")?;
//! let mut sim = Simulation::new(scene)?;
//! sim.run_until(2.0, |_, _| true)?;
//! assert!(sim.records().len() >= 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
pub mod output;
mod scene;
mod sim;

pub use dome_bond as bond;
pub use dome_conduit as conduit;
pub use dome_contact as contact;
pub use dome_metrics as metrics;
pub use dome_phase as phase;
pub use error::{SceneError, SimError};
pub use glam;
pub use scene::{
    AdaptiveMassScaling, Bonds, Geometry, Material, Materials, Mixing, ParticleSizes,
    PhaseSettings, QuasiStatic, Region, RegionMaterial, RunSettings, Scene, Sleep, StepControl,
    StrengthChange, StressReading,
};
pub use sim::{Record, Simulation, CONDUIT_WALL, CORE, ROCK, TALUS};
