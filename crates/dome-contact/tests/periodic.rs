//! A cell periodic in x: a collision across the boundary is the same
//! collision as in the middle of the cell, positions stay unwrapped, and
//! the settings it cannot take are refused with the field named.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactError, ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, TimeStep,
    Wall,
};

const PERIOD: f64 = 20.0;

fn engine(period_x: Option<f64>) -> Engine {
    let law = ContactLaw {
        normal_dashpot: Dashpot::Restitution(0.5),
        friction: 0.3,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.1),
        period_x,
        ..EngineConfig::default()
    };
    Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap()
}

/// Two disks approaching head-on and off-centre (so friction and spin
/// enter), centred on `x`; returns the engine after the collision.
fn collide(period_x: Option<f64>, x: f64) -> Engine {
    let mut e = engine(period_x);
    for (dx, dy, v) in [(-1.2, 0.0, 1.0), (1.2, 0.4, -1.0)] {
        let spec = ParticleSpec::new(DVec2::new(x + dx, dy), 1.0, 2500.0)
            .with_velocity(DVec2::new(v, 0.3 * v));
        e.add_particle(spec).unwrap();
    }
    // 0.2 m to close at 2 m/s, a contact of a few ms: over by 0.5 s.
    while e.time() < 0.5 {
        e.step().unwrap();
    }
    e
}

#[test]
fn a_collision_across_the_boundary_is_the_collision_in_the_middle() {
    let middle = collide(None, 0.5 * PERIOD);
    // Centred on x = 0: the first disk starts at x = -1.2, outside the
    // cell, the second at 1.2; then centred on x = PERIOD, and on a
    // disk placed a whole period on (unwrapped positions are equivalent).
    for across in [collide(Some(PERIOD), 0.0), collide(Some(PERIOD), PERIOD)] {
        for i in 0..2 {
            let (a, b) = (middle.particles(), across.particles());
            let dv = (a.velocity(i) - b.velocity(i)).length();
            let dw = (a.bodies()[i].angular_velocity - b.bodies()[i].angular_velocity).abs();
            // Speeds of order 1 m/s: the centres' coordinates differ, and
            // so do their roundings (about 1e-9 m/s after the contact).
            assert!(dv < 1e-7 && dw < 1e-7, "disk {i}: dv {dv}, dw {dw}");
            // The rebound happened (the disks parted with reversed speeds).
            assert!(a.velocity(i).x * if i == 0 { 1.0 } else { -1.0 } < 0.0);
            // Positions are not wrapped: the offset is the centring's.
            let offset = a.position(i) - b.position(i);
            assert!((offset.y).abs() < 1e-9 && (offset.x.abs() - 0.5 * PERIOD).abs() < 1e-9);
        }
    }
}

#[test]
fn a_disk_far_along_in_unwrapped_x_meets_its_neighbour() {
    // The second disk is three periods on from its image next to the first.
    let mut e = engine(Some(PERIOD));
    e.add_particle(ParticleSpec::new(DVec2::new(5.0, 0.0), 1.0, 2500.0))
        .unwrap();
    e.add_particle(ParticleSpec::new(
        DVec2::new(5.0 + 1.9 + 3.0 * PERIOD, 0.0),
        1.0,
        2500.0,
    ))
    .unwrap();
    e.step().unwrap();
    let (force, _) = e.forces().unwrap();
    assert!(force[0].x < 0.0 && force[1].x > 0.0, "{force:?}");
    assert_eq!(e.touching_contacts(), 1);
}

#[test]
fn a_periodic_engine_refuses_walls_and_a_period_too_short_for_its_disks() {
    let mut e = engine(Some(PERIOD));
    let err = e
        .add_wall(Wall::segment(DVec2::ZERO, DVec2::new(PERIOD, 0.0), 0))
        .unwrap_err();
    assert!(matches!(err, ContactError::InvalidWall { .. }), "{err}");
    // Skin 0.5 m: a disk of radius R needs a period above 2 (2R + 0.5),
    // here R < 4.75 m.
    let err = e
        .add_particle(ParticleSpec::new(DVec2::ZERO, 4.8, 2500.0))
        .unwrap_err();
    assert!(
        matches!(err, ContactError::InvalidValue { field: "config.period_x", value, .. } if value == PERIOD),
        "{err}"
    );
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 4.7, 2500.0))
        .unwrap();
    for period in [0.0, -1.0, f64::NAN, 0.9] {
        let config = EngineConfig {
            period_x: Some(period),
            ..EngineConfig::default()
        };
        let err = Engine::new(
            config,
            ContactModel::uniform(ContactLaw::default()).unwrap(),
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                ContactError::InvalidValue {
                    field: "config.period_x",
                    ..
                }
            ),
            "{period}: {err}"
        );
    }
}
