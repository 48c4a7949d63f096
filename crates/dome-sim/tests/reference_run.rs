//! The long SHV reference run is kept in `docs/reference/shv_0.6_s1e3/` as
//! its last checkpoint and the time series written beside it, so that it
//! outlives a working session and the next one resumes it (and its second
//! seed, to 12 days, in `docs/reference/shv_0.6_s1e3_seed8/`). This checks
//! that this build still reads the checkpoints and that the files belong
//! together; a change of the checkpoint format fails here, which is the
//! moment to carry the runs over, or to read the old format as well (they
//! are of format 5, which format 6 reads: `Simulation::resume`).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use dome_sim::{Record, Simulation};

fn reference_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/reference")
        .join(name)
}

#[test]
fn the_kept_reference_resumes_and_matches_its_time_series() {
    resumes_and_matches("shv_0.6_s1e3", 7);
}

#[test]
fn the_kept_second_seed_resumes_and_matches_its_time_series() {
    resumes_and_matches("shv_0.6_s1e3_seed8", 8);
}

/// The run kept in `docs/reference/<name>/`, of particle seed `seed`.
fn resumes_and_matches(name: &str, seed: u64) {
    let dir = reference_dir(name);
    let mut sim = Simulation::load_checkpoint(&dir.join("checkpoint.bin")).unwrap();
    let scene = sim.scene();
    assert_eq!(scene.name, "shv_0.6");
    assert_eq!(scene.run.mass_scaling, 1000.0);
    assert_eq!(scene.particles.radius, 1.5);
    assert_eq!(scene.particles.seed, seed);
    let series: Vec<Record> = csv::Reader::from_path(dir.join("time_series.csv"))
        .unwrap()
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(series.len() > 1, "the series has {} rows", series.len());
    // Debug text, so that a NaN (τ₀ₐ before the dome has a radius) equals itself.
    assert_eq!(
        format!("{:?}", sim.records()),
        format!("{series:?}"),
        "the checkpoint's records are not the committed time series"
    );
    let last = series.last().unwrap().time;
    assert!(sim.time() >= last && sim.time() < last + scene.run.output_interval);
    // And it steps on.
    let steps = sim.engine().steps();
    sim.step().unwrap();
    assert_eq!(sim.engine().steps(), steps + 1);
}
