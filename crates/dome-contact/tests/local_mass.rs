//! Local mass scaling (`Engine::scale_particle_inertia`): a disk made `φ`
//! times heavier keeps its weight, so it rests on a floor at the overlap of
//! its true weight, `m g / k_n`; it falls at `g / φ`; its own stable step
//! grows by `√φ`; and a collision keeps the momentum of the new masses.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactError, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec, TimeStep, Wall,
};

const KN: f64 = 1e9;
const R: f64 = 1.0;

fn engine(gravity: DVec2, local_damping: f64) -> Engine {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: KN,
        friction: 0.5,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity,
        local_damping,
        time_step: TimeStep::Fraction(0.5),
        ..EngineConfig::default()
    };
    Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap()
}

/// A disk dropped onto a floor from 1 cm, made `factor` times heavier.
fn on_floor(factor: f64) -> Engine {
    let mut e = engine(EngineConfig::default().gravity, 0.7);
    e.add_wall(Wall::segment(
        DVec2::new(-10.0, 0.0),
        DVec2::new(10.0, 0.0),
        0,
    ))
    .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(0.0, R + 0.01), R, 2500.0))
        .unwrap();
    e.scale_particle_inertia(0, factor).unwrap();
    e
}

#[test]
fn a_heavier_disk_rests_at_the_overlap_of_its_true_weight() {
    let plain = on_floor(1.0);
    let true_weight = plain.particles().mass()[0] * plain.config().gravity.length();
    for factor in [1.0, 3.0] {
        let mut e = on_floor(factor);
        e.run(40_000).unwrap();
        let b = e.particles().bodies()[0];
        let overlap = R - b.position.y;
        let expected = true_weight / KN;
        assert!(
            (overlap / expected - 1.0).abs() < 1e-6,
            "factor {factor}: overlap {overlap:e} m against m g / k_n = {expected:e} m"
        );
        assert!(b.velocity.length() < 1e-9, "{:?}", b.velocity);
    }
}

#[test]
fn a_heavier_disk_falls_at_g_over_its_factor() {
    let g = EngineConfig::default().gravity;
    let fall = |factor: f64| {
        let mut e = engine(g, 0.0);
        e.set_time_step(TimeStep::Fixed(1e-3)).unwrap();
        e.add_particle(ParticleSpec::new(DVec2::ZERO, R, 2500.0))
            .unwrap();
        e.scale_particle_inertia(0, factor).unwrap();
        e.run(1000).unwrap();
        e.particles().velocity(0)
    };
    let (plain, heavier) = (fall(1.0), fall(4.0));
    // A thousand steps of a millisecond from rest: the leapfrog's
    // velocity is half a step behind, at 0.9995 s of fall, so g (n − ½) Δt,
    // and a quarter of that.
    let fallen = g.y * 0.9995;
    assert!((plain.y / fallen - 1.0).abs() < 1e-12, "{plain:?}");
    assert!(
        (heavier.y / (fallen / 4.0) - 1.0).abs() < 1e-12,
        "{heavier:?}"
    );
    assert_eq!(heavier.x, 0.0);
}

#[test]
fn a_disks_own_step_grows_as_the_root_of_its_factor() {
    let mut plain = on_floor(1.0);
    let mut heavier = on_floor(1.0);
    // Touching the floor (the overlap of its weight), so that the contact
    // sets its limit.
    for e in [&mut plain, &mut heavier] {
        e.run(40_000).unwrap();
    }
    heavier.scale_particle_inertia(0, 2.25).unwrap();
    let ratio = heavier.critical_time_steps_with(&())[0] / plain.critical_time_steps_with(&())[0];
    assert!((ratio - 1.5).abs() < 1e-12, "{ratio}");
    assert!(heavier.resolve_time_step().unwrap() > 1.49 * plain.resolve_time_step().unwrap());
}

#[test]
fn a_collision_keeps_the_momentum_of_the_new_masses() {
    let mut e = engine(DVec2::ZERO, 0.0);
    e.add_particle(ParticleSpec::new(DVec2::new(-1.5, 0.0), R, 2500.0).with_velocity(DVec2::X))
        .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(1.5, 0.0), R, 2500.0))
        .unwrap();
    e.scale_particle_inertia(0, 2.0).unwrap();
    let momentum = e.particles().momentum();
    e.run(20_000).unwrap();
    let p = e.particles();
    // The disks have met and parted: the heavier one goes on at a third of
    // its speed, the lighter at four thirds (an elastic collision, 2m on m).
    assert!(p.velocity(1).x > 1.3, "{:?}", p.velocity(1));
    assert!(
        (p.momentum() - momentum).length() < 1e-9 * momentum.length(),
        "{:?} against {momentum:?}",
        p.momentum()
    );
}

#[test]
fn a_global_mass_scaling_keeps_a_heavier_disks_weight() {
    let mut e = on_floor(3.0);
    let weight = |e: &Engine| {
        let p = e.particles();
        p.mass()[0] * e.config().gravity + p.external_force(0)
    };
    let before = weight(&e);
    e.scale_inertia(100.0).unwrap();
    assert!((weight(&e) - before).length() < 1e-12 * before.length());
    let true_weight = on_floor(1.0).particles().mass()[0] * EngineConfig::default().gravity;
    assert!((before - true_weight).length() < 1e-12 * true_weight.length());
}

#[test]
fn a_bad_factor_or_index_is_refused_by_name() {
    let mut e = on_floor(1.0);
    for bad in [0.0, -2.0, f64::NAN, f64::INFINITY] {
        match e.scale_particle_inertia(0, bad) {
            Err(ContactError::InvalidValue { field, .. }) => {
                assert_eq!(field, "scale_particle_inertia.factor")
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
    assert!(matches!(
        e.scale_particle_inertia(1, 2.0),
        Err(ContactError::NoSuchParticle { index: 1, count: 1 })
    ));
    // Nothing changed by the refusals.
    assert_eq!(e.particles().external_force(0), DVec2::ZERO);
}

#[test]
fn a_disk_refused_at_the_step_enters_heavier_with_its_own_weight() {
    // The step raised past a twin's own limit by making the resting disk
    // four times heavier: the twin is refused at its own mass, enters at
    // four times it, at the step in use, and rests at its true weight.
    let mut e = on_floor(1.0);
    e.run(40_000).unwrap();
    e.scale_particle_inertia(0, 4.0).unwrap();
    let dt = e.resolve_time_step().unwrap();
    let twin = ParticleSpec::new(DVec2::new(5.0, R + 0.01), R, 2500.0);
    match e.add_particle(twin) {
        Err(ContactError::UnstableTimeStep { requested, .. }) => assert_eq!(requested, dt),
        other => panic!("{other:?}"),
    }
    assert_eq!(e.particles().len(), 1);
    // Not heavy enough is refused too, and leaves nothing behind.
    assert!(e.add_particle_heavier(twin, 1.1).is_err());
    assert_eq!(e.particles().len(), 1);
    for bad in [0.0, f64::NAN] {
        match e.add_particle_heavier(twin, bad) {
            Err(ContactError::InvalidValue { field, .. }) => {
                assert_eq!(field, "add_particle_heavier.factor")
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
    let i = e.add_particle_heavier(twin, 4.0).unwrap();
    assert_eq!(e.time_step(), Some(dt));
    e.run(80_000).unwrap();
    let true_weight = on_floor(1.0).particles().mass()[0] * e.config().gravity.length();
    let overlap = R - e.particles().bodies()[i].position.y;
    assert!(
        (overlap / (true_weight / KN) - 1.0).abs() < 1e-6,
        "overlap {overlap:e} m against m g / k_n = {:e} m",
        true_weight / KN
    );
}
