//! Running a stretch of steps on a worker of the rayon pool.
//!
//! Each step hands its passes to the pool when there is more than one part
//! ([`crate::Engine`] splits a pass once it has a few thousand pairs). Called
//! from a thread outside the pool, every such hand-over queues the work on
//! the pool and puts the caller to sleep until it is done, and waking it
//! costs microseconds each time. Called from a worker, the caller works on
//! one part itself while another worker takes the next, and nobody sleeps.
//! On the 4,739-disk SHV dome at 8.5 days, on two threads, that made a
//! stretch of steps 1.23 × faster (docs/speed-accuracy.md).

/// Run `work` on a worker of the current rayon pool: here if this thread
/// is one already, or if the pool has one thread (nothing to hand over);
/// else on a worker of the global pool, this thread waiting for it once.
///
/// [`crate::Engine::run`] and `dome_sim::Simulation::run_until` run their
/// steps this way; use it around a loop of [`crate::Engine::step`] calls.
/// Where the steps run never changes their results.
///
/// ```
/// let on_a_worker = dome_contact::on_pool_worker(|| rayon::current_thread_index().is_some());
/// assert!(on_a_worker || rayon::current_num_threads() == 1);
/// ```
pub fn on_pool_worker<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() || rayon::current_num_threads() == 1 {
        work()
    } else {
        rayon::scope(|_| work())
    }
}
