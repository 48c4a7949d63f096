//! Criterion benchmarks: one time step of a 10,000- and a 50,000-particle pile.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dome_contact::bench::{column_collapse_engine_tiled, ColumnDisk};

fn column() -> Option<Vec<ColumnDisk>> {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/bench/column_settled_10000.csv");
    let text = std::fs::read_to_string(&path).ok()?;
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().ok())
                .collect::<Option<_>>()?;
            (v.len() == 4).then(|| ColumnDisk {
                id: v[0] as u64,
                x: v[1],
                y: v[2],
                r: v[3],
            })
        })
        .collect()
}

fn step(c: &mut Criterion) {
    let Some(disks) = column() else {
        eprintln!("shared/bench/column_settled_10000.csv not found beside the workspace: skipping");
        return;
    };
    let mut group = c.benchmark_group("step");
    group.sample_size(20);
    for copies in [1usize, 5] {
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let mut engine =
                column_collapse_engine_tiled(&disks, 0.5, copies).expect("benchmark scene");
            pool.install(|| engine.resolve_time_step().expect("time step"));
            let n = engine.particles().len();
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(
                BenchmarkId::new(format!("pile_{n}"), format!("{threads}_threads")),
                &threads,
                |b, _| b.iter(|| pool.install(|| engine.step().expect("stable step"))),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
