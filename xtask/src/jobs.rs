//! Independent runs side by side, each on its own rayon pool: on one-thread
//! pools the wall time of each is a single-thread time measured beside the
//! others.

use std::sync::Mutex;

use anyhow::Result;

/// Run `work(0) … work(count − 1)` on `jobs` workers, each with its own
/// one-thread rayon pool, taking the indices in order from a shared queue
/// (so put the longest first). Returns the results in index order.
pub fn on_single_threads<T: Send>(
    jobs: usize,
    count: usize,
    work: impl Fn(usize) -> T + Sync,
) -> Result<Vec<T>> {
    on_pools(jobs, 1, count, work)
}

/// As [`on_single_threads`], each worker's pool with `threads_each`
/// threads. A run's numbers do not depend on its thread count, so this
/// changes the wall times alone.
pub fn on_pools<T: Send>(
    jobs: usize,
    threads_each: usize,
    count: usize,
    work: impl Fn(usize) -> T + Sync,
) -> Result<Vec<T>> {
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..count).map(|_| None).collect());
    std::thread::scope(|scope| -> Result<()> {
        let handles: Vec<_> = (0..jobs.clamp(1, count.max(1)))
            .map(|_| {
                scope.spawn(|| -> Result<()> {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads_each.max(1))
                        .build()?;
                    loop {
                        let k = {
                            let mut n = next.lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
                            *n += 1;
                            *n - 1
                        };
                        if k >= count {
                            return Ok(());
                        }
                        let result = pool.install(|| work(k));
                        results.lock().map_err(|_| anyhow::anyhow!("poisoned"))?[k] = Some(result);
                    }
                })
            })
            .collect();
        for h in handles {
            h.join()
                .map_err(|_| anyhow::anyhow!("a worker panicked"))??;
        }
        Ok(())
    })?;
    results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("poisoned"))?
        .into_iter()
        .map(|r| r.ok_or_else(|| anyhow::anyhow!("a job did not run")))
        .collect()
}
