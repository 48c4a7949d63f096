//! `on_pool_worker`: a stretch of work on a rayon worker while the pool's
//! other workers keep awake for its passes. Each case runs on a thread of
//! its own with a deadline, so that a stretch that never ends fails the
//! test instead of hanging it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use dome_contact::on_pool_worker;

const DEADLINE: Duration = Duration::from_secs(30);

fn two_threads() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("a pool of two threads")
}

/// `f` on a thread of its own; its result, or a failure after the deadline.
fn within_deadline<R: Send + 'static>(f: impl FnOnce() -> R + Send + 'static) -> R {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(DEADLINE)
        .expect("the stretch did not end within the deadline")
}

/// Spin until `flag` is set (or a few seconds pass); whether it was.
fn wait_for(flag: &AtomicBool) -> bool {
    let start = Instant::now();
    while !flag.load(Ordering::Acquire) {
        if start.elapsed() > Duration::from_secs(5) {
            return false;
        }
        std::hint::spin_loop();
    }
    true
}

#[test]
fn a_stretch_runs_on_a_worker_and_another_worker_takes_its_passes() {
    let (owner, halves) = within_deadline(|| {
        two_threads().install(|| {
            on_pool_worker(|| {
                let owner = rayon::current_thread_index();
                // The first half waits for the second to start: both run,
                // so they run at once, on two workers.
                let started = AtomicBool::new(false);
                let halves = rayon::join(
                    || (wait_for(&started), rayon::current_thread_index()),
                    || {
                        started.store(true, Ordering::Release);
                        rayon::current_thread_index()
                    },
                );
                (owner, halves)
            })
        })
    });
    let ((second_started, first), second) = halves;
    assert!(owner.is_some(), "the stretch did not run on a worker");
    assert!(second_started, "the second half never started");
    assert_ne!(first, second, "both halves ran on one worker");
}

#[test]
fn stretches_return_their_result_whatever_the_thread_count() {
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        let sum = within_deadline(move || {
            pool.install(|| {
                on_pool_worker(|| {
                    (1..=1000u64)
                        .map(|i| rayon::join(|| i, || i).0)
                        .sum::<u64>()
                })
            })
        });
        assert_eq!(sum, 500_500, "{threads} threads");
    }
}

#[test]
fn a_panic_in_a_stretch_reaches_the_caller_and_frees_the_pool() {
    let (panicked, after) = within_deadline(|| {
        let pool = two_threads();
        let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| on_pool_worker(|| panic!("a step failed")))
        }))
        .is_err();
        // The keepers let go: the pool runs the next stretch and a join.
        let after = pool.install(|| on_pool_worker(|| rayon::join(|| 20, || 22)));
        (panicked, after.0 + after.1)
    });
    assert!(panicked, "the panic did not reach the caller");
    assert_eq!(after, 42);
}

#[test]
fn nested_and_simultaneous_stretches_end() {
    let results = within_deadline(|| {
        let pool = std::sync::Arc::new(two_threads());
        let nested = pool.install(|| on_pool_worker(|| on_pool_worker(|| rayon::join(|| 1, || 2))));
        // Two callers outside the pool, each with a stretch of joins.
        let callers: Vec<_> = (0..2u64)
            .map(|k| {
                let pool = pool.clone();
                std::thread::spawn(move || {
                    pool.install(|| {
                        on_pool_worker(|| {
                            (0..2000u64)
                                .map(|i| rayon::join(|| i + k, || 1).0)
                                .sum::<u64>()
                        })
                    })
                })
            })
            .collect();
        let callers: Vec<u64> = callers
            .into_iter()
            .map(|h| h.join().expect("a caller panicked"))
            .collect();
        (nested, callers)
    });
    assert_eq!(results.0, (1, 2));
    assert_eq!(results.1, vec![1_999_000, 2_001_000]);
}
