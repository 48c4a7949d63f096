//! Normal impact of two disks and of a disk on the floor: contact duration
//! and restitution against the linear spring-dashpot oscillator.

#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, TimeStep, Wall,
};

const KN: f64 = 3.5e10;
const R: f64 = 1.5;
const RHO: f64 = 2500.0;

fn engine(dashpot: Dashpot) -> Engine {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: KN,
        friction: 0.5,
        normal_dashpot: dashpot,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.002),
        ..EngineConfig::default()
    };
    Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap()
}

/// Step until the bodies have touched and separated again; returns the
/// time in contact (s).
fn time_in_contact(e: &mut Engine, touching: impl Fn(&Engine) -> bool) -> f64 {
    let dt = e.resolve_time_step().unwrap();
    let mut steps_in_contact = 0u64;
    let mut seen = false;
    for _ in 0..1_000_000 {
        e.step().unwrap();
        if touching(e) {
            seen = true;
            steps_in_contact += 1;
        } else if seen {
            return steps_in_contact as f64 * dt;
        }
    }
    panic!("contact never ended");
}

fn two_disks(dashpot: Dashpot, v: f64) -> Engine {
    let mut e = engine(dashpot);
    e.add_particle(
        ParticleSpec::new(DVec2::new(-R - 0.01, 0.0), R, RHO).with_velocity(DVec2::new(v, 0.0)),
    )
    .unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(R + 0.01, 0.0), R, RHO).with_velocity(DVec2::new(-v, 0.0)),
    )
    .unwrap();
    e
}

fn pair_touching(e: &Engine) -> bool {
    let p = e.particles();
    (p.position(1) - p.position(0)).length() < 2.0 * R
}

fn disk_above_floor(dashpot: Dashpot, v: f64) -> Engine {
    let mut e = engine(dashpot);
    e.add_wall(Wall::segment(
        DVec2::new(-10.0, 0.0),
        DVec2::new(10.0, 0.0),
        0,
    ))
    .unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(0.0, R + 0.01), R, RHO).with_velocity(DVec2::new(0.0, -v)),
    )
    .unwrap();
    e
}

fn floor_touching(e: &Engine) -> bool {
    e.particles().position(0).y < R
}

fn mass() -> f64 {
    RHO * PI * R * R
}

#[test]
fn two_disk_contact_duration_is_pi_sqrt_meff_over_kn() {
    let mut e = two_disks(Dashpot::None, 1.0);
    let t = time_in_contact(&mut e, pair_touching);
    let expected = PI * (0.5 * mass() / KN).sqrt();
    assert!(
        (t / expected - 1.0).abs() < 0.01,
        "duration {t} s, expected {expected} s"
    );
    // Undamped: the disks leave at the speed they came.
    let v = e.particles().velocity(1).x;
    assert!((v - 1.0).abs() < 1e-3, "rebound {v}");
}

#[test]
fn two_disk_restitution_and_damped_duration_match_the_oscillator() {
    for e_target in [0.9, 0.5, 0.2] {
        let mut e = two_disks(Dashpot::Restitution(e_target), 1.0);
        let t = time_in_contact(&mut e, pair_touching);
        let p = e.particles();
        let e_measured = (p.velocity(1).x - p.velocity(0).x) / 2.0;
        assert!(
            (e_measured / e_target - 1.0).abs() < 0.01,
            "restitution {e_measured}, expected {e_target}"
        );
        let zeta = Dashpot::damping_ratio_for_restitution(e_target);
        let expected = PI * (0.5 * mass() / KN).sqrt() / (1.0 - zeta * zeta).sqrt();
        assert!(
            (t / expected - 1.0).abs() < 0.01,
            "duration {t}, expected {expected}"
        );
    }
}

#[test]
fn lammps_style_damping_rate_gives_the_restitution_of_its_damping_ratio() {
    // c = m_eff γ: ζ = γ √(m_eff/k) / 2.
    let gamma = 860.0;
    let mut e = two_disks(Dashpot::Rate(gamma), 1.0);
    time_in_contact(&mut e, pair_touching);
    let zeta = gamma * (0.5 * mass() / KN).sqrt() / 2.0;
    let expected = Dashpot::restitution_for_damping_ratio(zeta);
    let p = e.particles();
    let measured = (p.velocity(1).x - p.velocity(0).x) / 2.0;
    assert!(
        (measured / expected - 1.0).abs() < 0.01,
        "{measured} vs {expected}"
    );
}

#[test]
fn disk_dropped_on_floor_matches_duration_and_restitution() {
    let mut e = disk_above_floor(Dashpot::None, 2.0);
    let t = time_in_contact(&mut e, floor_touching);
    let expected = PI * (mass() / KN).sqrt();
    assert!(
        (t / expected - 1.0).abs() < 0.01,
        "duration {t}, expected {expected}"
    );

    let mut e = disk_above_floor(Dashpot::Restitution(0.5), 2.0);
    let t = time_in_contact(&mut e, floor_touching);
    let v = e.particles().velocity(0).y;
    assert!(
        (v / 1.0 - 1.0).abs() < 0.01,
        "rebound {v} m/s, expected 1.0"
    );
    let zeta = Dashpot::damping_ratio_for_restitution(0.5);
    let expected = PI * (mass() / KN).sqrt() / (1.0 - zeta * zeta).sqrt();
    assert!(
        (t / expected - 1.0).abs() < 0.01,
        "duration {t}, expected {expected}"
    );
}

#[test]
fn restitution_formula_round_trips() {
    for e in [0.05, 0.3, 0.7, 0.99] {
        let z = Dashpot::damping_ratio_for_restitution(e);
        assert!((Dashpot::restitution_for_damping_ratio(z) - e).abs() < 1e-12);
    }
}
