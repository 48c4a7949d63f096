//! A disk on an inclined floor: a rotation-locked disk (a block) sticks for
//! tan θ < μ and slides with g(sin θ − μ cos θ) otherwise; a free disk rolls
//! without slipping (v = ωR) at (2/3) g sin θ, and at g sin θ / (1 + f/2)
//! with its moment of inertia scaled by f.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, Fixity, ParticleSpec, TimeStep, Wall,
};

const G: f64 = 9.81;
const R: f64 = 1.5;
const KN: f64 = 3.5e10;

/// A disk resting on a floor inclined at `theta` (down-slope towards +x'),
/// at its static overlap. Returns the engine and the down-slope unit vector.
fn on_slope(theta: f64, mu: f64, fixity: Fixity) -> (Engine, DVec2) {
    on_slope_scaled(theta, mu, fixity, 1.0)
}

/// [`on_slope`] with the disk's moment of inertia `rotational` times a
/// solid disk's.
fn on_slope_scaled(theta: f64, mu: f64, fixity: Fixity, rotational: f64) -> (Engine, DVec2) {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: KN / 3.0,
        friction: mu,
        normal_dashpot: Dashpot::Restitution(0.3),
        shear_dashpot: Dashpot::Restitution(0.3),
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::new(0.0, -G),
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.1),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    // Floor through the origin going down to the right.
    let down = DVec2::new(theta.cos(), -theta.sin());
    let normal = DVec2::new(theta.sin(), theta.cos());
    e.add_wall(Wall::segment(-2000.0 * down, 2000.0 * down, 0))
        .unwrap();
    let mass = 2500.0 * std::f64::consts::PI * R * R;
    let overlap = mass * G * theta.cos() / KN;
    e.add_particle(
        ParticleSpec::new((R - overlap) * normal, R, 2500.0)
            .with_fixity(fixity)
            .with_rotational_inertia(rotational),
    )
    .unwrap();
    (e, down)
}

fn run_for(e: &mut Engine, seconds: f64) {
    let dt = e.resolve_time_step().unwrap();
    for _ in 0..(seconds / dt).round() as u64 {
        e.step().unwrap();
    }
}

#[test]
fn block_sticks_below_the_friction_angle() {
    let mu = 0.6;
    for theta_deg in [10.0f64, 25.0, 30.0] {
        let theta = theta_deg.to_radians();
        assert!(theta.tan() < mu);
        let (mut e, down) = on_slope(theta, mu, Fixity::NO_ROTATION);
        let x0 = e.particles().position(0);
        run_for(&mut e, 2.0);
        let moved = (e.particles().position(0) - x0).dot(down);
        // Only the elastic shear deflection m g sin θ / k_s (micrometres).
        assert!(moved.abs() < 1e-4, "θ = {theta_deg}°: moved {moved} m");
    }
}

#[test]
fn block_slides_with_g_sin_minus_mu_cos_above_the_friction_angle() {
    let mu = 0.4;
    for theta_deg in [30.0f64, 45.0, 60.0] {
        let theta = theta_deg.to_radians();
        let (mut e, down) = on_slope(theta, mu, Fixity::NO_ROTATION);
        run_for(&mut e, 0.5);
        let (t1, v1) = (e.time(), e.particles().velocity(0).dot(down));
        run_for(&mut e, 1.0);
        let (t2, v2) = (e.time(), e.particles().velocity(0).dot(down));
        let a = (v2 - v1) / (t2 - t1);
        let expected = G * (theta.sin() - mu * theta.cos());
        assert!(
            (a / expected - 1.0).abs() < 0.01,
            "θ = {theta_deg}°: a = {a}, expected {expected}"
        );
    }
}

#[test]
fn free_disk_rolls_without_slipping_when_friction_holds() {
    rolls_at(1.0, 2.0 / 3.0);
}

#[test]
fn a_disk_four_times_harder_to_spin_rolls_at_a_third_of_g_sin_theta() {
    // I = 4 × m R²/2 = 2 m R²: a = g sin θ / (1 + I/(m R²)) = g sin θ / 3.
    rolls_at(4.0, 1.0 / 3.0);
}

/// A free disk of moment of inertia `rotational` × m R²/2 rolls down 20°
/// without slipping at `share` × g sin θ.
fn rolls_at(rotational: f64, share: f64) {
    let mu = 0.6;
    let theta = 20f64.to_radians();
    // Rolling needs μ ≥ tan θ · k/(1 + k), k = I/(m R²): tan θ / 3 for a
    // uniform disk, 2 tan θ / 3 at four times its inertia.
    let k = rotational / 2.0;
    assert!(mu > theta.tan() * k / (1.0 + k));
    let (mut e, down) = on_slope_scaled(theta, mu, Fixity::FREE, rotational);
    run_for(&mut e, 0.5);
    let (t1, v1) = (e.time(), e.particles().velocity(0).dot(down));
    run_for(&mut e, 1.0);
    let p = e.particles();
    let (t2, v2) = (e.time(), p.velocity(0).dot(down));
    let a = (v2 - v1) / (t2 - t1);
    let expected = share * G * theta.sin();
    assert!(
        (a / expected - 1.0).abs() < 0.01,
        "a = {a}, expected {expected}"
    );
    // Rolling down to +x' is a clockwise spin: v = −ω R.
    let omega = p.bodies()[0].angular_velocity;
    let slip = (v2 + omega * R) / v2;
    assert!(
        slip.abs() < 1e-3,
        "slip ratio {slip} (v = {v2}, ωR = {})",
        omega * R
    );
}

#[test]
fn a_segment_given_a_frictionless_rock_lets_the_block_slide_at_g_sin_theta() {
    // One slope of two segments at 30°, both of a rock the block sticks to
    // (μ = 0.6 > tan 30°); the segment under the block then becomes a
    // frictionless rock (Engine::set_segment_material), the other keeps
    // its own, and the block slides down at g sin θ.
    let theta = 30f64.to_radians();
    let sticky = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: KN / 3.0,
        friction: 0.6,
        normal_dashpot: Dashpot::Restitution(0.3),
        shear_dashpot: Dashpot::Restitution(0.3),
        ..ContactLaw::default()
    };
    let mut model = ContactModel::new(2, sticky).unwrap();
    model
        .set(
            0,
            1,
            ContactLaw {
                friction: 0.0,
                ..sticky
            },
        )
        .unwrap();
    let config = EngineConfig {
        gravity: DVec2::new(0.0, -G),
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.1),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, model).unwrap();
    let down = DVec2::new(theta.cos(), -theta.sin());
    let normal = DVec2::new(theta.sin(), theta.cos());
    e.add_wall(Wall::polyline(
        vec![-2000.0 * down, 100.0 * down, 2000.0 * down],
        0,
    ))
    .unwrap();
    let mass = 2500.0 * std::f64::consts::PI * R * R;
    let overlap = mass * G * theta.cos() / KN;
    e.add_particle(
        ParticleSpec::new((R - overlap) * normal, R, 2500.0).with_fixity(Fixity::NO_ROTATION),
    )
    .unwrap();
    run_for(&mut e, 0.5);
    let stuck = e.particles().velocity(0).dot(down);
    assert!(stuck.abs() < 1e-3, "sticky rock: {stuck} m/s");
    e.set_segment_material(0, 0, 1).unwrap();
    assert_eq!(e.segment_material(0, 0), Some(1));
    assert_eq!(e.segment_material(0, 1), Some(0));
    run_for(&mut e, 0.5);
    let (t1, v1) = (e.time(), e.particles().velocity(0).dot(down));
    run_for(&mut e, 1.0);
    let (t2, v2) = (e.time(), e.particles().velocity(0).dot(down));
    let a = (v2 - v1) / (t2 - t1);
    let expected = G * theta.sin();
    assert!(
        (a / expected - 1.0).abs() < 0.01,
        "a = {a}, expected {expected}"
    );
}
