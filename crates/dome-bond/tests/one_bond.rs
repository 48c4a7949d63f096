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
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Unchecked(dt),
        ..EngineConfig::default()
    };
    let mut engine = Engine::new(
        config,
        ContactModel::uniform(ContactLaw::default()).unwrap(),
    )
    .unwrap();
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
        // Incremental: k steps have added k v Δt of stretch.
        let expected = -KN * area * v * DT * steps as f64;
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
    // σ = k̄n v Δt k reaches 1 MPa at k = 1000.
    assert!((1000..=1001).contains(&steps), "broke at step {steps}");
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
        let expected = KS * area * v * DT * steps as f64;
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
    // τ = k̄s v Δt k reaches 1 MPa at k = 2000.
    assert!((1999..=2001).contains(&steps), "broke at step {steps}");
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
        // M = k̄n I Δθ with Δθ = θ₂ − θ₁ = 2 w t: the beam of modulus k̄n L.
        let expected = KN * s.inertia * 2.0 * w * DT * steps as f64;
        let (_, torque) = engine.forces().unwrap();
        assert!(
            (torque[0] - expected).abs() <= 1e-9 * expected,
            "step {steps}"
        );
        assert!((torque[1] + expected).abs() <= 1e-9 * expected);
        assert!(steps < 1000);
    }
    // σ = |M| R̄ / I = 2 k̄n R̄ w Δt k reaches 1 MPa at k = 500.
    assert!((500..=501).contains(&steps), "broke at step {steps}");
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
