//! One parallel bond between two disks with prescribed motion: tension,
//! shear and bending against the analytic beam response (Potyondy & Cundall
//! 2004, Eqs. 2–6), failure at the stated strengths, and the yielded bond of
//! the two Bingham modes.
#![allow(clippy::unwrap_used)]

use dome_bond::{BondLaw, BondSection, BondSet, Reforming, Rheology};
use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Engine, EngineConfig, Fixity, ParticleSpec, TimeStep,
};

const DT: f64 = 1e-3;
const KN: f64 = 1e9;
const KS: f64 = 5e8;
const STRENGTH: f64 = 1e6;

fn law(rheology: Rheology) -> BondLaw {
    BondLaw {
        radius_multiplier: 1.0,
        normal_stiffness: KN,
        shear_stiffness: KS,
        tensile_strength: STRENGTH,
        shear_strength: STRENGTH,
        rheology,
        viscous_length: 4.0,
        reach_ratio: 0.1,
    }
}

/// Two unit disks (thickness 1 m) touching at x = 1, both driven: disk 0
/// with `(v0, w0)`, disk 1 with `(v1, w1)`.
fn pair(v0: DVec2, w0: f64, v1: DVec2, w1: f64, rheology: Rheology, dt: f64) -> (Engine, BondSet) {
    pair_touching(ContactLaw::default(), [v0, v1], [w0, w1], rheology, dt)
}

/// [`pair`] with the disks' contact law `contact`.
fn pair_touching(
    contact: ContactLaw,
    [v0, v1]: [DVec2; 2],
    [w0, w1]: [f64; 2],
    rheology: Rheology,
    dt: f64,
) -> (Engine, BondSet) {
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Unchecked(dt),
        ..EngineConfig::default()
    };
    let mut engine = Engine::new(config, ContactModel::uniform(contact).unwrap()).unwrap();
    let fixed = Fixity {
        translation: true,
        rotation: true,
    };
    for (x, v, w) in [(0.0, v0, w0), (2.0, v1, w1)] {
        let i = engine
            .add_particle(
                ParticleSpec::new(DVec2::new(x, 0.0), 1.0, 2500.0)
                    .with_velocity(v)
                    .with_fixity(fixed),
            )
            .unwrap();
        engine.particles_mut().set_angular_velocity(i, w).unwrap();
    }
    let mut bonds = BondSet::new(law(rheology), 1.0, 0, Reforming::NEVER).unwrap();
    assert_eq!(bonds.bond_neighbours(&mut engine, 0.0).unwrap(), 1);
    (engine, bonds)
}

#[test]
fn section_of_a_2d_bond() {
    let s = BondSection::new(0.5, 2.0, 3.0, 4.0);
    assert_eq!(s.radius, 1.0);
    assert_eq!(s.area, 8.0);
    assert!((s.inertia - 4.0 * 8.0 / 12.0).abs() < 1e-12, "t (2R)³/12");
}

#[test]
fn pure_tension_follows_the_spring_and_breaks_at_the_tensile_strength() {
    let v = 1e-3;
    let (mut engine, mut bonds) = pair(
        DVec2::ZERO,
        0.0,
        DVec2::new(v, 0.0),
        0.0,
        Rheology::Brittle,
        DT,
    );
    let area = 2.0;
    let mut steps = 0u64;
    while !bonds.is_empty() {
        engine.step_with(&mut bonds).unwrap();
        steps += 1;
        if bonds.is_empty() {
            break;
        }
        // Incremental: the k-th step's force is at x(t_{k-1}), after k - 1
        // drifts of v Δt.
        let expected = -KN * area * v * DT * (steps - 1) as f64;
        let (force, _) = engine.forces().unwrap();
        assert!(
            (force[1].x - expected).abs() <= 1e-9 * expected.abs(),
            "step {steps}: {} vs {expected}",
            force[1].x
        );
        assert!((force[0].x + expected).abs() <= 1e-9 * expected.abs());
        let stress = -bonds.bonds()[0].normal_force / area;
        assert!(stress < STRENGTH, "intact above the strength: {stress}");
        assert!(steps < 2000);
    }
    // σ = k̄n v Δt (k - 1) reaches 1 MPa at k = 1001.
    assert!((1001..=1002).contains(&steps), "broke at step {steps}");
    assert_eq!(bonds.stats().broken_tension, 1);
}

#[test]
fn pure_shear_follows_the_spring_and_breaks_at_the_shear_strength() {
    let v = 1e-3;
    let (mut engine, mut bonds) = pair(
        DVec2::ZERO,
        0.0,
        DVec2::new(0.0, v),
        0.0,
        Rheology::Brittle,
        DT,
    );
    let area = 2.0;
    let mut steps = 0u64;
    while !bonds.is_empty() {
        engine.step_with(&mut bonds).unwrap();
        steps += 1;
        if bonds.is_empty() {
            break;
        }
        let expected = KS * area * v * DT * (steps - 1) as f64;
        let (force, torque) = engine.forces().unwrap();
        // The bond turns by u/2R < 1e-3 rad: second-order effects below 1e-6.
        assert!(
            (force[0].y - expected).abs() <= 1e-6 * expected,
            "step {steps}: {} vs {expected}",
            force[0].y
        );
        // Lever arm R on each disk.
        assert!((torque[0] - expected).abs() <= 1e-6 * expected);
        assert!((torque[1] - expected).abs() <= 1e-6 * expected);
        assert!(steps < 4000);
    }
    // τ = k̄s v Δt (k - 1) reaches 1 MPa at k = 2001.
    assert!((2000..=2002).contains(&steps), "broke at step {steps}");
    assert_eq!(bonds.stats().broken_shear, 1);
}

#[test]
fn pure_bending_follows_the_beam_and_breaks_at_the_tensile_strength() {
    let w = 1e-3;
    let (mut engine, mut bonds) = pair(DVec2::ZERO, -w, DVec2::ZERO, w, Rheology::Brittle, DT);
    let s = BondSection::new(1.0, 1.0, 1.0, 1.0);
    let mut steps = 0u64;
    while !bonds.is_empty() {
        engine.step_with(&mut bonds).unwrap();
        steps += 1;
        if bonds.is_empty() {
            break;
        }
        // M = k̄n I Δθ with Δθ = θ₂ − θ₁ = 2 w t (t = (k - 1) Δt at the
        // k-th step's force): the beam of modulus k̄n L.
        let expected = KN * s.inertia * 2.0 * w * DT * (steps - 1) as f64;
        let (_, torque) = engine.forces().unwrap();
        assert!(
            (torque[0] - expected).abs() <= 1e-9 * expected,
            "step {steps}"
        );
        assert!((torque[1] + expected).abs() <= 1e-9 * expected);
        assert!(steps < 1000);
    }
    // σ = |M| R̄ / I = 2 k̄n R̄ w Δt (k - 1) reaches 1 MPa at k = 501.
    assert!((501..=502).contains(&steps), "broke at step {steps}");
}

/// The steady shear force of a yielded bond sliding at `v`, at step `dt`.
fn yielded_force(rheology: Rheology, v: f64, dt: f64) -> (f64, bool) {
    let (mut engine, mut bonds) = pair(DVec2::ZERO, 0.0, DVec2::new(0.0, v), 0.0, rheology, dt);
    // Slide 4 mm (past the 4 µm / 8 µm of elastic slip to the yield).
    let steps = (4e-3 / (v * dt)) as u64;
    for _ in 0..steps {
        engine.step_with(&mut bonds).unwrap();
    }
    let (force, _) = engine.forces().unwrap();
    // The shear component, along perp(n) at the evaluation (one drift back):
    // the stretch of the slide adds a normal force, tilted by the slide.
    let p = engine.particles();
    let at = |i: usize| p.position(i) - dt * p.velocity(i);
    let t = (at(1) - at(0)).normalize().perp();
    (
        force[0].dot(t),
        bonds.bonds().first().is_some_and(|b| b.yielded),
    )
}

#[test]
fn rate_mode_yields_at_the_strength_and_adds_a_viscous_stress_independent_of_the_step() {
    let (eta, v) = (1e8, 1e-2);
    let area = 2.0;
    // τ = τ_max + η V / L₀ on the section; V = v cos θ, θ < 2e-3 rad.
    let expected = STRENGTH * area + eta * area / 4.0 * v;
    assert!(yielded_force(Rheology::Rate { viscosity: eta }, v, DT).0 > 0.0);
    for dt in [DT, 0.5 * DT] {
        let (f, yielded) = yielded_force(Rheology::Rate { viscosity: eta }, v, dt);
        assert!(yielded);
        assert!(
            (f / expected - 1.0).abs() < 1e-5,
            "dt {dt}: {f} vs {expected}"
        );
    }
}

#[test]
fn paper_mode_viscous_stress_is_proportional_to_the_step() {
    let v = 1e-2;
    let area = 2.0;
    let (f1, y1) = yielded_force(Rheology::Paper, v, DT);
    let (f2, y2) = yielded_force(Rheology::Paper, v, 0.5 * DT);
    assert!(y1 && y2);
    // τ = τ_max + k̄s V Δt (Eq. 4): η = k̄s Δt L₀ halves with the step.
    let excess = |f: f64| f - STRENGTH * area;
    assert!(
        (excess(f1) / (KS * area * v * DT) - 1.0).abs() < 1e-5,
        "{}",
        excess(f1)
    );
    assert!(
        (excess(f2) / excess(f1) - 0.5).abs() < 1e-5,
        "ratio {}",
        excess(f2) / excess(f1)
    );
    let law = law(Rheology::Paper);
    assert!((law.plastic_viscosity(0.5 * DT) / law.plastic_viscosity(DT) - 0.5).abs() < 1e-12);
}

#[test]
fn paper_constructor_is_eq_5() {
    let law = BondLaw::paper(4e5, 1e9, 0.5, 6.0).unwrap();
    assert!((law.shear_stiffness - 1e9 / (0.5 * 6.0)).abs() < 1e-3);
    assert!((law.plastic_viscosity(0.5) - 1e9).abs() < 1e-3);
    assert!(BondLaw::paper(4e5, -1.0, 0.5, 6.0).is_err());
    assert!(BondLaw::paper(f64::NAN, 1e9, 0.5, 6.0).is_err());
}

#[test]
fn a_bond_in_shear_follows_the_disks_through_changing_steps() {
    // Disk 1 rocks across the bond (its spin held, disk 0 held), the step 4
    // times as long while it is above the bond's axis as below, so that
    // every change falls where it is fastest. The bond's shear force grows
    // by k̄s A v Δt over the step the velocity moved the disk, and so holds
    // -k̄s A y at every step; grown over the step about to be taken, it
    // would gain k̄s A v (Δtₙ − Δtₙ₋₁) at each change, the same sign at
    // both crossings, about 12 % of the amplitude's force per crossing.
    // Frictionless contact: where the disks graze (the free disk's x moves
    // by rounding) the contact pushes along the axis only.
    let frictionless = ContactLaw {
        friction: 0.0,
        ..ContactLaw::default()
    };
    let (mut engine, mut bonds) = pair_touching(
        frictionless,
        [DVec2::ZERO; 2],
        [0.0; 2],
        Rheology::Brittle,
        DT,
    );
    engine
        .particles_mut()
        .set_fixity(
            1,
            Fixity {
                translation: false,
                rotation: true,
            },
        )
        .unwrap();
    let area = 2.0;
    let k = KS * area;
    let omega = (k / engine.particles().mass()[1]).sqrt();
    // 1 % of the shear strength's displacement.
    let amplitude = 0.01 * STRENGTH * area / k;
    engine
        .particles_mut()
        .set_velocity(1, DVec2::new(0.0, amplitude * omega))
        .unwrap();
    let period = std::f64::consts::TAU / omega;
    let (long, short) = (period / 40.0, period / 160.0);
    let mut crossings = 0;
    while engine.time() < 20.0 * period {
        let y = engine.particles().position(1).y;
        engine
            .set_time_step(TimeStep::Unchecked(if y > 0.0 { long } else { short }))
            .unwrap();
        engine.step_with(&mut bonds).unwrap();
        assert_eq!(bonds.len(), 1, "the bond broke at t = {}", engine.time());
        crossings += usize::from((engine.particles().position(1).y > 0.0) != (y > 0.0));
        // The forces are those at the position the step started from; the
        // bond turns by y/2R < 1e-7 rad.
        let force = engine.forces().unwrap().0[1].y;
        eprintln!(
            "{:.5} {:.4e} {:.4e}",
            engine.time(),
            y,
            (force + k * y) / (k * amplitude)
        );
        assert!(
            (force + k * y).abs() <= 1e-4 * k * amplitude,
            "t = {:.4} s: force {force} N at y = {y} m, not {}",
            engine.time(),
            -k * y
        );
    }
    assert!(crossings >= 39, "{crossings} crossings in 20 periods");
}
