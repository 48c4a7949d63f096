//! Where bonds make the explicit scheme unstable: the paper's Eq. 5
//! stiffness `k̄s = η/(Δt L₀)` and the rate mode's dashpot against the step,
//! on two free disks sliding past each other on a yielded bond. Both sides
//! of each boundary: below it the slide reaches the analytic Bingham speed;
//! above it the step is refused up front, and run anyway it blows up.
#![allow(clippy::unwrap_used)]

use dome_bond::{BondError, BondLaw, BondSet, DashpotScheme, Reforming, Rheology};
use dome_contact::glam::DVec2;
use dome_contact::{
    ContactError, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec, StepError, TimeStep,
};

const R: f64 = 1.0;
const DENSITY: f64 = 2500.0;
const TAU: f64 = 1e5;
const L0: f64 = 4.0;
const ETA: f64 = 1e8;

fn mass() -> f64 {
    DENSITY * std::f64::consts::PI * R * R
}

/// Two free unit disks joined by a bond, pulled past each other by
/// opposite tangential forces `±F` and torques that cancel their couple,
/// so that they slide without turning: the bond carries `F` at the speed
/// `2v` with `F = τ_max A + c 2v`.
fn sliding_pair(law: BondLaw, time_step: TimeStep, force: f64) -> (Engine, BondSet) {
    sliding_pair_damped(law, time_step, force, 0.0)
}

/// [`sliding_pair`] under PFC local damping `alpha`.
fn sliding_pair_damped(
    law: BondLaw,
    time_step: TimeStep,
    force: f64,
    alpha: f64,
) -> (Engine, BondSet) {
    let mut engine = free_engine_damped(time_step, alpha);
    for (x, sign) in [(0.0, -1.0), (2.0 * R, 1.0)] {
        let i = engine
            .add_particle(ParticleSpec::new(DVec2::new(x, 0.0), R, DENSITY))
            .unwrap();
        engine
            .particles_mut()
            .set_external_force(i, DVec2::new(0.0, sign * force))
            .unwrap();
        engine
            .particles_mut()
            .set_external_torque(i, -R * force)
            .unwrap();
    }
    let mut bonds = BondSet::new(law, 1.0, 0, Reforming::NEVER).unwrap();
    bonds.bond_neighbours(&mut engine, 0.0).unwrap();
    (engine, bonds)
}

/// An engine without gravity or damping, with a contact law soft enough
/// that the bonds, not the contacts, set the step.
fn free_engine(time_step: TimeStep) -> Engine {
    free_engine_damped(time_step, 0.0)
}

/// [`free_engine`] under PFC local damping `alpha`.
fn free_engine_damped(time_step: TimeStep, alpha: f64) -> Engine {
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: alpha,
        time_step,
        ..EngineConfig::default()
    };
    let contact = ContactLaw {
        normal_stiffness: 1.0,
        shear_stiffness: 1.0,
        ..ContactLaw::default()
    };
    Engine::new(config, ContactModel::uniform(contact).unwrap()).unwrap()
}

fn law(rheology: Rheology, shear_stiffness: f64) -> BondLaw {
    BondLaw {
        radius_multiplier: 1.0,
        normal_stiffness: shear_stiffness,
        shear_stiffness,
        tensile_strength: 10.0 * TAU,
        shear_strength: TAU,
        rheology,
        viscous_length: L0,
        reach_ratio: 0.1,
    }
}

/// Run `steps`; the slip speed of the bond point at the end (m/s). The
/// spins are free (a steady slide needs no torque), so the slip is shared
/// between the centres and the spins as the transient left it.
fn slide(engine: &mut Engine, bonds: &mut BondSet, steps: u64) -> Result<f64, StepError> {
    for _ in 0..steps {
        engine.step_with(bonds)?;
    }
    let b = engine.particles().bodies();
    let t = (b[1].position - b[0].position).normalize().perp();
    Ok(-((b[0].velocity - b[1].velocity).dot(t)
        + (b[0].angular_velocity + b[1].angular_velocity) * R))
}

/// Run past the boundary: the slip oscillation doubles (or more) each step
/// and the engine stops the run with a blow-up before it writes anything.
fn past_the_boundary(engine: &mut Engine, bonds: &mut BondSet) {
    let result = slide(engine, bonds, 3000);
    assert!(
        matches!(result, Err(StepError::BlowUp(_))),
        "{result:?}, bonds {:?}",
        bonds.stats()
    );
}

#[test]
fn rate_mode_dashpot_against_the_step() {
    let area = 2.0 * R;
    let c = ETA * area / L0;
    // Two equal disks: the dashpot on the bond point (mobility 6/m) is
    // stable for Δt < m/(3c), i.e. η Δt < m L₀ / (3A).
    let boundary = mass() / (3.0 * c);
    let rate = Rheology::Rate { viscosity: ETA };
    let force = 1.2 * TAU * area;
    let stiffness = TAU / (1e-4 * R); // elastic slip to the yield: 0.1 mm
    let (engine, bonds) = sliding_pair(law(rate, stiffness), TimeStep::Unchecked(boundary), force);
    let (critical, dashpot_limited) = bonds
        .pair_critical_step(
            &engine.particles().bodies()[0],
            &engine.particles().bodies()[1],
            0.0,
        )
        .unwrap();
    assert!(dashpot_limited);
    assert!(
        (critical / boundary - 1.0).abs() < 0.01,
        "estimate {critical} vs {boundary}"
    );

    // Below: steady Bingham slide, V = (F − τ_max A)/c.
    let (mut engine, mut bonds) = sliding_pair(
        law(rate, stiffness),
        TimeStep::Unchecked(0.9 * boundary),
        force,
    );
    bonds
        .check_time_step(engine.particles().bodies(), 0.9 * boundary, 0.0)
        .unwrap();
    let speed = slide(&mut engine, &mut bonds, 3000).unwrap();
    let expected = (force - TAU * area) / c;
    assert!(
        (speed / expected - 1.0).abs() < 0.01,
        "{speed} vs {expected}"
    );

    // Above: refused up front, by the bond check and by the engine.
    let (engine, bonds) = sliding_pair(
        law(rate, stiffness),
        TimeStep::Unchecked(1.1 * boundary),
        force,
    );
    match bonds.check_time_step(engine.particles().bodies(), 1.1 * boundary, 0.0) {
        Err(BondError::ViscousBond {
            viscosity,
            time_step,
            critical,
            max_product,
        }) => {
            assert_eq!(viscosity, ETA);
            assert_eq!(time_step, 1.1 * boundary);
            assert!(critical < time_step);
            assert!((max_product / (mass() * L0 / (3.0 * area)) - 1.0).abs() < 0.01);
        }
        other => panic!("expected ViscousBond, got {other:?}"),
    }
    let (mut engine, mut bonds) =
        sliding_pair(law(rate, stiffness), TimeStep::Fixed(1.1 * boundary), force);
    assert!(matches!(
        engine.step_with(&mut bonds),
        Err(StepError::Invalid(ContactError::UnstableTimeStep { .. }))
    ));
    // Run anyway, well past it: the blow-up is caught, not written out.
    let (mut engine, mut bonds) = sliding_pair(
        law(rate, stiffness),
        TimeStep::Unchecked(3.0 * boundary),
        force,
    );
    past_the_boundary(&mut engine, &mut bonds);
}

#[test]
fn paper_mode_eq5_stiffness_against_the_step() {
    let area = 2.0 * R;
    // Yielded, Eq. 4 adds k̄s A Δt V per step: a dashpot c = k̄s A Δt, stable
    // for Δt² < m/(3 k̄s A); with k̄s = η/(Δt L₀): η Δt < m L₀ / (3A).
    let product = mass() * L0 / (3.0 * area);
    let force = 1.2 * TAU * area;
    let at = |fraction: f64| {
        let dt = 1e-3;
        let eta = fraction * product / dt;
        (law(Rheology::Paper, eta / (dt * L0)), dt)
    };
    // Below: steady slide at V = (F − τ_max A)/(k̄s A Δt).
    let (l, dt) = at(0.9);
    let (mut engine, mut bonds) = sliding_pair(l, TimeStep::Unchecked(dt), force);
    bonds
        .check_time_step(engine.particles().bodies(), dt, 0.0)
        .unwrap();
    let speed = slide(&mut engine, &mut bonds, 3000).unwrap();
    let expected = (force - TAU * area) / (l.shear_stiffness * area * dt);
    assert!(
        (speed / expected - 1.0).abs() < 0.01,
        "{speed} vs {expected}"
    );

    // Above: refused, naming the stiffness and the η Δt bound.
    let (l, dt) = at(1.1);
    let (engine, bonds) = sliding_pair(l, TimeStep::Unchecked(dt), force);
    match bonds.check_time_step(engine.particles().bodies(), dt, 0.0) {
        Err(BondError::StiffBond {
            shear_stiffness,
            viscosity,
            max_product,
            ..
        }) => {
            assert_eq!(shear_stiffness, l.shear_stiffness);
            assert!((viscosity * dt / (1.1 * product) - 1.0).abs() < 1e-9);
            assert!(
                (max_product / product - 1.0).abs() < 0.01,
                "{max_product} vs {product}"
            );
        }
        other => panic!("expected StiffBond, got {other:?}"),
    }
    let (mut engine, mut bonds) = sliding_pair(l, TimeStep::Fixed(dt), force);
    assert!(matches!(
        engine.step_with(&mut bonds),
        Err(StepError::Invalid(ContactError::UnstableTimeStep { .. }))
    ));
    // Well past it (also past the elastic spring's bound, √2 higher): blow-up.
    let (l, dt) = at(3.0);
    let (mut engine, mut bonds) = sliding_pair(l, TimeStep::Unchecked(dt), force);
    past_the_boundary(&mut engine, &mut bonds);
}

#[test]
fn a_fractional_step_counts_the_bonds() {
    let rate = Rheology::Rate { viscosity: ETA };
    let (mut engine, mut bonds) =
        sliding_pair(law(rate, TAU / (1e-4 * R)), TimeStep::Fraction(0.9), 0.0);
    engine.step_with(&mut bonds).unwrap();
    let dt = engine.time_step().unwrap();
    bonds
        .check_time_step(engine.particles().bodies(), dt, 0.0)
        .unwrap();
    let boundary = mass() / (3.0 * ETA * 2.0 * R / L0);
    assert!(dt <= 0.9 * boundary * 1.0001, "{dt} vs {boundary}");
}

/// PFC local damping multiplies the whole force by 1 + α in the mode that
/// limits the step (each velocity flipping sign every step against its
/// force): the bond check lowers a dashpot's limit by 1 + α and a spring's
/// by √(1+α), and refuses a step the undamped pair would take, as the
/// engine's estimate does.
#[test]
fn local_damping_lowers_the_bonds_limits() {
    let alpha = 0.7;
    let rate = Rheology::Rate { viscosity: ETA };
    let stiffness = TAU / (1e-4 * R);
    let (engine, bonds) =
        sliding_pair_damped(law(rate, stiffness), TimeStep::Unchecked(1e-3), 0.0, alpha);
    let b = engine.particles().bodies();
    // The dashpot sets the step (`Δt < m/(3c)` undamped, to 1 %: above).
    let (undamped, dashpot_limited) = bonds.pair_critical_step(&b[0], &b[1], 0.0).unwrap();
    let (damped, still_dashpot_limited) = bonds.pair_critical_step(&b[0], &b[1], alpha).unwrap();
    assert!(dashpot_limited && still_dashpot_limited);
    assert!(
        (damped * (1.0 + alpha) / undamped - 1.0).abs() < 0.01,
        "{damped} vs {undamped} / 1.7"
    );
    let dt = 0.9 * undamped;
    bonds.check_time_step(b, dt, 0.0).unwrap();
    match bonds.check_time_step(b, dt, alpha) {
        Err(BondError::ViscousBond {
            time_step,
            critical,
            ..
        }) => {
            assert_eq!(time_step, dt);
            assert_eq!(critical, damped);
        }
        other => panic!("expected ViscousBond, got {other:?}"),
    }
    let (mut engine, bonds) =
        sliding_pair_damped(law(rate, stiffness), TimeStep::Unchecked(1e-3), 0.0, alpha);
    let estimate = engine.critical_time_step_with(&bonds);
    assert!(estimate <= damped * (1.0 + 1e-12), "{estimate} vs {damped}");

    // Implicit dashpots: the springs set it, lowered by exactly √(1+α).
    let (engine, bonds) = implicit(law(rate, stiffness), TimeStep::Unchecked(1e-3), 0.0);
    let b = engine.particles().bodies();
    let (undamped, _) = bonds.pair_critical_step(&b[0], &b[1], 0.0).unwrap();
    let (damped, dashpot_limited) = bonds.pair_critical_step(&b[0], &b[1], alpha).unwrap();
    assert!(!dashpot_limited);
    assert!(
        (damped * (1.0 + alpha).sqrt() / undamped - 1.0).abs() < 1e-12,
        "{damped} vs {undamped} / √1.7"
    );

    // α outside [0, 1), or NaN, is named by both checks.
    for bad in [f64::NAN, -0.1, 1.0, f64::INFINITY] {
        let named = |r: Result<(), BondError>| {
            matches!(r, Err(BondError::InvalidValue { field: "local_damping", value, .. })
                if value.to_bits() == bad.to_bits())
        };
        assert!(named(bonds.check_time_step(b, 1e-3, bad)), "{bad}");
        assert!(
            named(bonds.pair_critical_step(&b[0], &b[1], bad).map(|_| ())),
            "{bad}"
        );
    }
}

/// The rate mode with implicit dashpots, on the same sliding pair.
fn implicit(law: BondLaw, time_step: TimeStep, force: f64) -> (Engine, BondSet) {
    let (engine, bonds) = sliding_pair(law, time_step, force);
    (engine, bonds.with_dashpots(DashpotScheme::Implicit))
}

#[test]
fn implicit_dashpots_hold_far_past_the_explicit_boundary() {
    let area = 2.0 * R;
    let c = ETA * area / L0;
    let boundary = mass() / (3.0 * c);
    let rate = Rheology::Rate { viscosity: ETA };
    let force = 1.2 * TAU * area;
    // Springs soft enough that the explicit dashpot, not they, set the step:
    // their own limit is some 300 times the dashpot's.
    let soft = TAU / (1e-2 * R);
    let (engine, bonds) = implicit(law(rate, soft), TimeStep::Unchecked(boundary), force);
    let (p, q) = (
        &engine.particles().bodies()[0],
        &engine.particles().bodies()[1],
    );
    let (critical, dashpot_limited) = bonds.pair_critical_step(p, q, 0.0).unwrap();
    assert!(!dashpot_limited);
    // The springs' 2/ω, the shear spring on the bond point (mobility 6/m).
    let omega = (3.0 * soft * area * 2.0 / mass()).sqrt();
    assert!((critical * omega / 2.0 - 1.0).abs() < 1e-9, "{critical}");
    assert!(critical > 100.0 * boundary, "{critical} vs {boundary}");

    // At 100 times the explicit boundary: accepted, and the slide runs at
    // the analytic Bingham speed.
    let dt = 100.0 * boundary;
    let (mut engine, mut bonds) = implicit(law(rate, soft), TimeStep::Fixed(dt), force);
    bonds
        .check_time_step(engine.particles().bodies(), dt, 0.0)
        .unwrap();
    let speed = slide(&mut engine, &mut bonds, 3000).unwrap();
    let expected = (force - TAU * area) / c;
    assert!(
        (speed / expected - 1.0).abs() < 0.01,
        "{speed} vs {expected}"
    );

    // Where the springs set the step (stiff springs, a weak dashpot), the
    // implicit dashpot does not save a step past theirs: refused up front
    // as a stiff bond, and run anyway it blows up.
    let weak = Rheology::Rate { viscosity: 1e6 };
    let stiff = TAU / (1e-4 * R);
    let (engine, bonds) = implicit(law(weak, stiff), TimeStep::Unchecked(boundary), force);
    let (p, q) = (
        &engine.particles().bodies()[0],
        &engine.particles().bodies()[1],
    );
    let (critical, _) = bonds.pair_critical_step(p, q, 0.0).unwrap();
    match bonds.check_time_step(engine.particles().bodies(), 1.1 * critical, 0.0) {
        Err(BondError::StiffBond { time_step, .. }) => assert_eq!(time_step, 1.1 * critical),
        other => panic!("expected StiffBond, got {other:?}"),
    }
    let (mut engine, mut bonds) =
        implicit(law(weak, stiff), TimeStep::Unchecked(3.0 * critical), force);
    past_the_boundary(&mut engine, &mut bonds);
}

/// Two free disks a small gap apart (inside the viscous element's reach,
/// no bond, no contact) closing at a speed: the implicit dashpot takes the
/// step as backward Euler does, `u' = u / (1 + 2cΔt/m)`, without the
/// overshoot `u' = (1 − 2cΔt/m) u` of the explicit one, here 50 times the
/// explicit boundary.
#[test]
fn one_implicit_dashpot_is_backward_euler() {
    let area = 2.0 * R;
    let c = ETA * area / L0;
    let a = 50.0;
    let dt = a * mass() / c;
    let rate = Rheology::Rate { viscosity: ETA };
    let mut engine = free_engine(TimeStep::Unchecked(dt));
    let gap = 0.05 * R;
    let u0 = 1e-6;
    for (x, v) in [(0.0, 0.5 * u0), (2.0 * R + gap, -0.5 * u0)] {
        let mut spec = ParticleSpec::new(DVec2::new(x, 0.0), R, DENSITY);
        spec.velocity = DVec2::new(v, 0.0);
        engine.add_particle(spec).unwrap();
    }
    let mut bonds = BondSet::new(law(rate, 1e3), 1.0, 0, Reforming::NEVER)
        .unwrap()
        .with_dashpots(DashpotScheme::Implicit);
    let closing = |e: &Engine| {
        let b = e.particles().bodies();
        b[0].velocity.x - b[1].velocity.x
    };
    // The first kick is a half step; compare the second and third.
    engine.step_with(&mut bonds).unwrap();
    for _ in 0..2 {
        let before = closing(&engine);
        engine.step_with(&mut bonds).unwrap();
        let ratio = closing(&engine) / before;
        let backward_euler = 1.0 / (1.0 + 2.0 * a);
        assert!(
            (ratio / backward_euler - 1.0).abs() < 1e-9,
            "{ratio} vs {backward_euler}"
        );
    }
}

/// Two free disks joined by an unbreakable brittle bond, their moments of
/// inertia `rotational` times a solid disk's, one set spinning at
/// 1 mrad/s: the bond's shear with the spins is the fastest mode.
fn spinning_pair(time_step: TimeStep, rotational: f64) -> (Engine, BondSet) {
    let mut engine = free_engine(time_step);
    for x in [0.0, 2.0 * R] {
        engine
            .add_particle(
                ParticleSpec::new(DVec2::new(x, 0.0), R, DENSITY)
                    .with_rotational_inertia(rotational),
            )
            .unwrap();
    }
    engine
        .particles_mut()
        .set_angular_velocity(0, 1e-3)
        .unwrap();
    // Too strong to break, so that nothing but the step ends a swing.
    let unbreakable = BondLaw {
        tensile_strength: 1e20,
        shear_strength: 1e20,
        ..law(Rheology::Brittle, 1e9)
    };
    let mut bonds = BondSet::new(unbreakable, 1.0, 0, Reforming::NEVER).unwrap();
    bonds.bond_neighbours(&mut engine, 0.0).unwrap();
    (engine, bonds)
}

#[test]
fn a_bond_between_disks_four_times_harder_to_spin_takes_a_longer_step_and_holds_it() {
    let (mut solid, solid_bonds) = spinning_pair(TimeStep::Fraction(0.96), 1.0);
    let (mut scaled, mut scaled_bonds) = spinning_pair(TimeStep::Fraction(0.96), 4.0);
    let gain =
        scaled.critical_time_step_with(&scaled_bonds) / solid.critical_time_step_with(&solid_bonds);
    // The bond point's mobility across the bond, 1 + m R²/I, from 3 to 1.5:
    // √2 where the shear sets the bound.
    assert!((gain - 2f64.sqrt()).abs() < 1e-9, "{gain}");
    // At 0.96 of the longer step the scaled pair holds together, the bond
    // intact and the spin bounded.
    for _ in 0..20_000 {
        scaled.step_with(&mut scaled_bonds).unwrap();
    }
    assert_eq!(scaled_bonds.len(), 1);
    let spin = scaled.particles().bodies()[0].angular_velocity.abs();
    assert!(spin < 1e-2, "spin {spin} rad/s");
    // The same step for solid disks blows up.
    let dt = scaled.time_step().unwrap();
    let (mut too_long, mut bonds) = spinning_pair(TimeStep::Unchecked(dt), 1.0);
    let result = slide(&mut too_long, &mut bonds, 3000);
    assert!(matches!(result, Err(StepError::BlowUp(_))), "{result:?}");
}
