//! # dome-sim: a lava-dome growth simulator
//!
//! The facade over the dome-* crates (Husain et al. 2019): a dome of disks
//! over a rigid floor, fed through a conduit, with a bonded Bingham core and
//! a frictional talus carapace. This crate re-exports the layer crates so a
//! user depends on one crate and never meets a version mismatch; the scene
//! description and simulation loop arrive with later work.

pub use dome_bond as bond;
pub use dome_conduit as conduit;
pub use dome_contact as contact;
pub use dome_metrics as metrics;
pub use dome_phase as phase;
pub use glam;
