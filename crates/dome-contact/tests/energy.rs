//! Without damping or friction, a bouncing system keeps its energy:
//! velocity Verlet is symplectic, and the linear springs are conservative.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec, TimeStep, Wall};

const KN: f64 = 3.5e10;
const G: f64 = 9.81;

/// Total energy, and whether any spring is compressed, of the state at the
/// last force evaluation: the leapfrog keeps `x(t + Δt)` and `v(t + Δt/2)`,
/// so positions go back one drift and velocities half a kick, which is the
/// synchronised state of velocity Verlet.
fn total_energy(e: &Engine) -> (f64, bool) {
    let p = e.particles();
    let dt = e.time_step().unwrap_or(0.0);
    let n = p.len();
    let at: Vec<DVec2> = (0..n).map(|i| p.position(i) - dt * p.velocity(i)).collect();
    let (force, torque) = e.forces().unwrap();
    let mut energy = 0.0;
    let mut elastic = 0.0;
    for i in 0..n {
        let m = p.mass()[i];
        let v = p.velocity(i) - 0.5 * dt * force[i] / m;
        let w = p.bodies()[i].angular_velocity - 0.5 * dt * torque[i] / p.inertia(i);
        energy += 0.5 * m * v.length_squared() + 0.5 * p.inertia(i) * w * w;
        energy += m * G * at[i].y;
        let floor_overlap = p.radius(i) - at[i].y;
        if floor_overlap > 0.0 {
            elastic += 0.5 * KN * floor_overlap * floor_overlap;
        }
        for (wx, sign) in [(-6.0, 1.0), (6.0, -1.0)] {
            let o = p.radius(i) - sign * (at[i].x - wx);
            if o > 0.0 {
                elastic += 0.5 * KN * o * o;
            }
        }
        for j in i + 1..n {
            let o = p.radius(i) + p.radius(j) - (at[j] - at[i]).length();
            if o > 0.0 {
                elastic += 0.5 * KN * o * o;
            }
        }
    }
    (energy + elastic, elastic > 0.0)
}

#[test]
fn undamped_bouncing_disks_keep_their_energy_over_1e5_steps() {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: 0.0,
        friction: 0.0,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::new(0.0, -G),
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.05),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    e.add_wall(Wall::polyline(
        vec![
            DVec2::new(-6.0, 10.0),
            DVec2::new(-6.0, 0.0),
            DVec2::new(6.0, 0.0),
            DVec2::new(6.0, 10.0),
        ],
        0,
    ))
    .unwrap();
    // Three disks of different sizes, dropped from slightly different
    // heights with sideways speeds so they hit the floor, the walls and
    // each other.
    for (x, y, r, vx) in [
        (-3.0, 1.6, 1.5, 1.0),
        (0.5, 1.3, 1.2, -0.7),
        (3.5, 1.1, 1.0, 0.4),
    ] {
        e.add_particle(
            ParticleSpec::new(DVec2::new(x, y), r, 2500.0).with_velocity(DVec2::new(vx, -0.3)),
        )
        .unwrap();
    }
    e.step().unwrap();
    let (e0, _) = total_energy(&e);
    // In free flight under constant gravity velocity Verlet is exact, so
    // the energy between contacts shows the accumulated drift alone (inside
    // a contact it also carries the bounded O(ω²Δt²) oscillation of the
    // scheme's shadow energy).
    let mut worst_drift = 0.0f64;
    let mut flights = 0;
    for _ in 0..100_000 {
        e.step().unwrap();
        let (energy, in_contact) = total_energy(&e);
        if !in_contact {
            flights += 1;
            worst_drift = worst_drift.max((energy - e0).abs() / e0.abs());
        }
    }
    assert!(flights > 1000, "the disks never flew: {flights} samples");
    assert!(worst_drift < 1e-4, "energy drift {worst_drift}");
    // The system did bounce: the disks are not all resting where they started.
    assert!(e.particles().kinetic_energy() > 0.0);
}
