//! Results do not depend on the number of threads: a 2,000-disk pile run
//! for 1,000 steps on 1 and on 2 threads gives bit-identical states, and
//! byte-identical serialized engines (checkpoints). And the pair sums the
//! parts scatter are the whole forces, those from other parts included.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, TimeStep, Wall,
};

/// A loose polydisperse heap of 2,000 disks falling into a box, from a
/// fixed-seed generator (xorshift), so that contacts form, slide and break.
fn pile() -> Engine {
    pile_damped(EngineConfig::default().local_damping)
}

/// [`pile`] with the local damping coefficient `local_damping`.
fn pile_damped(local_damping: f64) -> Engine {
    pile_of(2000, local_damping)
}

/// [`pile`] of `disks` disks with the local damping coefficient
/// `local_damping`.
fn pile_of(disks: usize, local_damping: f64) -> Engine {
    let law = ContactLaw {
        normal_stiffness: 3.5e10,
        shear_stiffness: 1.0e10,
        friction: 0.6,
        cohesion: 1.0e4,
        normal_dashpot: Dashpot::Restitution(0.5),
        shear_dashpot: Dashpot::Restitution(0.5),
        bond: None,
    };
    // A wide skin over staggered rows: enough candidate pairs (over
    // 2 × 2,048) that the passes split in parts on two threads. The step,
    // 0.45 of an estimate that counts the local damping, moves the pile
    // far enough in 1,000 steps to rebuild its list.
    let config = EngineConfig {
        time_step: TimeStep::Fraction(0.45),
        skin: 1.0,
        local_damping,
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
    for k in 0..disks {
        let (col, row) = (k % 40, k / 40);
        let r = 1.2 + 0.3 * uniform();
        // Odd rows offset by half a column: two neighbours above, two below.
        let x = 1.5 + 3.0 * col as f64 + 1.5 * (row % 2) as f64 + 0.1 * uniform();
        let y = 2.0 + 3.05 * row as f64;
        let v = DVec2::new(uniform() - 0.5, -2.0 * uniform());
        e.add_particle(ParticleSpec::new(DVec2::new(x, y), r, 2500.0).with_velocity(v))
            .unwrap();
    }
    e
}

/// The pile after 1,000 steps on a pool of `threads`.
fn pile_on(threads: usize) -> Engine {
    pile_of_on(2000, threads)
}

/// The pile of `disks` disks after 1,000 steps on a pool of `threads`.
fn pile_of_on(disks: usize, threads: usize) -> Engine {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut e = pile_of(disks, EngineConfig::default().local_damping);
        for _ in 0..1000 {
            e.step().unwrap();
        }
        e
    })
}

fn run_on(threads: usize) -> (Vec<[u64; 5]>, u64) {
    state_of(&pile_on(threads))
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
    let two_threads = pile_on(2);
    // Over 2 × 2,048 pairs, big lists' parts.
    let pairs = two_threads.neighbour_pairs().count();
    assert!(pairs > 2 * 2048, "{pairs} pairs: not a big list");
    let (two, builds_two) = state_of(&two_threads);
    assert_eq!(builds_one, builds_two);
    assert!(builds_one > 1, "the pile never rebuilt its neighbour list");
    assert_eq!(one.len(), 2000);
    let differing = one.iter().zip(&two).filter(|(a, b)| a != b).count();
    assert_eq!(
        differing, 0,
        "{differing} particles differ between 1 and 2 threads"
    );
}

/// A small list (between 2 × 512 and 2 × 2,048 pairs) is cut finer, into 2
/// or 4 parts, so that a small scene uses a second core: its results too
/// are the same on 1 and 2 threads.
#[test]
fn small_pile_is_bit_identical_on_one_and_two_threads() {
    let one = pile_of_on(600, 1);
    let two = pile_of_on(600, 2);
    let pairs = two.neighbour_pairs().count();
    assert!(
        (2 * 512..2 * 2048).contains(&pairs),
        "{pairs} pairs: not a small list of several parts"
    );
    let ((one, builds_one), (two, builds_two)) = (state_of(&one), state_of(&two));
    assert!(builds_one > 1, "the pile never rebuilt its neighbour list");
    assert_eq!(builds_one, builds_two);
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

/// The serialized engine (what a checkpoint holds) carries neither the
/// thread count's partition of the passes nor wall-clock timers: the same
/// state gives the same bytes on 1 and 2 threads, and loading them gives
/// an engine that steps on as the original does.
#[test]
fn serialized_engines_are_byte_identical_on_one_and_two_threads() {
    let (mut one, two) = (pile_on(1), pile_on(2));
    let bytes = postcard::to_stdvec(&one).unwrap();
    assert_eq!(bytes, postcard::to_stdvec(&two).unwrap());
    let mut loaded: Engine = postcard::from_bytes(&bytes).unwrap();
    for _ in 0..200 {
        one.step().unwrap();
        loaded.step().unwrap();
    }
    assert_eq!(state_of(&one), state_of(&loaded));
}

/// The pair loop sums each particle's pair forces as it goes, part by part,
/// and the per-particle pass adds those from pairs of earlier parts. Over a
/// step without local damping, every disk's change of velocity and of spin
/// must be the step times the force and torque that `forces()` gathers
/// from every contact: a pair from another part missed, or counted twice,
/// is a whole contact force off.
#[test]
fn integrated_forces_are_every_contacts_on_a_list_of_several_parts() {
    let mut e = pile_damped(0.0);
    // Until the heap lands: a contact per disk at least.
    let mut steps = 0;
    while e.touching_contacts() < 2000 {
        e.step().unwrap();
        steps += 1;
        assert!(steps < 20_000, "the heap never landed");
    }
    let pairs = e.neighbour_pairs().count();
    assert!(pairs > 2 * 2048, "{pairs} pairs: one part only");
    let before: Vec<(DVec2, f64)> = e
        .particles()
        .bodies()
        .iter()
        .map(|b| (b.velocity, b.angular_velocity))
        .collect();
    e.step().unwrap();
    let dt = e.time_step().unwrap();
    let (force, torque) = e.forces().unwrap();
    let p = e.particles();
    let mut worst = 0.0f64;
    for (i, (b, &(v0, w0))) in p.bodies().iter().zip(&before).enumerate() {
        let m = p.mass()[i];
        let dv = b.velocity - v0;
        let expected = dt * force[i] / m;
        let scale = dt * (force[i].length() / m + 9.81) + 1e-300;
        worst = worst.max((dv - expected).length() / scale);
        let dw = b.angular_velocity - w0;
        let expected_w = dt * torque[i] / p.inertia(i);
        let scale_w = expected_w.abs() + dt * force[i].length() * b.radius / p.inertia(i) + 1e-300;
        worst = worst.max((dw - expected_w).abs() / scale_w);
    }
    assert!(
        worst < 1e-9,
        "velocity change off the reported force by {worst:e} (relative)"
    );
}

/// A hook that reads the bodies and the list, as the bonds do: a weak
/// spring between every candidate pair's centres, and a drag on each disk.
struct PairSprings;

impl dome_contact::ForceHook for PairSprings {
    fn add_forces(
        &mut self,
        view: &dome_contact::EngineView<'_>,
        force: &mut [DVec2],
        torque: &mut [f64],
    ) {
        for &key in view.pair_keys {
            let (i, j) = ((key >> 32) as usize, (key & 0xffff_ffff) as usize);
            let f = 1.0e6 * view.separation(i, j);
            force[i] += f;
            force[j] -= f;
        }
        for (k, b) in view.bodies.iter().enumerate() {
            force[k] -= 1.0e3 * b.velocity;
            torque[k] -= 1.0e3 * b.angular_velocity;
        }
    }
}

/// The hook beside the contact pass (`step_with_concurrent_hook` on two
/// threads) gives the states of the hook after it on one, to the bit.
#[test]
fn a_hook_beside_the_contacts_steps_as_a_hook_after_them() {
    let steps = |threads: usize, concurrent: bool| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut e = pile();
                dome_contact::on_pool_worker(|| {
                    for _ in 0..600 {
                        if concurrent {
                            e.step_with_concurrent_hook(&mut PairSprings).unwrap();
                        } else {
                            e.step_with(&mut PairSprings).unwrap();
                        }
                    }
                });
                let forces = e.forces().unwrap();
                (state_of(&e), forces)
            })
    };
    let (after, after_forces) = steps(1, false);
    let (beside, beside_forces) = steps(2, true);
    assert!(after.1 > 1, "the pile never rebuilt its neighbour list");
    assert_eq!(after, beside);
    assert_eq!(after_forces, beside_forces);
    // And the hook did act: the pile without it ends elsewhere.
    let plain = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            let mut e = pile();
            e.run(600).unwrap();
            state_of(&e)
        });
    assert_ne!(plain.0, after.0);
}
