//! # dome-sim: a lava-dome growth simulator
//!
//! The facade over the dome-* crates (Husain et al. 2019): a dome of disks
//! over a rigid floor, fed through a conduit, with a bonded Bingham core and
//! a frictional talus carapace. It re-exports the layer crates and the math
//! stack, so that a user depends on one crate and never meets a version
//! mismatch. The scene description and the simulation loop are not written
//! yet; what is here today is the re-exports.
//!
//! ```
//! use dome_sim::metrics::{apparent_yield_strength, G};
//! // The SHV dome observed at 23 days: H = 91 m; R_3D = 116 m from Eq. 21.
//! let tau = apparent_yield_strength(91.0, 116.0, 2500.0, G)?;
//! assert!((tau / 5.65e5 - 1.0).abs() < 0.01);
//! # Ok::<(), dome_sim::metrics::MetricsError>(())
//! ```

pub use dome_bond as bond;
pub use dome_conduit as conduit;
pub use dome_contact as contact;
pub use dome_metrics as metrics;
pub use dome_phase as phase;
pub use glam;
