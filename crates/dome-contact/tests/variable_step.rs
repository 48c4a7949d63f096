//! A step changed between steps (an adaptive step) keeps the leapfrog
//! second order: the kick from `t − Δt₋/2` to `t + Δt/2` spans half of
//! each step, and a contact's incremental spring grows over the step the
//! velocities moved the disks, not the step about to be taken; and a
//! checkpoint keeps that step's length.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Engine, EngineConfig, Fixity, ParticleSpec, TimeStep,
};

const G: f64 = 9.81;

/// Steps of 1, 3, 0.5 and 2 ms, over and over: changes of up to 6 times.
fn step_length(k: usize) -> f64 {
    [1e-3, 3e-3, 0.5e-3, 2e-3][k % 4]
}

#[test]
fn a_falling_disk_follows_half_g_t_squared_whatever_the_steps() {
    // Under a constant force the leapfrog is exact for any sequence of
    // steps when each kick spans half of the steps on either side of it:
    // v(tₙ + Δtₙ/2) = g (tₙ + Δtₙ/2), x(tₙ₊₁) = g tₙ₊₁²/2. Kicking by the
    // new step alone puts the velocity off by g (Δtₙ − Δtₙ₋₁)/2 at each
    // change, and the position with it.
    let config = EngineConfig {
        gravity: DVec2::new(0.0, -G),
        local_damping: 0.0,
        ..EngineConfig::default()
    };
    let mut e = Engine::new(
        config,
        ContactModel::uniform(ContactLaw::default()).unwrap(),
    )
    .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0))
        .unwrap();
    e.set_time_step(TimeStep::Unchecked(step_length(0)))
        .unwrap();
    for k in 0..400 {
        e.step().unwrap();
        e.set_time_step(TimeStep::Unchecked(step_length(k + 1)))
            .unwrap();
        let t = e.time();
        let fall = -e.particles().position(0).y;
        assert!(
            (fall - 0.5 * G * t * t).abs() <= 1e-9 * 0.5 * G * t * t,
            "step {k}: fell {fall} m in {t} s, not {}",
            0.5 * G * t * t
        );
        // The velocity held is that of the half step: v(tₖ + Δtₖ/2).
        let v = -e.particles().velocity(0).y;
        let expected = G * (t - 0.5 * step_length(k));
        assert!(
            (v - expected).abs() <= 1e-9 * expected,
            "step {k}: v {v} m/s, not {expected}"
        );
        // And at t itself, between the half steps on either side (the next
        // of the next step's length): g t.
        let now = -e.synchronized_velocities().unwrap()[0].0.y;
        assert!(
            (now - G * t).abs() <= 1e-9 * G * t,
            "step {k}: v(t) {now} m/s, not {}",
            G * t
        );
    }
}

#[test]
fn a_contact_shear_spring_follows_the_disk_through_changing_steps() {
    // A small disk pressed onto a held disk 100 times its size, free to
    // slide along it but not to turn, rocks on the contact's shear spring
    // (no slip: μ F_n is 9 times the largest shear force). The step is 4
    // times as long while the disk is right of the top as left of it, so
    // that every change falls where it is fastest. The shear spring grows
    // by k_s v Δt over the step the velocity moved the disk: it then holds
    // -k_s x at every step. Grown over the step about to be taken instead,
    // it would gain k_s v (Δtₙ − Δtₙ₋₁) at each change, the same sign at
    // both crossings (v and the change both flip): about 12 % of the
    // amplitude's force per crossing here.
    let k = 1e6;
    let law = ContactLaw {
        normal_stiffness: k,
        shear_stiffness: k,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    let (big, small, overlap) = (100.0, 1.0, 1e-3);
    e.add_particle(
        ParticleSpec::new(DVec2::ZERO, big, 1000.0).with_fixity(Fixity {
            translation: true,
            rotation: true,
        }),
    )
    .unwrap();
    let top = big + small - overlap;
    e.add_particle(
        ParticleSpec::new(DVec2::new(0.0, top), small, 1000.0).with_fixity(Fixity {
            translation: false,
            rotation: true,
        }),
    )
    .unwrap();
    // Held down at its overlap's normal force, and set sliding.
    e.particles_mut()
        .set_external_force(1, DVec2::new(0.0, -k * overlap))
        .unwrap();
    let mass = e.particles().mass()[1];
    let omega = (k / mass).sqrt();
    let amplitude = 1e-4;
    e.particles_mut()
        .set_velocity(1, DVec2::new(amplitude * omega, 0.0))
        .unwrap();
    let period = std::f64::consts::TAU / omega;
    let (long, short) = (period / 40.0, period / 160.0);
    let mut crossings = 0;
    while e.time() < 20.0 * period {
        let x = e.particles().position(1).x;
        e.set_time_step(TimeStep::Fixed(if x > 0.0 { long } else { short }))
            .unwrap();
        e.step().unwrap();
        crossings += usize::from((e.particles().position(1).x > 0.0) != (x > 0.0));
        // The forces are those at the position the step started from.
        let shear = e.forces().unwrap().0[1].x;
        assert!(
            (shear + k * x).abs() <= 1e-4 * k * amplitude,
            "t = {:.3} s: shear force {shear} N at x = {x} m, not {}",
            e.time(),
            -k * x
        );
    }
    assert!(crossings >= 39, "{crossings} crossings in 20 periods");
}

#[test]
fn a_serialized_engine_keeps_the_last_steps_length() {
    // Right after a change of step, the next kick and springs read the last
    // step's length, which the step in force no longer gives: a checkpoint
    // taken there must carry it to resume bit for bit.
    let law = ContactLaw {
        normal_stiffness: 1e6,
        shear_stiffness: 1e6,
        ..ContactLaw::default()
    };
    let mut e = Engine::new(
        EngineConfig {
            gravity: DVec2::new(0.0, -G),
            ..EngineConfig::default()
        },
        ContactModel::uniform(law).unwrap(),
    )
    .unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::ZERO, 1.0, 1000.0).with_fixity(Fixity {
            translation: true,
            rotation: true,
        }),
    )
    .unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(0.5, 1.99), 1.0, 1000.0).with_velocity(DVec2::new(0.1, 0.0)),
    )
    .unwrap();
    e.set_time_step(TimeStep::Fixed(1e-3)).unwrap();
    for _ in 0..20 {
        e.step().unwrap();
    }
    e.set_time_step(TimeStep::Fixed(2e-3)).unwrap();
    e.resolve_time_step().unwrap();
    let mut loaded: Engine = postcard::from_bytes(&postcard::to_stdvec(&e).unwrap()).unwrap();
    for _ in 0..20 {
        e.step().unwrap();
        loaded.step().unwrap();
    }
    let bits = |e: &Engine| {
        let p = e.particles();
        let (x, v) = (p.position(1), p.velocity(1));
        [x.x, x.y, v.x, v.y].map(f64::to_bits)
    };
    assert_eq!(bits(&e), bits(&loaded));
}
