//! Running a stretch of steps on a worker of the rayon pool, with the
//! other workers kept awake.
//!
//! Each step hands its passes to the pool when there is more than one part
//! ([`crate::Engine`] splits a pass once it has a thousand pairs or so).
//! Called from a thread outside the pool, every such hand-over queues the
//! work on the pool and puts the caller to sleep until it is done, and
//! waking it costs microseconds each time. Called from a worker, the caller
//! works on one part itself while another worker takes the next.
//!
//! A rayon worker that finds no work for a few dozen rounds goes to sleep,
//! and the next pass must wake it through the kernel. Between two passes a
//! step does serial work (the force hooks, the checks) that takes longer
//! than those rounds on small domes, so without help the other workers
//! sleep and wake every step. For the stretch, each other worker runs a
//! keeper instead: a loop that takes the pool's pending work as it appears
//! and spins between, so the passes are taken up without a wake-up.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A keeper gives up its worker after this long without finding work: a
/// worker the passes do not need (more threads than parts) stops burning
/// its core. Steps take well under a millisecond, but a stretch has longer
/// serial spans now and then: with 2 ms, the keeper of the 900-disk SHV
/// dome gave up once in its 10,800 s stretch, and the run spent 2.2 s of
/// its 11 s of processor time in the kernel again (0.7 s with keepers).
const KEEPER_IDLE_LIMIT: Duration = Duration::from_millis(50);

/// Run `work` on a worker of the current rayon pool: here if this thread
/// is one already, else on a worker of the global pool, this thread
/// waiting for it once. Also on a pool of one thread: a parallel iterator
/// called from outside the pool hands its work to the worker and sleeps
/// until it is done, and a neighbour-list build has several, so a
/// one-thread SHV run beside others on a shared machine spent three
/// quarters of its wall time waiting in them (8 context switches a build).
/// While it runs, the pool's other workers spin for its passes instead of
/// sleeping between them (each for at most 50 ms without work).
///
/// [`crate::Engine::run`] and `dome_sim::Simulation::run_until` run their
/// steps this way; use it around a loop of [`crate::Engine::step`] calls.
/// Where the steps run never changes their results.
///
/// ```
/// let on_a_worker = dome_contact::on_pool_worker(|| rayon::current_thread_index().is_some());
/// assert!(on_a_worker);
/// ```
pub fn on_pool_worker<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        with_keepers(work)
    } else {
        rayon::scope(|_| with_keepers(work))
    }
}

thread_local! {
    /// This worker runs a stretch with keepers already.
    static KEPT: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// `work` on this worker, with a keeper spawned for each other worker.
fn with_keepers<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    if KEPT.get() {
        return work();
    }
    let owner = rayon::current_thread_index();
    let done = AtomicBool::new(false);
    rayon::scope(|scope| {
        for _ in 1..rayon::current_num_threads() {
            scope.spawn(|_| keep(owner, &done));
        }
        // Released on the way out, a panic included: the scope waits for
        // its keepers before it returns or unwinds.
        let _stretch = Stretch { done: &done };
        KEPT.set(true);
        work()
    })
}

/// Ends a stretch when dropped: the keepers stop, this worker may keep again.
struct Stretch<'a> {
    done: &'a AtomicBool,
}

impl Drop for Stretch<'_> {
    fn drop(&mut self) {
        KEPT.set(false);
        self.done.store(true, Ordering::Release);
    }
}

/// Take the pool's pending work until `done`, spinning between; not on the
/// owner's own worker (which would wait for itself).
fn keep(owner: Option<usize>, done: &AtomicBool) {
    if rayon::current_thread_index() == owner {
        return;
    }
    let mut idle_since = Instant::now();
    let mut idle_rounds = 0u32;
    while !done.load(Ordering::Acquire) {
        if rayon::yield_now() == Some(rayon::Yield::Executed) {
            idle_rounds = 0;
            continue;
        }
        std::hint::spin_loop();
        idle_rounds += 1;
        // The clock only now and then: reading it costs more than a round.
        if idle_rounds == 1 {
            idle_since = Instant::now();
        } else if idle_rounds.is_multiple_of(256) && idle_since.elapsed() > KEEPER_IDLE_LIMIT {
            return;
        }
    }
}
