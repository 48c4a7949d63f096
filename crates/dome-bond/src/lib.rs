//! # dome-bond: parallel bonds with Bingham rheology (not yet implemented)
//!
//! This crate will hold the 2D parallel bond of Potyondy & Cundall (2004)
//! with the out-of-plane thickness, and the Bingham core of Husain et al.
//! (2019) built from it (`τ = τ₀ + η γ̇`, Eqs. 14–15): bond shear strength as
//! the yield stress, plastic viscosity through the paper's `k^s = η/(Δt L₀)`
//! (Eq. 5) and through a time-step-independent viscous element, and bonds
//! that re-form between core particles. It will plug into `dome-contact`
//! through `dome_contact::ForceHook`.
//!
//! Nothing is implemented yet: the crate exists so that the workspace has
//! its final shape.
