//! The column-collapse benchmark scene of `shared/bench/README.md`, set up
//! exactly as its LAMMPS input (`in.collapse`) does, so that both codes do
//! the same work.

use glam::DVec2;
use serde::Deserialize;

use crate::{
    ContactError, ContactLaw, ContactModel, ContactPoint, Dashpot, Engine, EngineConfig,
    ParticleSpec, TimeStep, Wall,
};

/// One disk of the settled column (a row `id,x,y,r` of its CSV).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct ColumnDisk {
    /// Id in the file (LAMMPS atom id).
    pub id: u64,
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Radius (m).
    pub r: f64,
}

/// Normal stiffness `k_n` (N/m).
pub const KN: f64 = 3.5e10;
/// Normal damping rate `γ_n` (1/s): `F = m_eff γ_n v_n`.
pub const GAMMA_N: f64 = 860.0;
/// Friction coefficient.
pub const MU: f64 = 0.9;
/// Time step (s).
pub const DT: f64 = 1.0e-4;
/// Density (kg/m³); disks are 1 m thick.
pub const DENSITY: f64 = 2500.0;

/// The contact law of the benchmark: LAMMPS `gran/hooke/history` with
/// `k_t = 2/7 k_n`, `γ_t = γ_n/2`, `μ = 0.9`, no cohesion.
pub fn column_law() -> ContactLaw {
    ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: 2.0 / 7.0 * KN,
        friction: MU,
        cohesion: 0.0,
        normal_dashpot: Dashpot::Rate(GAMMA_N),
        shear_dashpot: Dashpot::Rate(0.5 * GAMMA_N),
        bond: None,
    }
}

/// The engine for the benchmark: the given disks at rest, floor `y = 0`,
/// walls `x = 0` and `x = 2400 m`, gravity 9.81 m/s², no local damping,
/// `Δt = 10⁻⁴ s`, neighbour skin `skin` (m; LAMMPS's input uses 0.5).
/// Disks are repeated `copies` times side by side, 330 m apart in x, with
/// a wall between copies pushed out of the way (only the first wall at
/// `x = 0` is kept), so that larger piles keep the same contact structure.
pub fn column_collapse_engine_tiled(
    disks: &[ColumnDisk],
    skin: f64,
    copies: usize,
) -> Result<Engine, ContactError> {
    let config = EngineConfig {
        thickness: 1.0,
        gravity: DVec2::new(0.0, -9.81),
        skin,
        local_damping: 0.0,
        // LAMMPS's lever arm, so that both codes do the same arithmetic.
        contact_point: ContactPoint::Surface,
        time_step: TimeStep::Fixed(DT),
        ..EngineConfig::default()
    };
    let mut engine = Engine::new(config, ContactModel::uniform(column_law())?)?;
    let far = 2400.0 * copies as f64;
    engine.add_wall(Wall::segment(
        DVec2::new(-10.0, 0.0),
        DVec2::new(far + 10.0, 0.0),
        0,
    ))?;
    engine.add_wall(Wall::segment(
        DVec2::new(0.0, -10.0),
        DVec2::new(0.0, 1200.0),
        0,
    ))?;
    engine.add_wall(Wall::segment(
        DVec2::new(far, -10.0),
        DVec2::new(far, 1200.0),
        0,
    ))?;
    for c in 0..copies {
        let dx = 330.0 * c as f64;
        for d in disks {
            engine.add_particle(ParticleSpec::new(DVec2::new(d.x + dx, d.y), d.r, DENSITY))?;
        }
    }
    Ok(engine)
}

/// [`column_collapse_engine_tiled`] with one copy: the benchmark itself.
pub fn column_collapse_engine(disks: &[ColumnDisk], skin: f64) -> Result<Engine, ContactError> {
    column_collapse_engine_tiled(disks, skin, 1)
}
