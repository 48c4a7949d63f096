//! Sleeping particles (`Particles::sleep`): a sleeper stays exactly where it
//! is, a pair of sleepers keeps its contact force through neighbour-list
//! rebuilds and checkpoints, awake disks feel sleepers as fixed obstacles,
//! and a woken disk moves again.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, SleepRule, TimeStep,
    Wall,
};

/// A settled layer of 3 rows of 10 disks in a box, at rest.
fn settled_layer() -> Engine {
    let law = ContactLaw {
        normal_stiffness: 1.0e8,
        shear_stiffness: 3.0e7,
        friction: 0.5,
        cohesion: 0.0,
        normal_dashpot: Dashpot::Restitution(0.3),
        shear_dashpot: Dashpot::Restitution(0.3),
        bond: None,
    };
    let config = EngineConfig {
        time_step: TimeStep::Fraction(0.3),
        local_damping: 0.7,
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    // A box: on an open floor the rows roll apart (nothing resists
    // rolling) and the layer never comes to rest.
    e.add_wall(Wall::polyline(
        vec![
            DVec2::new(-1.0, 10.0),
            DVec2::new(-1.0, 0.0),
            DVec2::new(20.0, 0.0),
            DVec2::new(20.0, 10.0),
        ],
        0,
    ))
    .unwrap();
    for row in 0..3 {
        for k in 0..10 {
            // Staggered rows, slightly apart: they settle into contact.
            let x = 2.0 * k as f64 + if row % 2 == 1 { 1.0 } else { 0.0 };
            let y = 1.0 + 1.8 * row as f64;
            e.add_particle(ParticleSpec::new(DVec2::new(x, y), 0.99, 2500.0))
                .unwrap();
        }
    }
    e.run(20_000).unwrap();
    e
}

fn positions(e: &Engine) -> Vec<(u64, u64)> {
    e.particles()
        .bodies()
        .iter()
        .map(|b| (b.position.x.to_bits(), b.position.y.to_bits()))
        .collect()
}

/// The highest point of any disk (m).
fn top_of(e: &Engine) -> f64 {
    e.particles()
        .bodies()
        .iter()
        .map(|b| b.position.y + b.radius)
        .fold(0.0, f64::max)
}

#[test]
fn sleepers_stay_put_and_keep_their_forces_through_rebuilds() {
    let mut e = settled_layer();
    let n = e.particles().len();
    for i in 0..n {
        e.particles_mut().sleep(i).unwrap();
    }
    assert_eq!(e.particles().sleeping(), n);
    e.step().unwrap();
    let (force, _) = e.forces().unwrap();
    let before = positions(&e);
    // The layer rests on its contacts: what is kept is not trivial.
    assert!(e.touching_contacts() >= 40, "{}", e.touching_contacts());
    let weight: f64 = e.particles().mass().iter().sum::<f64>() * 9.81;
    // A far disk makes the list stale: it is rebuilt, and the sleepers'
    // contacts must come through it with their forces.
    e.add_particle(ParticleSpec::new(DVec2::new(80.0, 5.0), 0.99, 2500.0))
        .unwrap();
    e.run(500).unwrap();
    assert!(e.stats().neighbour_builds >= 2);
    assert_eq!(positions(&e)[..n], before[..]);
    let (after, _) = e.forces().unwrap();
    for i in 0..n {
        assert_eq!(
            (force[i].x.to_bits(), force[i].y.to_bits()),
            (after[i].x.to_bits(), after[i].y.to_bits()),
            "disk {i}: {:?} before the rebuild, {:?} after",
            force[i],
            after[i]
        );
    }
    // The layer was at rest: the constraint carries little of the weight.
    let imbalance: f64 = after[..n].iter().map(|f| f.length()).sum();
    assert!(imbalance < 1e-3 * weight, "{imbalance} N of {weight} N");
}

#[test]
fn a_falling_disk_rests_on_sleepers_and_a_woken_disk_moves() {
    let mut e = settled_layer();
    let n = e.particles().len();
    for i in 0..n {
        e.particles_mut().sleep(i).unwrap();
    }
    let before = positions(&e);
    let top = top_of(&e);
    let drop = e
        .add_particle(ParticleSpec::new(DVec2::new(9.5, top + 3.0), 0.99, 2500.0))
        .unwrap();
    e.run(30_000).unwrap();
    // It landed on the layer and stays on it; the sleepers did not move.
    let b = e.particles().bodies()[drop];
    assert!(b.position.y > top - 0.5, "{:?}", b.position);
    assert!(b.velocity.length() < 1e-2, "{:?}", b.velocity);
    assert_eq!(positions(&e)[..n], before[..]);
    // The net force on the sleepers under it now carries its weight.
    let (force, _) = e.forces().unwrap();
    let carried: f64 = force[..n].iter().map(|f| f.y).sum();
    let weight = e.particles().mass()[drop] * 9.81;
    approx::assert_relative_eq!(-carried, weight, max_relative = 0.05);
    // Woken, the top row's disks under the load move again.
    for i in 2 * 10..n {
        e.particles_mut().wake(i).unwrap();
    }
    assert_eq!(e.particles().sleeping(), 20);
    e.run(2_000).unwrap();
    assert_ne!(positions(&e)[20..n], before[20..n]);
    assert_eq!(positions(&e)[..20], before[..20]);
}

#[test]
fn a_velocity_set_on_a_sleeper_wakes_it() {
    let mut e = settled_layer();
    e.particles_mut().sleep(25).unwrap();
    e.particles_mut().sleep(25).unwrap();
    assert_eq!(e.particles().sleeping(), 1);
    assert_eq!(e.particles().bodies()[25].velocity, DVec2::ZERO);
    e.particles_mut()
        .set_velocity(25, DVec2::new(0.0, 1.0))
        .unwrap();
    assert!(!e.particles().bodies()[25].asleep);
    assert_eq!(e.particles().sleeping(), 0);
    assert!(e.particles_mut().sleep(999).is_err());
}

#[test]
fn the_sleep_rule_puts_calm_disks_to_sleep_and_wakes_a_loaded_one() {
    let mut e = settled_layer();
    let n = e.particles().len();
    // Stop the disks that roll along the floor (nothing resists rolling).
    for i in 0..n {
        e.particles_mut().set_velocity(i, DVec2::ZERO).unwrap();
        e.particles_mut().set_angular_velocity(i, 0.0).unwrap();
    }
    e.run(5_000).unwrap();
    let rule = SleepRule {
        calm_speed: 1e-3,
        calm_updates: 3,
        wake_imbalance: 0.1,
    };
    let mut calm = Vec::new();
    // The settled layer is at rest; only the disks right of x = 10 m are
    // eligible, and they sleep at the third calm update, not before.
    let eligible = |b: &dome_contact::Body| b.position.x > 10.0;
    let right = e
        .particles()
        .bodies()
        .iter()
        .filter(|b| eligible(b))
        .count();
    assert!(right > 5 && right < n);
    for update in 1..=3 {
        assert_eq!(e.particles().sleeping(), 0, "asleep before update {update}");
        e.step().unwrap();
        e.update_sleep(rule, &mut calm, eligible).unwrap();
    }
    assert_eq!(e.particles().sleeping(), right);
    assert!(e
        .particles()
        .bodies()
        .iter()
        .all(|b| b.asleep == eligible(b)));
    // A disk dropped on the sleepers loads them: some wake.
    let top = top_of(&e);
    e.add_particle(ParticleSpec::new(DVec2::new(15.0, top + 1.0), 0.99, 2500.0))
        .unwrap();
    let dropped = n;
    let mut woken = false;
    for _ in 0..200 {
        e.run(20).unwrap();
        e.update_sleep(rule, &mut calm, eligible).unwrap();
        woken |= e.particles().sleeping() < right;
    }
    assert!(woken, "no sleeper woke under the dropped disk");
    assert_eq!(calm.len(), dropped + 1);
    let bad = SleepRule {
        calm_speed: -1.0,
        ..rule
    };
    assert!(e.update_sleep(bad, &mut calm, |_| true).is_err());
}
