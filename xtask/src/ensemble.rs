//! `cargo xtask ensemble <scene>`: one scene over several particle draws
//! (seeds), run side by side on one thread each, and the mean and spread
//! of H, R_2D, R_3D and τ₀ₐ over time, against optional reference runs
//! (their mean, when there are several).
//!
//! A dome's avalanches are chaotic: one run's H and R_2D carry the noise of
//! its draw (several per cent with coarse disks), and a seed mean is what
//! can be compared with a reference or with the paper.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use dome_sim::metrics::DAY;
use dome_sim::{output, Record, Scene, Simulation};
use serde::Serialize;

use crate::figures::{self, Series, Style};

/// Arguments of `cargo xtask ensemble`.
#[derive(clap::Args)]
pub struct Args {
    /// A built-in scene's name or a scene file (TOML).
    scene: String,
    /// Seeds of the particle draws (comma-separated); default the scene's
    /// seed and the two after it.
    #[arg(long, value_delimiter = ',')]
    seeds: Vec<u64>,
    /// Runs at once; default all the seeds at once. Each run gets the
    /// cores' share, `cores / jobs` threads, at least one: all seeds at
    /// once on one thread each, or `--jobs 1` for one seed after another
    /// on all the cores. All at once is the fastest: `shv_0.6_coarse`'s
    /// three seeds on two cores took 513 s all at once against 663 s two
    /// at a time, and, at its fastest safe setting, 621 s against 1,157 s
    /// one after another on both cores (likely because a run's split
    /// passes hand work between the cores at every step, and a run on a
    /// core of its own does not; not profiled). The seeds' wall times are then those of runs
    /// sharing a core.
    #[arg(long)]
    jobs: Option<usize>,
    /// Change a setting of the scene, by its path in the TOML form
    /// (repeatable), as `cargo xtask run --set`.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    settings: Vec<String>,
    /// Eruption times (s) of the summary table (comma-separated); default a
    /// quarter, half and the whole of the duration.
    #[arg(long, value_delimiter = ',')]
    at: Vec<f64>,
    /// Runs' output directories (`scene.toml` and `time_series.csv`, as
    /// `cargo xtask run` writes them) to compare the seed mean with, e.g.
    /// `docs/reference/shv_0.6_s1e3` for the paper-resolution run
    /// (repeatable or comma-separated). With two or more, the seed mean is
    /// held against the references' mean at each time over those that
    /// reached it, and the difference's standard error counts both means'
    /// (a reference run is one draw too: two seeds of the reference's
    /// settings differ by up to 11 % in H).
    #[arg(long, value_delimiter = ',')]
    reference: Vec<PathBuf>,
    /// Read a seed's run from its directory in the output directory instead
    /// of running it, when that directory's `scene.toml` is the seed's scene
    /// and its `time_series.csv` reaches the duration: an ensemble that was
    /// stopped goes on from the seeds that finished, and a run made by
    /// `cargo xtask run` (linked or copied there as `seed_<seed>`) joins it.
    #[arg(long)]
    reuse: bool,
    /// Per cent: the summary counts the single runs within this of the
    /// references' mean in both H and R_2D at every time of the table (the
    /// issue's target holds one run to 5 %).
    #[arg(long, default_value_t = 5.0)]
    tolerance: f64,
    /// Output directory (default `out/ensemble/<scene name and settings>`).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// One seed's run.
struct Member {
    seed: u64,
    /// Wall time of the run; `None` for a run read back (`--reuse`).
    wall_seconds: Option<f64>,
    failure: Option<String>,
    records: Vec<Record>,
}

/// The seed statistics at one output time, a row of `ensemble.csv`.
#[derive(Serialize, Clone, Copy)]
struct Row {
    /// Eruption time (s).
    time: f64,
    /// Seeds that reached this time.
    seeds: usize,
    height_mean: f64,
    height_sd: f64,
    radius_2d_mean: f64,
    radius_2d_sd: f64,
    radius_3d_eq23_mean: f64,
    radius_3d_eq23_sd: f64,
    dome_volume_mean: f64,
    tau0a_mean: f64,
    tau0a_sd: f64,
}

/// Mean and sample standard deviation (0 for one value).
pub(crate) fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// `f` of the records at `time`, linear between the records around it;
/// `None` outside the run (a thousandth of slack at its end, for the last
/// record's step overshoot).
pub(crate) fn value_at(records: &[Record], time: f64, f: fn(&Record) -> f64) -> Option<f64> {
    let last = records.last()?;
    if time > last.time * (1.0 + 1e-3) || time < records[0].time {
        return None;
    }
    let k = records.partition_point(|r| r.time < time);
    let Some(after) = records.get(k) else {
        return Some(f(last));
    };
    if k == 0 || after.time <= time {
        return Some(f(after));
    }
    let before = &records[k - 1];
    let w = (time - before.time) / (after.time - before.time);
    Some(f(before) + w * (f(after) - f(before)))
}

/// The statistics at `time` over the members whose run reached it.
fn row_at(members: &[&Member], time: f64) -> Option<Row> {
    let stats = |f: fn(&Record) -> f64| {
        let values: Vec<f64> = members
            .iter()
            .filter_map(|m| value_at(&m.records, time, f))
            .collect();
        (!values.is_empty()).then(|| (mean_sd(&values), values.len()))
    };
    let ((height_mean, height_sd), seeds) = stats(|r| r.height)?;
    let ((radius_2d_mean, radius_2d_sd), _) = stats(|r| r.radius_2d)?;
    let ((radius_3d_eq23_mean, radius_3d_eq23_sd), _) = stats(|r| r.radius_3d_eq23)?;
    let ((tau0a_mean, tau0a_sd), _) = stats(|r| r.tau0a)?;
    Some(Row {
        time,
        seeds,
        height_mean,
        height_sd,
        radius_2d_mean,
        radius_2d_sd,
        radius_3d_eq23_mean,
        radius_3d_eq23_sd,
        dome_volume_mean: stats(|r| r.dome_volume)?.0 .0,
        tau0a_mean,
        tau0a_sd,
    })
}

/// The records of the finished run of `scene` in `dir`: its `scene.toml`
/// is `scene` and its series reaches the duration. `None` otherwise (no
/// run there, another scene or seed, a run that stopped short).
fn finished_run(scene: &Scene, dir: &Path) -> Result<Option<Vec<Record>>> {
    let (Some(name), parent) = (
        dir.file_name().and_then(|n| n.to_str()),
        dir.parent().unwrap_or(Path::new(".")),
    ) else {
        return Ok(None);
    };
    let Some(run) = figures::load(parent, name)? else {
        return Ok(None);
    };
    let reached = run
        .records
        .last()
        .is_some_and(|r| scene.run.duration <= r.time * (1.0 + 1e-3));
    Ok((reached && run.scene.differences(scene)?.is_empty()).then_some(run.records))
}

/// Seed `seed` of `scene`: read back from `dir` when `reuse` and a
/// finished run of it is there, otherwise run into `dir`.
fn member_or_reused(scene: &Scene, seed: u64, dir: &Path, reuse: bool) -> Result<Member> {
    let mut seeded = scene.clone();
    seeded.particles.seed = seed;
    if reuse {
        if let Some(records) = finished_run(&seeded, dir)
            .with_context(|| format!("--reuse: reading {}", dir.display()))?
        {
            return Ok(Member {
                seed,
                wall_seconds: None,
                failure: None,
                records,
            });
        }
    }
    Ok(member(scene, seed, dir))
}

/// Run one seed to the scene's duration and write its outputs in `dir`.
fn member(scene: &Scene, seed: u64, dir: &Path) -> Member {
    let started = Instant::now();
    let mut scene = scene.clone();
    scene.particles.seed = seed;
    let mut records = Vec::new();
    let mut failure = None;
    match Simulation::new(scene.clone()) {
        Err(e) => failure = Some(format!("refused: {e}")),
        Ok(mut sim) => {
            if let Err(e) = sim.run_until(scene.run.duration, |_, _| true) {
                failure = Some(e.to_string());
            }
            records = sim.records().to_vec();
            // The outputs of a run that stopped are kept too: they show
            // where it went wrong.
            let written = std::fs::create_dir_all(dir)
                .map_err(|e| e.to_string())
                .and_then(|()| scene.to_toml().map_err(|e| e.to_string()))
                .and_then(|text| {
                    std::fs::write(dir.join("scene.toml"), text).map_err(|e| e.to_string())
                })
                .and_then(|()| {
                    output::write_time_series(&dir.join("time_series.csv"), sim.records())
                        .map_err(|e| e.to_string())
                })
                .and_then(|()| {
                    output::write_events(&dir.join("events.csv"), sim.events())
                        .map_err(|e| e.to_string())
                })
                .and_then(|()| {
                    output::write_snapshot(&dir.join("dome.png"), &sim).map_err(|e| e.to_string())
                });
            if let Err(e) = written {
                failure.get_or_insert(format!("writing {}: {e}", dir.display()));
            }
        }
    }
    Member {
        seed,
        wall_seconds: Some(started.elapsed().as_secs_f64()),
        failure,
        records,
    }
}

/// Run the seeds, then write `ensemble.csv`, `ensemble.md` and the charts.
pub fn run(args: &Args) -> Result<()> {
    let (scene, dir_name) = crate::run::load_scene(&args.scene, &args.settings)?;
    let seeds: Vec<u64> = if args.seeds.is_empty() {
        (0..3)
            .map(|k| scene.particles.seed.wrapping_add(k))
            .collect()
    } else {
        args.seeds.clone()
    };
    let mut distinct = seeds.clone();
    distinct.sort_unstable();
    distinct.dedup();
    anyhow::ensure!(
        distinct.len() == seeds.len(),
        "--seeds {seeds:?}: a seed given twice would run twice into one directory"
    );
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/ensemble").join(&dir_name));
    std::fs::create_dir_all(&out)?;
    let references = args
        .reference
        .iter()
        .map(|dir| figures::load_dir(dir, "--reference"))
        .collect::<Result<Vec<_>>>()?;
    let jobs = args
        .jobs
        .unwrap_or(seeds.len())
        .clamp(1, seeds.len().max(1));
    let cores = rayon::current_num_threads();
    let threads_each = (cores / jobs).max(1);
    say!(
        "{}: {} seeds to {:.2} days, {} at once on {} thread{} each",
        scene.name,
        seeds.len(),
        scene.run.duration / DAY,
        jobs,
        threads_each,
        if threads_each == 1 { "" } else { "s" }
    );
    let started = Instant::now();
    let members = crate::jobs::on_pools(jobs, threads_each, seeds.len(), |k| {
        let dir = out.join(format!("seed_{}", seeds[k]));
        let m = member_or_reused(&scene, seeds[k], &dir, args.reuse)?;
        say!(
            "  seed {:>4}: {}{}",
            m.seed,
            m.wall_seconds
                .map_or("finished run read back".to_string(), |w| format!(
                    "{w:>8.1} s wall"
                )),
            m.failure
                .as_deref()
                .map_or(String::new(), |f| format!(", stopped: {f}"))
        );
        Ok(m)
    })?
    .into_iter()
    .collect::<Result<Vec<Member>>>()?;
    let wall = started.elapsed().as_secs_f64();
    let finished: Vec<&Member> = members.iter().filter(|m| m.failure.is_none()).collect();
    anyhow::ensure!(
        !finished.is_empty(),
        "no seed finished: {:?}",
        members.iter().map(|m| &m.failure).collect::<Vec<_>>()
    );
    // The output times of the shortest finished run, which all reached.
    let times: Vec<f64> = finished
        .iter()
        .min_by_key(|m| m.records.len())
        .map(|m| m.records.iter().map(|r| r.time).collect())
        .unwrap_or_default();
    let rows: Vec<Row> = times.iter().filter_map(|&t| row_at(&finished, t)).collect();
    let mut csv = csv::Writer::from_path(out.join("ensemble.csv"))?;
    for r in &rows {
        csv.serialize(r)?;
    }
    csv.flush()?;
    let duration = scene.run.duration;
    let at = if args.at.is_empty() {
        vec![0.25 * duration, 0.5 * duration, duration]
    } else {
        args.at.clone()
    };
    let mut summary = summary(
        &scene,
        &members,
        wall,
        (jobs, threads_each),
        &at,
        &finished,
        &references,
    );
    if !references.is_empty() {
        let within = runs_within(&finished, &references, &at, args.tolerance / 100.0);
        let seeds: Vec<String> = within.iter().map(|s| s.to_string()).collect();
        let _ = writeln!(
            summary,
            "\nSingle runs within {} % of the reference in H and R_2D at every time above: {} of {}{}.",
            args.tolerance,
            within.len(),
            members.len(),
            if seeds.is_empty() {
                String::new()
            } else {
                format!(
                    " (seed{} {})",
                    if seeds.len() == 1 { "" } else { "s" },
                    seeds.join(", ")
                )
            }
        );
    }
    say_part!("{summary}");
    std::fs::write(out.join("ensemble.md"), &summary)?;
    charts(&out, &scene, &finished, &rows, &references)?;
    say!("wrote {}", out.display());
    Ok(())
}

/// The seeds of the runs within `tolerance` (a fraction) of the
/// references' mean in both H and R_2D at every time of `at` that a
/// reference reached; a run that did not reach such a time is not within.
fn runs_within(
    finished: &[&Member],
    references: &[(String, figures::Run)],
    at: &[f64],
    tolerance: f64,
) -> Vec<u64> {
    let quantities: [fn(&Record) -> f64; 2] = [|r| r.height, |r| r.radius_2d];
    finished
        .iter()
        .filter(|m| {
            at.iter().all(|&t| {
                quantities.iter().all(|&f| {
                    let Some(((reference, _), _)) = reference_stats(references, t, f) else {
                        return true;
                    };
                    value_at(&m.records, t, f)
                        .is_some_and(|v| (v / reference - 1.0).abs() <= tolerance)
                })
            })
        })
        .map(|m| m.seed)
        .collect()
}

/// The references' mean and sample standard deviation of `f` at `time`,
/// over the references that reached it, and their count; `None` if none did.
fn reference_stats(
    references: &[(String, figures::Run)],
    time: f64,
    f: fn(&Record) -> f64,
) -> Option<((f64, f64), usize)> {
    let values: Vec<f64> = references
        .iter()
        .filter_map(|(_, run)| value_at(&run.records, time, f))
        .collect();
    (!values.is_empty()).then(|| (mean_sd(&values), values.len()))
}

/// The seed mean's difference from the reference mean, in per cent of the
/// reference and in standard errors of the difference (both means', each
/// `sd / √n`); no standard error when neither side has two runs.
fn difference(
    (mean, sd, n): (f64, f64, usize),
    (reference, ref_sd, ref_n): (f64, f64, usize),
) -> String {
    let percent = 100.0 * (mean / reference - 1.0);
    let variance = |sd: f64, n: usize| if n < 2 { 0.0 } else { sd * sd / n as f64 };
    let se = (variance(sd, n) + variance(ref_sd, ref_n)).sqrt();
    if se == 0.0 {
        return format!("{percent:+.1} %");
    }
    format!("{percent:+.1} % ({:+.1})", (mean - reference) / se)
}

/// The summary table: at each of `at`, the seed mean ± standard deviation
/// of H and R_2D, and against the references' mean the difference in per
/// cent and in standard errors.
fn summary(
    scene: &Scene,
    members: &[Member],
    wall: f64,
    (jobs, threads_each): (usize, usize),
    at: &[f64],
    finished: &[&Member],
    references: &[(String, figures::Run)],
) -> String {
    let mut s = String::new();
    let walls: Vec<String> = members
        .iter()
        .map(|m| {
            m.wall_seconds
                .map_or("read back".to_string(), |w| format!("{w:.0}"))
        })
        .collect();
    let _ = writeln!(
        s,
        "# Ensemble of {}: {} seeds ({} finished), R = {} m\n\nWall time {wall:.0} s with {jobs} at once (each seed on {threads_each} thread{}: {}).\n",
        scene.name,
        members.len(),
        finished.len(),
        scene.particles.radius,
        if threads_each == 1 { "" } else { "s" },
        walls.join(", ")
    );
    for m in members.iter().filter(|m| m.failure.is_some()) {
        let _ = writeln!(
            s,
            "Seed {} stopped: {}\n",
            m.seed,
            m.failure.as_deref().unwrap_or("")
        );
    }
    if references.len() > 1 {
        let _ = writeln!(
            s,
            "The reference is the mean of the runs that reached each time:\n"
        );
        for (name, run) in references {
            let _ = writeln!(
                s,
                "- {name}: seed {}, to {:.2} days",
                run.scene.particles.seed,
                run.records.last().map_or(0.0, |r| r.time / DAY)
            );
        }
        let _ = writeln!(s);
    }
    let reference_name = match references {
        [] => None,
        [(name, _)] => Some(name.clone()),
        _ => Some("reference".to_string()),
    };
    match &reference_name {
        Some(name) => {
            let _ = writeln!(
                s,
                "| t (d) | H (m), mean ± sd | {name} H (m) | difference (%, in s.e.) | R_2D (m), mean ± sd | {name} R_2D (m) | difference (%, in s.e.) |\n|---|---|---|---|---|---|---|"
            );
        }
        None => {
            let _ = writeln!(
                s,
                "| t (d) | H (m), mean ± sd | R_2D (m), mean ± sd | τ₀ₐ (MPa), mean ± sd |\n|---|---|---|---|"
            );
        }
    }
    for &t in at {
        let Some(row) = row_at(finished, t) else {
            let _ = writeln!(s, "| {:.3} | not reached |", t / DAY);
            continue;
        };
        if reference_name.is_none() {
            let _ = writeln!(
                s,
                "| {:.3} | {:.1} ± {:.1} | {:.1} ± {:.1} | {:.3} ± {:.3} |",
                t / DAY,
                row.height_mean,
                row.height_sd,
                row.radius_2d_mean,
                row.radius_2d_sd,
                row.tau0a_mean / 1e6,
                row.tau0a_sd / 1e6
            );
            continue;
        }
        let (Some(((height, height_sd), n)), Some(((radius, radius_sd), _))) = (
            reference_stats(references, t, |r| r.height),
            reference_stats(references, t, |r| r.radius_2d),
        ) else {
            let _ = writeln!(s, "| {:.3} | the reference did not reach it |", t / DAY);
            continue;
        };
        let shown = |mean: f64, sd: f64| {
            if n < 2 {
                format!("{mean:.1}")
            } else {
                format!("{mean:.1} ± {sd:.1} ({n})")
            }
        };
        let _ = writeln!(
            s,
            "| {:.3} | {:.1} ± {:.1} | {} | {} | {:.1} ± {:.1} | {} | {} |",
            t / DAY,
            row.height_mean,
            row.height_sd,
            shown(height, height_sd),
            difference(
                (row.height_mean, row.height_sd, row.seeds),
                (height, height_sd, n)
            ),
            row.radius_2d_mean,
            row.radius_2d_sd,
            shown(radius, radius_sd),
            difference(
                (row.radius_2d_mean, row.radius_2d_sd, row.seeds),
                (radius, radius_sd, n)
            ),
        );
    }
    s
}

/// `ensemble_height` and `ensemble_radius` (SVG, PNG): each seed, the seed
/// mean, and each reference run given.
fn charts(
    out: &Path,
    scene: &Scene,
    finished: &[&Member],
    rows: &[Row],
    references: &[(String, figures::Run)],
) -> Result<()> {
    let days = |points: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        points
            .into_iter()
            .filter(|p| p.0 > 0.0 && p.1.is_finite())
            .map(|(t, y)| (t / DAY, y))
            .collect()
    };
    for (stem, quantity, of_record, of_row) in [
        (
            "ensemble_height",
            "H (m)",
            (|r: &Record| r.height) as fn(&Record) -> f64,
            (|r: &Row| r.height_mean) as fn(&Row) -> f64,
        ),
        (
            "ensemble_radius",
            "R_2D (m)",
            |r: &Record| r.radius_2d,
            |r: &Row| r.radius_2d_mean,
        ),
    ] {
        let mut series: Vec<Series> = finished
            .iter()
            .enumerate()
            .map(|(k, m)| Series {
                label: format!("seed {}", m.seed),
                points: days(m.records.iter().map(|r| (r.time, of_record(r))).collect()),
                style: Style::Analytic(k),
            })
            .collect();
        series.push(Series {
            label: format!("mean of {} seeds", finished.len()),
            points: days(rows.iter().map(|r| (r.time, of_row(r))).collect()),
            style: Style::Mean,
        });
        for (k, (name, run)) in references.iter().enumerate() {
            series.push(Series {
                label: format!("{name} (R = {} m)", run.scene.particles.radius),
                points: days(
                    run.records
                        .iter()
                        .filter(|r| r.time <= scene.run.duration * (1.0 + 1e-3))
                        .map(|r| (r.time, of_record(r)))
                        .collect(),
                ),
                // Colours no seed has.
                style: Style::Model(finished.len() + k),
            });
        }
        figures::draw(
            out,
            stem,
            &format!(
                "{}: {} seeds, R = {} m",
                scene.name,
                finished.len(),
                scene.particles.radius
            ),
            ("eruption time (days)", quantity),
            &series,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(time: f64, height: f64) -> Record {
        Record {
            time,
            height,
            ..Default::default()
        }
    }

    #[test]
    fn values_between_records_are_interpolated_and_none_outside_the_run() {
        let records = [record(0.0, 0.0), record(10.0, 5.0), record(20.0, 9.0)];
        assert_eq!(value_at(&records, 5.0, |r| r.height), Some(2.5));
        assert_eq!(value_at(&records, 15.0, |r| r.height), Some(7.0));
        assert_eq!(value_at(&records, 10.0, |r| r.height), Some(5.0));
        // The last record may stop a step short of the nominal time.
        assert_eq!(value_at(&records, 20.01, |r| r.height), Some(9.0));
        assert_eq!(value_at(&records, 21.0, |r| r.height), None);
        assert_eq!(value_at(&[], 1.0, |r| r.height), None);
    }

    #[test]
    fn mean_and_sample_deviation() {
        let (mean, sd) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(mean, 5.0);
        assert!((sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_sd(&[3.0]), (3.0, 0.0));
    }

    #[test]
    fn the_difference_counts_both_means_standard_errors() {
        // Four seeds at 105 ± 2 against one reference run: s.e. 1.
        assert_eq!(
            difference((105.0, 2.0, 4), (100.0, 0.0, 1)),
            "+5.0 % (+5.0)"
        );
        // Against two reference runs at 100 ± 4: s.e. √(1 + 8) = 3.
        assert_eq!(
            difference((105.0, 2.0, 4), (100.0, 4.0, 2)),
            "+5.0 % (+1.7)"
        );
        // One run against one run has no standard error.
        assert_eq!(difference((95.0, 0.0, 1), (100.0, 0.0, 1)), "-5.0 %");
    }

    #[test]
    fn the_reference_mean_is_over_the_runs_that_reached_the_time() {
        let run = |records: Vec<Record>| figures::Run {
            scene: Scene::builtin("quick").unwrap(),
            records,
        };
        let references = [
            (
                "long".to_string(),
                run(vec![record(0.0, 0.0), record(20.0, 20.0)]),
            ),
            (
                "short".to_string(),
                run(vec![record(0.0, 0.0), record(10.0, 6.0)]),
            ),
        ];
        let ((mean, sd), n) = reference_stats(&references, 10.0, |r| r.height).unwrap();
        assert_eq!(n, 2);
        assert_eq!(mean, 8.0);
        assert!((sd - 8.0f64.sqrt()).abs() < 1e-12);
        assert_eq!(
            reference_stats(&references, 20.0, |r| r.height),
            Some(((20.0, 0.0), 1))
        );
        assert_eq!(reference_stats(&references, 30.0, |r| r.height), None);
    }

    #[test]
    fn a_run_is_within_only_if_both_quantities_are_at_every_time() {
        let member = |seed: u64, points: &[(f64, f64, f64)]| Member {
            seed,
            wall_seconds: None,
            failure: None,
            records: points
                .iter()
                .map(|&(time, height, radius_2d)| Record {
                    time,
                    height,
                    radius_2d,
                    ..Default::default()
                })
                .collect(),
        };
        let reference = member(0, &[(0.0, 100.0, 200.0), (10.0, 100.0, 200.0)]);
        let references = [(
            "reference".to_string(),
            figures::Run {
                scene: Scene::builtin("quick").unwrap(),
                records: reference.records.clone(),
            },
        )];
        let close = member(1, &[(0.0, 104.0, 191.0), (10.0, 96.0, 209.0)]);
        let wide_late = member(2, &[(0.0, 100.0, 200.0), (10.0, 100.0, 211.0)]);
        let short = member(3, &[(0.0, 100.0, 200.0), (5.0, 100.0, 200.0)]);
        let members = [&close, &wide_late, &short];
        assert_eq!(runs_within(&members, &references, &[0.0, 10.0], 0.05), [1]);
        // Times the reference did not reach do not count.
        assert_eq!(
            runs_within(&members, &references, &[0.0, 30.0], 0.05),
            [1, 2, 3]
        );
        assert_eq!(
            runs_within(&members, &references, &[0.0, 10.0], 0.06),
            [1, 2]
        );
    }

    /// `--reuse` reads a finished run of the seed's own scene back and
    /// runs the seed when the directory holds another scene, another
    /// seed, or a run that stopped short.
    #[test]
    fn reuse_reads_back_only_a_finished_run_of_the_same_scene() {
        let mut scene = Scene::builtin("quick").unwrap();
        scene.run.duration = 120.0;
        let dir = std::env::temp_dir().join(format!("dome-reuse-{}", std::process::id()));
        let seed_dir = dir.join("seed_7");
        let ran = member_or_reused(&scene, 7, &seed_dir, true).unwrap();
        assert!(ran.wall_seconds.is_some() && ran.failure.is_none());
        let read = member_or_reused(&scene, 7, &seed_dir, true).unwrap();
        assert_eq!(read.wall_seconds, None);
        // The CSV keeps the records to the digit.
        assert_eq!(format!("{:?}", read.records), format!("{:?}", ran.records));
        // Without --reuse, or for another seed, the seed is run.
        assert!(member_or_reused(&scene, 7, &seed_dir, false)
            .unwrap()
            .wall_seconds
            .is_some());
        let mut seeded = scene.clone();
        seeded.particles.seed = 8;
        assert_eq!(finished_run(&seeded, &seed_dir).unwrap(), None);
        // A longer duration than the run reached, or another setting.
        let mut longer = scene.clone();
        longer.particles.seed = 7;
        longer.run.duration = 240.0;
        assert_eq!(finished_run(&longer, &seed_dir).unwrap(), None);
        let mut other = scene.clone();
        other.particles.seed = 7;
        other.set("run.mass_scaling", "30").unwrap();
        assert_eq!(finished_run(&other, &seed_dir).unwrap(), None);
        assert_eq!(finished_run(&scene, &dir.join("seed_9")).unwrap(), None);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Members run side by side give the numbers of the same seed run
    /// alone, in seed order whatever order they finish in, and so do
    /// members run one after another on two threads each.
    #[test]
    fn members_match_lone_runs_of_their_seeds() {
        let mut scene = Scene::builtin("quick").unwrap();
        scene.run.duration = 240.0;
        let dir = std::env::temp_dir().join(format!("dome-ensemble-{}", std::process::id()));
        let seeds = [7u64, 8];
        let members = crate::jobs::on_single_threads(2, seeds.len(), |k| {
            member(&scene, seeds[k], &dir.join(format!("seed_{}", seeds[k])))
        })
        .unwrap();
        let in_turn = crate::jobs::on_pools(1, 2, seeds.len(), |k| {
            member(&scene, seeds[k], &dir.join(format!("turn_{}", seeds[k])))
        })
        .unwrap();
        for (m, t) in members.iter().zip(&in_turn) {
            assert_eq!(m.seed, t.seed);
            assert_eq!(format!("{:?}", m.records), format!("{:?}", t.records));
        }
        for (m, &seed) in members.iter().zip(&seeds) {
            assert_eq!(m.seed, seed);
            assert!(m.failure.is_none(), "{:?}", m.failure);
            let mut alone = scene.clone();
            alone.particles.seed = seed;
            let mut sim = Simulation::new(alone).unwrap();
            sim.run_until(240.0, |_, _| true).unwrap();
            // Debug text: τ₀ₐ is NaN before the dome has a radius.
            assert_eq!(
                format!("{:?}", m.records),
                format!("{:?}", sim.records()),
                "seed {seed}"
            );
            assert!(dir.join(format!("seed_{seed}/time_series.csv")).exists());
            // The seed's events (the guard's warnings, strength and scaling
            // changes) beside its series, one row each under the header.
            let events =
                std::fs::read_to_string(dir.join(format!("seed_{seed}/events.csv"))).unwrap();
            assert_eq!(
                events.lines().count(),
                1 + sim.events().len(),
                "seed {seed}"
            );
        }
        // Two draws, two domes.
        assert_ne!(
            format!("{:?}", members[0].records),
            format!("{:?}", members[1].records)
        );
        let row = row_at(&members.iter().collect::<Vec<_>>(), 240.0).unwrap();
        assert_eq!(row.seeds, 2);
        let heights: Vec<f64> = members
            .iter()
            .map(|m| value_at(&m.records, 240.0, |r| r.height).unwrap())
            .collect();
        assert!((row.height_mean - 0.5 * (heights[0] + heights[1])).abs() < 1e-9);
        std::fs::remove_dir_all(&dir).ok();
    }
}
