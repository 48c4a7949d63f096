//! Results do not depend on the number of threads: a 2,000-disk pile run
//! for 1,000 steps on 1 and on 2 threads gives bit-identical states.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, TimeStep, Wall,
};

/// A loose polydisperse heap of 2,000 disks falling into a box, from a
/// fixed-seed generator (xorshift), so that contacts form, slide and break.
fn pile() -> Engine {
    let law = ContactLaw {
        normal_stiffness: 3.5e10,
        shear_stiffness: 1.0e10,
        friction: 0.6,
        cohesion: 1.0e4,
        normal_dashpot: Dashpot::Restitution(0.5),
        shear_dashpot: Dashpot::Restitution(0.5),
        bond: None,
    };
    let config = EngineConfig {
        time_step: TimeStep::Fraction(0.3),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    e.add_wall(Wall::polyline(
        vec![
            DVec2::new(-5.0, 300.0),
            DVec2::new(-5.0, 0.0),
            DVec2::new(60.0, -8.0),
            DVec2::new(125.0, 0.0),
            DVec2::new(125.0, 300.0),
        ],
        0,
    ))
    .unwrap();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for k in 0..2000 {
        let (col, row) = (k % 40, k / 40);
        let r = 1.2 + 0.3 * uniform();
        let x = 1.5 + 3.0 * col as f64 + 0.1 * uniform();
        let y = 2.0 + 3.05 * row as f64;
        let v = DVec2::new(uniform() - 0.5, -2.0 * uniform());
        e.add_particle(ParticleSpec::new(DVec2::new(x, y), r, 2500.0).with_velocity(v))
            .unwrap();
    }
    e
}

fn run_on(threads: usize) -> (Vec<[u64; 5]>, u64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut e = pile();
        for _ in 0..1000 {
            e.step().unwrap();
        }
        state_of(&e)
    })
}

/// Every body's position and velocities, as bits, and the list builds.
fn state_of(e: &Engine) -> (Vec<[u64; 5]>, u64) {
    let state = e
        .particles()
        .bodies()
        .iter()
        .map(|b| {
            [
                b.position.x.to_bits(),
                b.position.y.to_bits(),
                b.velocity.x.to_bits(),
                b.velocity.y.to_bits(),
                b.angular_velocity.to_bits(),
            ]
        })
        .collect();
    (state, e.stats().neighbour_builds)
}

#[test]
fn pile_is_bit_identical_on_one_and_two_threads() {
    let (one, builds_one) = run_on(1);
    let (two, builds_two) = run_on(2);
    assert_eq!(builds_one, builds_two);
    assert!(builds_one > 1, "the pile never rebuilt its neighbour list");
    assert_eq!(one.len(), 2000);
    let differing = one.iter().zip(&two).filter(|(a, b)| a != b).count();
    assert_eq!(
        differing, 0,
        "{differing} particles differ between 1 and 2 threads"
    );
}

/// `Engine::run` called from a thread outside any pool moves its steps
/// onto a worker of the global pool (all the machine's cores): the same
/// states as one thread, step by step.
#[test]
fn engine_run_from_outside_the_pool_matches_one_thread() {
    let (one, _) = run_on(1);
    let (outside, builds) = std::thread::spawn(|| {
        assert_eq!(rayon::current_thread_index(), None);
        let mut e = pile();
        e.run(1000).unwrap();
        state_of(&e)
    })
    .join()
    .unwrap();
    assert!(builds > 1, "the pile never rebuilt its neighbour list");
    assert_eq!(one, outside);
}
