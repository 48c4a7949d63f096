//! `cargo xtask validate`: run the paper's experiments (as long as they
//! take; finished runs are kept, interrupted ones resume from their
//! checkpoint), draw the figures, and write `docs/results.md`: the
//! project's numbers beside the paper's.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dome_sim::metrics::{blake_height, blake_radius, fit_power_law, BlakeCoefficients, DAY, G};
use dome_sim::{Record, Scene};

use crate::figures::{self, Run};
use crate::run;

/// Arguments of `cargo xtask validate`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory of the runs, one sub-directory per scene.
    #[arg(long, default_value = "out")]
    runs: PathBuf,
    /// Only these scenes (comma-separated); default every experiment.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Do not run anything: tabulate and draw what the runs directory holds.
    #[arg(long)]
    report_only: bool,
    /// Simulated seconds between checkpoints (and time-series writes).
    #[arg(long, default_value_t = 21_600.0)]
    checkpoint_every: f64,
    /// The report.
    #[arg(long, default_value = "docs/results.md")]
    report: PathBuf,
    /// Where the figures go.
    #[arg(long, default_value = "docs/figures/paper")]
    figures: PathBuf,
}

/// The experiments of MODEL.md §9, in the paper's order: the built-in
/// scenes but the quick one.
fn experiments() -> impl Iterator<Item = &'static str> {
    Scene::BUILTIN.iter().copied().filter(|n| *n != "quick")
}

/// The paper's experiment a scene reproduces: a coarse-disk variant
/// (`shv_0.6_coarse`, `shv_0.6_fast` at its fastest safe setting,
/// `shv_0.6_adaptive`, `shv_0.6_soft`, `shv_0.6_spin` or `shv_0.6_local_mass`) is held against the same
/// references as its scene, and so is `fig10_tau0.6_local_mass`.
fn experiment_of(name: &str) -> &str {
    name.strip_suffix("_coarse")
        .or_else(|| name.strip_suffix("_fast"))
        .or_else(|| name.strip_suffix("_adaptive"))
        .or_else(|| name.strip_suffix("_soft"))
        .or_else(|| name.strip_suffix("_spin"))
        .or_else(|| name.strip_suffix("_local_mass"))
        .unwrap_or(name)
}

/// Run what is not finished, then report.
pub fn run(args: &Args) -> Result<()> {
    let names: Vec<String> = if args.only.is_empty() {
        experiments().map(str::to_string).collect()
    } else {
        args.only.clone()
    };
    if !args.report_only {
        for name in &names {
            let scene = Scene::builtin(name)?;
            let dir = args.runs.join(name);
            let finished = figures::load(&args.runs, name)?
                .and_then(|r| r.records.last().copied())
                .is_some_and(|r| r.time >= scene.run.duration);
            if finished {
                say!("{name}: finished run in {}, kept", dir.display());
                continue;
            }
            let checkpoint = dir.join("checkpoint.bin");
            let resume = checkpoint.exists().then_some(checkpoint);
            say!(
                "{name}: {} to {:.2} days",
                if resume.is_some() {
                    "resuming"
                } else {
                    "running"
                },
                scene.run.duration / DAY
            );
            let resuming = resume.is_some();
            run::run(&run::Args {
                scene: name.clone(),
                out: Some(dir.clone()),
                checkpoint_every: args.checkpoint_every,
                resume,
                settings: Vec::new(),
            })
            .with_context(|| {
                if resuming {
                    format!(
                        "{name}: resuming {}; if the built-in scene has changed since that \
                         checkpoint, remove the directory to run the scene again",
                        dir.display()
                    )
                } else {
                    format!("{name}: running into {}", dir.display())
                }
            })?;
        }
    }
    figures::run(&figures::Args {
        runs: args.runs.clone(),
        out: args.figures.clone(),
    })?;
    let text = report(&args.runs, &args.figures)?;
    if let Some(dir) = args.report.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&args.report, text)?;
    say!("wrote {}", args.report.display());
    Ok(())
}

/// The record nearest to `time` (s).
fn at(records: &[Record], time: f64) -> Option<&Record> {
    records
        .iter()
        .min_by(|a, b| (a.time - time).abs().total_cmp(&(b.time - time).abs()))
}

fn percent(model: f64, reference: f64) -> String {
    format!("{:+.0} %", 100.0 * (model / reference - 1.0))
}

/// Eq. 20 at `t` for constant flux `s`.
fn eq20(tau0: f64, s: f64, alpha: f64, t: f64) -> f64 {
    blake_height(tau0, 2500.0, G, s, alpha, t, BlakeCoefficients::PAPER).unwrap_or(f64::NAN)
}

fn eq21(tau0: f64, s: f64, alpha: f64, t: f64) -> f64 {
    blake_radius(tau0, 2500.0, G, s, alpha, t, BlakeCoefficients::PAPER).unwrap_or(f64::NAN)
}

/// One table row.
fn row(out: &mut String, quantity: &str, project: String, paper: String, difference: String) {
    let _ = writeln!(out, "| {quantity} | {project} | {paper} | {difference} |");
}

fn table_head(out: &mut String, name: &str, run: &Run, picture: bool) {
    let last = run.records.last();
    // A run still in progress has no picture yet.
    let picture = if picture {
        format!("![{name} at the end of its run](figures/paper/{name}_dome.png)\n\n")
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "\n### {name}\n\n{picture}Run to {:.2} days ({} steps; core {}, talus {}, bonds {} at the end).\n",
        last.map_or(0.0, |r| r.time / DAY),
        last.map_or(0, |r| r.step),
        last.map_or(0, |r| r.core),
        last.map_or(0, |r| r.talus),
        last.map_or(0, |r| r.bonds),
    );
    out.push_str("| quantity | this project | paper | difference |\n|---|---|---|---|\n");
}

/// Height against Eq. 20 at the end and at half time, for a constant flux.
fn height_rows(out: &mut String, run: &Run, tau0: f64, paper: &str) {
    let s = run.scene.feeding.rate(0.0);
    let Some(last) = run.records.last() else {
        return;
    };
    for t in [0.5 * last.time, last.time] {
        if let Some(r) = at(&run.records, t) {
            let h = eq20(tau0, s, 1.0, r.time);
            row(
                out,
                &format!("H at {:.2} d (m)", r.time / DAY),
                format!("{:.1}", r.height),
                format!(
                    "{h:.1} (Eq. 20, τ₀ = {:.2} MPa, S = {s}); {paper}",
                    tau0 / 1e6
                ),
                percent(r.height, h),
            );
        }
    }
    let r = last;
    row(
        out,
        &format!(
            "τ₀ₐ at {:.2} d (MPa, Eq. 16 with R_3D by Eq. 23)",
            r.time / DAY
        ),
        format!("{:.3}", r.tau0a / 1e6),
        format!("≈ τ_max = {:.2}", tau0 / 1e6),
        percent(r.tau0a, tau0),
    );
    row(
        out,
        "H / R_2D at the end",
        format!("{:.2}", r.height / r.radius_2d),
        "low domes: 0.1–0.2 (Fig. 11, SHV: 91 m over R_2D ≈ 700 m)".into(),
        String::new(),
    );
}

/// The whole report, from the runs that exist.
pub fn report(runs: &Path, figures: &Path) -> Result<String> {
    let mut out = String::new();
    out.push_str(
        "# Results: the paper's experiments, reproduced\n\n\
         Written by `cargo xtask validate` from the runs in `out/` (every number \
         below is read from a run's `time_series.csv`; nothing is typed in). \
         The paper's numbers are those of MODEL.md §9. A difference is \
         (project − paper) / paper. Figures: `docs/figures/paper/`.\n\n\
         Read this with docs/facade.md (\"Why: what the probes found\"): the \
         model does **not** yet reproduce the paper's low domes; its flanks \
         stand at the talus's angle of repose, and the tables say by how \
         much. The built-in scenes run at mass scaling 10⁴, where the \
         quasi-static guard warns; the Fig. 10 ladders (docs/speed-accuracy.md) \
         put the price at +46 % and +59 % in H at 6 h, so part of every excess \
         height below is the device, not the model (`fig10_tau0.6_local_mass` \
         runs Fig. 10 at s = 300 for about twice the time).\n",
    );
    let mut missing = Vec::new();
    // At a glance: each run's last height against its reference.
    let mut glance = String::from(
        "\n## At a glance\n\n| experiment | run to (d) | H (m) | reference H (m) | difference | H / R_2D | core / talus |\n|---|---|---|---|---|---|---|\n",
    );
    for name in experiments() {
        let Some(run) = figures::load(runs, name)? else {
            missing.push(name);
            continue;
        };
        // The run's last picture beside its table.
        let picture = runs.join(name).join("dome.png");
        if picture.exists() {
            std::fs::create_dir_all(figures)?;
            std::fs::copy(&picture, figures.join(format!("{name}_dome.png")))?;
        }
        table_head(&mut out, name, &run, picture.exists());
        if let Some(r) = run.records.last() {
            // The SHV references are 23-day heights: a shorter run has none.
            let shv_short = r.time < 22.5 * DAY;
            let (reference, what) = match experiment_of(name) {
                "shv_0.6" | "shv_0.9" if shv_short => (
                    f64::NAN,
                    "none before 23 d (the references are 23-day heights)",
                ),
                "shv_0.6" => (91.0, "91 observed at 23 d"),
                "shv_0.9" => (107.0, "107 simulated by the paper at 23 d"),
                "fig6_endogenous" | "fig6_pelean" => (f64::NAN, "no height given"),
                _ => (
                    eq20(
                        run.scene.bonds.shear_strength,
                        run.scene.feeding.rate(0.0),
                        1.0,
                        r.time,
                    ),
                    "Eq. 20",
                ),
            };
            // A run past 23 days (shv_0.9 goes to 54) is held against the
            // 23-day references at 23 days.
            let past_23 = experiment_of(name).starts_with("shv_") && r.time > 23.5 * DAY;
            let compared = match at(&run.records, 23.0 * DAY) {
                Some(c) if past_23 => c,
                _ => r,
            };
            let _ = writeln!(
                glance,
                "| {name} | {:.2} | {} | {} | {} | {:.2} | {} / {} |",
                r.time / DAY,
                if past_23 {
                    format!("{:.1} ({:.1} at 23 d)", r.height, compared.height)
                } else {
                    format!("{:.1}", r.height)
                },
                if reference.is_finite() {
                    format!("{reference:.1} ({what})")
                } else {
                    what.to_string()
                },
                if reference.is_finite() {
                    percent(compared.height, reference)
                } else {
                    String::new()
                },
                r.height / r.radius_2d,
                r.core,
                r.talus
            );
        }
        let tau = run.scene.bonds.shear_strength;
        let name = experiment_of(name);
        match name {
            "fig6_endogenous" | "fig6_pelean" => {
                let recs: Vec<&Record> = run.records.iter().filter(|r| r.time > 0.0).collect();
                let late: Vec<f64> = recs
                    .iter()
                    .skip(recs.len() / 2)
                    .map(|r| r.tau0a)
                    .filter(|x| x.is_finite())
                    .collect();
                let mean = late.iter().sum::<f64>() / late.len().max(1) as f64;
                let paper = if name == "fig6_endogenous" {
                    "1.2–1.5 × 10⁵ (low dome)"
                } else {
                    "jumps after the switch to 40 MPa"
                };
                row(
                    &mut out,
                    "mean τ₀ₐ over the second half (Pa)",
                    format!("{mean:.3e}"),
                    paper.into(),
                    if name == "fig6_endogenous" {
                        percent(mean, 1.35e5)
                    } else {
                        String::new()
                    },
                );
                if let Some(r) = recs.last() {
                    row(
                        &mut out,
                        "final H, R_2D (m); H / R_3D",
                        format!(
                            "{:.1}, {:.1}; {:.2}",
                            r.height,
                            r.radius_2d,
                            r.height / r.radius_3d_eq23
                        ),
                        "low dome: low H/R; Pelean: steeper".into(),
                        String::new(),
                    );
                }
            }
            "fig10_tau0.2" => {
                height_rows(&mut out, &run, tau, "the paper's run follows this");
                if let Some(r) = run.records.last() {
                    let h = eq20(0.4e6, run.scene.feeding.rate(0.0), 1.0, r.time);
                    row(
                        &mut out,
                        "H at the end against Eq. 20 for 0.4 MPa (m)",
                        format!("{:.1}", r.height),
                        format!("{h:.1}: the paper's 0.2 MPa run matches it (talus confinement)"),
                        percent(r.height, h),
                    );
                }
            }
            "fig12_radius" => {
                let s = run.scene.feeding.rate(0.0);
                for t in [
                    0.33 * DAY,
                    0.66 * DAY,
                    run.records.last().map_or(0.0, |r| r.time),
                ] {
                    if let Some(r) = at(&run.records, t) {
                        let r21 = eq21(tau, s, 1.0, r.time);
                        row(
                            &mut out,
                            &format!("R_3D (Eq. 23) at {:.2} d (m)", r.time / DAY),
                            format!("{:.1}", r.radius_3d_eq23),
                            format!(
                                "{r21:.1} (Eq. 21); the paper: above Eq. 21 before 0.66 d, on it after"
                            ),
                            percent(r.radius_3d_eq23, r21),
                        );
                    }
                }
            }
            "shv_0.6" | "shv_0.9" => {
                let (fit_s, fit_a) = if name == "shv_0.6" {
                    (0.7118, 1.0277)
                } else {
                    (1.4786, 0.9662)
                };
                let tau0a = if name == "shv_0.6" { 0.6e6 } else { 0.894e6 };
                let reached = run.records.last().map_or(0.0, |r| r.time);
                if reached < 22.5 * DAY {
                    row(
                        &mut out,
                        "H at 23 d (m)",
                        format!("not yet: the run reached {:.1} d", reached / DAY),
                        "91 observed; the paper's 23-day values".into(),
                        String::new(),
                    );
                } else if let Some(r) = at(&run.records, 23.0 * DAY) {
                    let h20 = eq20(tau0a, fit_s, fit_a, r.time);
                    row(
                        &mut out,
                        &format!("H at {:.1} d (m)", r.time / DAY),
                        format!("{:.1}", r.height),
                        "91 observed".into(),
                        percent(r.height, 91.0),
                    );
                    let paper = if name == "shv_0.6" {
                        "98 (paper's Eq. 20; 92.6 with Table 4's S, α)"
                    } else {
                        "107 simulated"
                    };
                    let reference = if name == "shv_0.6" { h20 } else { 107.0 };
                    row(
                        &mut out,
                        &format!("H at {:.1} d against the paper (m)", r.time / DAY),
                        format!("{:.1}", r.height),
                        paper.into(),
                        percent(r.height, reference),
                    );
                }
                let late: Vec<&Record> = run
                    .records
                    .iter()
                    .filter(|r| r.time >= 5.0 * DAY && r.radius_3d_eq23 > 0.0)
                    .collect();
                if late.len() >= 3 {
                    let t: Vec<f64> = late.iter().map(|r| r.time).collect();
                    let r3: Vec<f64> = late.iter().map(|r| r.radius_3d_eq23).collect();
                    let v: Vec<f64> = late.iter().map(|r| r.dome_volume).collect();
                    if let Ok(f) = fit_power_law(&t, &r3) {
                        row(
                            &mut out,
                            "R_3D ∝ t^a after 5 d: a",
                            format!("{:.4}", f.exponent),
                            "0.2857 simulated; 0.3643 observed".into(),
                            percent(f.exponent, 0.2857),
                        );
                    }
                    if let Ok(f) = fit_power_law(&r3, &v) {
                        row(
                            &mut out,
                            "V ∝ R_3D^b after 5 d: b",
                            format!("{:.4}", f.exponent),
                            "3.4805 simulated; 3.25 observed".into(),
                            percent(f.exponent, 3.4805),
                        );
                    }
                } else {
                    row(
                        &mut out,
                        "R ∝ t^a, V ∝ R^b",
                        "run shorter than 5 days".into(),
                        "0.2857, 3.4805".into(),
                        String::new(),
                    );
                }
            }
            _ => height_rows(&mut out, &run, tau, "the paper: follows it after < 0.23 d"),
        }
    }
    // The glance goes after the introduction, before the tables.
    let intro_end = out.find("\n### ").unwrap_or(out.len());
    out.insert_str(intro_end, &glance);
    if !missing.is_empty() {
        let _ = writeln!(
            out,
            "\n### Not run yet\n\n{}: `cargo xtask validate --only <name>` runs them.",
            missing.join(", ")
        );
    }
    let _ = writeln!(out, "\n## Figures\n");
    for (stem, caption) in [
        ("fig06_height_radius", "Fig. 6: H against R_3D"),
        ("fig07_tau0a", "Fig. 7: τ₀ₐ against time"),
        ("fig09_flow_rate", "Fig. 9: three flow rates"),
        ("fig10_yield_strength", "Fig. 10: three bond strengths"),
        ("fig12_radius", "Fig. 12: radius"),
        ("fig14_shv_height", "Fig. 14: SHV height"),
        ("fig15_shv_radius", "Fig. 15: SHV radius"),
    ] {
        if figures.join(format!("{stem}.svg")).exists() {
            let _ = writeln!(out, "![{caption}](figures/paper/{stem}.svg)\n");
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    /// Every built-in variant of a paper scene is held against that
    /// scene's references.
    #[test]
    fn a_variant_is_held_against_its_paper_scene() {
        for name in [
            "shv_0.6_coarse",
            "shv_0.6_fast",
            "shv_0.6_adaptive",
            "shv_0.6_soft",
            "shv_0.6_spin",
            "shv_0.6_local_mass",
        ] {
            assert_eq!(super::experiment_of(name), "shv_0.6", "{name}");
        }
        assert_eq!(super::experiment_of("shv_0.9_coarse"), "shv_0.9");
        assert_eq!(super::experiment_of("fig10_tau0.6"), "fig10_tau0.6");
        assert_eq!(
            super::experiment_of("fig10_tau0.6_local_mass"),
            "fig10_tau0.6"
        );
        for name in super::experiments() {
            let paper = super::experiment_of(name);
            assert!(
                dome_sim::Scene::BUILTIN.contains(&paper),
                "{name} -> {paper}"
            );
        }
    }
}
