//! The linear contact bond breaks at its tensile and at its shear strength,
//! and not before.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactBondStrength, ContactLaw, ContactModel, Engine, EngineConfig, Fixity, ParticleSpec,
    TimeStep,
};

const KN: f64 = 3.5e10;
const KS: f64 = 1.0e10;
const TENSILE: f64 = 2.0e6;
const SHEAR: f64 = 3.0e6;

/// Two touching disks, bonded, the left one held, the right one moved at
/// `velocity` (a prescribed motion).
fn bonded_pair(velocity: DVec2) -> Engine {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: KS,
        friction: 0.0,
        bond: Some(ContactBondStrength {
            tensile: TENSILE,
            shear: SHEAR,
        }),
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.1),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(-1.0, 0.0), 1.0, 2500.0).with_fixity(Fixity::FIXED),
    )
    .unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(1.0, 0.0), 1.0, 2500.0)
            .with_fixity(Fixity::FIXED)
            .with_velocity(velocity),
    )
    .unwrap();
    assert_eq!(e.bond_touching_pairs(0.0).unwrap(), 1);
    e
}

#[test]
fn bond_breaks_in_tension_at_its_tensile_strength() {
    let v = 1e-3;
    let mut e = bonded_pair(DVec2::new(v, 0.0));
    let dt = e.resolve_time_step().unwrap();
    let gap_at_strength = TENSILE / KN;
    loop {
        let info = e.step().unwrap();
        // The forces of a step act at the positions before its drift.
        let gap = (e.particles().position(1) - e.particles().position(0)).length() - 2.0 - v * dt;
        if gap < gap_at_strength {
            // Below its strength the bond holds, and pulls back with k_n × gap.
            assert_eq!(info.bonds_broken, 0, "broke early at gap {gap}");
            assert_eq!(e.bond_count(), 1);
            let pull = e.forces().unwrap().0[1].x;
            // (plus the rounding of the gap, reconstructed from positions)
            assert!(
                (pull + KN * gap).abs() <= 1e-6 * KN * gap.abs() + KN * 1e-14,
                "force {pull}, gap {gap}"
            );
        } else {
            assert_eq!(info.bonds_broken, 1, "held past its strength at gap {gap}");
            assert!(gap < gap_at_strength + v * dt * 1.0001);
            assert_eq!(e.bond_count(), 0);
            break;
        }
    }
    // Broken for good: separated disks feel nothing.
    e.step().unwrap();
    assert_eq!(e.forces().unwrap().0[1], DVec2::ZERO);
}

#[test]
fn bond_breaks_in_shear_at_its_shear_strength() {
    let v = 1e-3;
    let mut e = bonded_pair(DVec2::new(0.0, v));
    let dt = e.resolve_time_step().unwrap();
    let slip_at_strength = SHEAR / KS;
    let mut drifted = 0.0;
    loop {
        // A step's forces are those of the slip before its drift.
        let slip = drifted;
        let info = e.step().unwrap();
        drifted += v * dt;
        if info.bonds_broken == 0 {
            // No Coulomb limit while bonded (μ = 0 here), the spring carries it all.
            assert!(
                slip < slip_at_strength * (1.0 + 1e-9),
                "held past strength: slip {slip}"
            );
            let shear_force = e.forces().unwrap().0[1].y.abs();
            // The contact turns by up to slip/2R = 1.5e-4 rad: the terms of
            // second order in it stay below 1e-7 of the force.
            assert!(
                (shear_force - KS * slip).abs() <= 1e-6 * KS * slip_at_strength,
                "shear force {shear_force} at slip {slip}"
            );
        } else {
            assert!(
                slip >= slip_at_strength * (1.0 - 1e-9),
                "broke early: slip {slip}"
            );
            assert!(slip < slip_at_strength + 2.0 * v * dt);
            break;
        }
    }
    assert_eq!(e.bond_count(), 0);
}

#[test]
fn unbondable_law_makes_no_bonds() {
    let law = ContactLaw {
        bond: None,
        ..ContactLaw::default()
    };
    let mut e = Engine::new(EngineConfig::default(), ContactModel::uniform(law).unwrap()).unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(-1.0, 0.0), 1.0, 2500.0))
        .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(1.0, 0.0), 1.0, 2500.0))
        .unwrap();
    assert_eq!(e.bond_touching_pairs(0.1).unwrap(), 0);
}

#[test]
fn a_bond_holds_across_a_gap_wider_than_the_skin() {
    // A strong bond stretched past the neighbour-list skin must stay in the
    // list (the broad phase alone would drop the pair).
    let law = ContactLaw {
        normal_stiffness: 1.0e6,
        shear_stiffness: 1.0e6,
        friction: 0.0,
        bond: Some(ContactBondStrength {
            tensile: 1.0e9,
            shear: 1.0e9,
        }),
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        skin: 0.2,
        time_step: TimeStep::Fraction(0.1),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(-1.0, 0.0), 1.0, 2500.0).with_fixity(Fixity::FIXED),
    )
    .unwrap();
    let v = 0.5;
    e.add_particle(
        ParticleSpec::new(DVec2::new(1.0, 0.0), 1.0, 2500.0)
            .with_fixity(Fixity::FIXED)
            .with_velocity(DVec2::new(v, 0.0)),
    )
    .unwrap();
    assert_eq!(e.bond_touching_pairs(0.0).unwrap(), 1);
    let dt = e.resolve_time_step().unwrap();
    // Pull until the gap is five skins wide.
    let steps = (1.2 / (v * dt)).ceil() as u64;
    e.run(steps).unwrap();
    let gap = (e.particles().position(1) - e.particles().position(0)).length() - 2.0 - v * dt;
    assert!(gap > 5.0 * 0.2, "gap {gap}");
    assert!(e.stats().neighbour_builds > 1, "the list was never rebuilt");
    assert_eq!(e.bond_count(), 1);
    let pull = e.forces().unwrap().0[1].x;
    assert!(
        (pull + 1.0e6 * gap).abs() < 1e-6 * 1.0e6 * gap,
        "force {pull}, gap {gap}"
    );
}
