//! A stretch on a one-thread pool runs on its worker, so that the parallel
//! iterators inside (the neighbour-list build has several) run where they
//! are called instead of each handing its work over and sleeping. Its own
//! test binary: it sets the global pool to one thread.

#![allow(clippy::unwrap_used)]

use dome_contact::on_pool_worker;
use rayon::prelude::*;

#[test]
fn a_stretch_on_one_thread_runs_its_parallel_iterators_where_it_runs() {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .unwrap();
    assert_eq!(
        rayon::current_thread_index(),
        None,
        "the test thread is outside the pool"
    );
    let (stretch, inner) = on_pool_worker(|| {
        let here = std::thread::current().id();
        let inner: Vec<_> = (0..64)
            .into_par_iter()
            .map(|_| std::thread::current().id())
            .collect();
        (here, inner)
    });
    assert_ne!(
        stretch,
        std::thread::current().id(),
        "the stretch ran on the caller's thread"
    );
    assert!(
        inner.iter().all(|&t| t == stretch),
        "a parallel iterator left the stretch's thread"
    );
}
