//! `cargo xtask figures`: the counterparts of the paper's Figs. 6, 7, 9, 10,
//! 12, 14 and 15 from the outputs of `cargo xtask run`, with Blake's (1990)
//! curves and the SHV observation over them.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dome_sim::metrics::{blake_height, blake_radius, BlakeCoefficients, DAY, G};
use dome_sim::{Record, Scene};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Arguments of `cargo xtask figures`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory holding one output directory per scene (`cargo xtask run`'s
    /// default `out/<scene name>`).
    #[arg(long, default_value = "out")]
    pub runs: PathBuf,
    /// Where the figures go (SVG and PNG).
    #[arg(long, default_value = "out/figures")]
    pub out: PathBuf,
}

/// One finished (or partial) run: its scene and its records.
pub struct Run {
    /// The scene as the run wrote it.
    pub scene: Scene,
    /// The time series.
    pub records: Vec<Record>,
}

/// Read `dir/<name>/scene.toml` and `time_series.csv`, if both exist.
pub fn load(dir: &Path, name: &str) -> Result<Option<Run>> {
    let run = dir.join(name);
    let (scene, series) = (run.join("scene.toml"), run.join("time_series.csv"));
    if !scene.exists() || !series.exists() {
        return Ok(None);
    }
    let scene = Scene::from_toml(&std::fs::read_to_string(&scene)?)
        .with_context(|| format!("{}", scene.display()))?;
    let mut reader = csv::Reader::from_path(&series)?;
    let records = reader
        .deserialize()
        .collect::<Result<Vec<Record>, _>>()
        .with_context(|| format!("{}", series.display()))?;
    Ok(Some(Run { scene, records }))
}

/// A run's directory given on the command line (`scene.toml` and
/// `time_series.csv`), with its name; `option` names the flag in errors.
pub fn load_dir(dir: &Path, option: &str) -> Result<(String, Run)> {
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .with_context(|| format!("{option}: a run's directory"))?;
    let parent = dir.parent().unwrap_or(Path::new("."));
    let run = load(parent, name)?.with_context(|| {
        format!(
            "{option} {}: no scene.toml and time_series.csv",
            dir.display()
        )
    })?;
    Ok((name.to_string(), run))
}

/// The runs of `names` that exist in `dir`, in order.
fn load_all(dir: &Path, names: &[&str]) -> Result<Vec<Run>> {
    names
        .iter()
        .filter_map(|n| load(dir, n).transpose())
        .collect()
}

/// How a series is drawn.
#[derive(Clone, Copy)]
pub enum Style {
    /// A simulated curve, in a colour of the palette.
    Model(usize),
    /// An analytical curve: dashed, in the faded colour of model `k`.
    Analytic(usize),
    /// Observations: black squares.
    Observed,
    /// A mean over runs: a thick black line.
    Mean,
}

/// A labelled curve of a chart.
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub style: Style,
}

const PALETTE: [RGBColor; 4] = [RED, BLUE, RGBColor(0, 150, 0), MAGENTA];

/// Blake's height (Eq. 20) over `days`, for `V = S t^α`.
fn blake_height_curve(tau0: f64, s: f64, alpha: f64, days: f64) -> Vec<(f64, f64)> {
    curve(days, |t| {
        blake_height(tau0, 2500.0, G, s, alpha, t, BlakeCoefficients::PAPER).ok()
    })
}

/// Blake's radius (Eq. 21) over `days`.
fn blake_radius_curve(tau0: f64, s: f64, alpha: f64, days: f64) -> Vec<(f64, f64)> {
    curve(days, |t| {
        blake_radius(tau0, 2500.0, G, s, alpha, t, BlakeCoefficients::PAPER).ok()
    })
}

fn curve(days: f64, f: impl Fn(f64) -> Option<f64>) -> Vec<(f64, f64)> {
    (1..=200)
        .filter_map(|k| {
            let d = days * k as f64 / 200.0;
            f(d * DAY).map(|y| (d, y))
        })
        .collect()
}

/// A simulated quantity against time in days.
fn over_time(run: &Run, f: impl Fn(&Record) -> f64) -> Vec<(f64, f64)> {
    run.records
        .iter()
        .filter(|r| r.time > 0.0)
        .map(|r| (r.time / DAY, f(r)))
        .filter(|p| p.1.is_finite())
        .collect()
}

/// A run's label: its name and bond strength.
fn label(run: &Run) -> String {
    format!(
        "{}: τ_max = {:.2} MPa",
        run.scene.name,
        run.scene.bonds.shear_strength / 1e6
    )
}

/// Draw `series` to `<out>/<stem>.svg` and `.png`.
pub fn draw(
    out: &Path,
    stem: &str,
    title: &str,
    axes: (&str, &str),
    series: &[Series],
) -> Result<()> {
    for ext in ["svg", "png"] {
        let path = out.join(format!("{stem}.{ext}"));
        let size = (900, 600);
        if ext == "svg" {
            plot(
                SVGBackend::new(&path, size).into_drawing_area(),
                title,
                axes,
                series,
            )?;
        } else {
            plot(
                BitMapBackend::new(&path, size).into_drawing_area(),
                title,
                axes,
                series,
            )?;
        }
    }
    say!("wrote {}/{stem}.svg, .png", out.display());
    Ok(())
}

fn plot<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    axes: (&str, &str),
    series: &[Series],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let all = series.iter().flat_map(|s| s.points.iter());
    let (x1, y1) = all.fold((0.0f64, 0.0f64), |(x, y), p| (x.max(p.0), y.max(p.1)));
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x1 * 1.05, 0.0..y1 * 1.1)?;
    chart
        .configure_mesh()
        .x_desc(axes.0)
        .y_desc(axes.1)
        .draw()?;
    for s in series {
        match s.style {
            Style::Model(k) => {
                let c = PALETTE[k % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(s.points.clone(), c.stroke_width(2)))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            Style::Analytic(k) => {
                // The colour of the run it belongs to, faded, dashed.
                let c = PALETTE[k % PALETTE.len()].mix(0.5);
                chart
                    .draw_series(DashedLineSeries::new(
                        s.points.clone(),
                        8,
                        5,
                        c.stroke_width(2),
                    ))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            Style::Mean => {
                chart
                    .draw_series(LineSeries::new(s.points.clone(), BLACK.stroke_width(4)))?
                    .label(s.label.clone())
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(4))
                    });
            }
            Style::Observed => {
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 6, BLACK.filled())))?
                    .label(s.label.clone())
                    .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.filled()));
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// The longest run's duration in days (for the analytical curves).
fn span(runs: &[&Run]) -> f64 {
    runs.iter()
        .filter_map(|r| r.records.last())
        .map(|r| r.time / DAY)
        .fold(0.0, f64::max)
}

/// Height against time for `names`, with Eq. 20 for each `(τ₀, S, α)`.
fn heights(
    dir: &Path,
    names: &[&str],
    analytic: &[(f64, f64, f64)],
) -> Result<(Vec<Series>, usize)> {
    let runs: Vec<Run> = load_all(dir, names)?;
    let refs: Vec<&Run> = runs.iter().collect();
    let days = span(&refs);
    let mut series: Vec<Series> = runs
        .iter()
        .enumerate()
        .map(|(k, r)| Series {
            label: label(r),
            points: over_time(r, |x| x.height),
            style: Style::Model(k),
        })
        .collect();
    for (k, &(tau0, s, alpha)) in analytic.iter().enumerate() {
        series.push(Series {
            label: format!("Eq. 20: τ₀ = {:.2} MPa, S = {s}, α = {alpha}", tau0 / 1e6),
            points: blake_height_curve(tau0, s, alpha, days),
            style: Style::Analytic(k),
        });
    }
    Ok((series, runs.len()))
}

/// Draw every figure whose runs exist; report the ones that do not.
pub fn run(args: &Args) -> Result<()> {
    std::fs::create_dir_all(&args.out)?;
    let (dir, out) = (args.runs.as_path(), args.out.as_path());
    let mut missing = Vec::new();
    let mut done = 0;

    // Fig. 6: H against R_3D (Eq. 23), with Eq. 16 for the paper's τ₀ₐ band.
    let fig6: Vec<Run> = load_all(dir, &["fig6_endogenous", "fig6_pelean"])?;
    if fig6.is_empty() {
        missing.push("fig06 (fig6_endogenous, fig6_pelean)");
    } else {
        let mut series: Vec<Series> = fig6
            .iter()
            .enumerate()
            .map(|(k, r)| Series {
                label: label(r),
                points: r
                    .records
                    .iter()
                    .filter(|x| x.time > 0.0)
                    .map(|x| (x.radius_3d_eq23, x.height))
                    .collect(),
                style: Style::Model(k),
            })
            .collect();
        let r_max = series
            .iter()
            .flat_map(|s| s.points.iter())
            .fold(0.0f64, |m, p| m.max(p.0));
        for (k, tau0) in [1.35e5, 0.4e6].into_iter().enumerate() {
            series.push(Series {
                label: format!("Eq. 16: τ₀ₐ = {:.2} MPa", tau0 / 1e6),
                points: (1..=100)
                    .map(|i| {
                        let r = r_max * i as f64 / 100.0;
                        (r, (tau0 * r / (0.323 * 2500.0 * G)).sqrt())
                    })
                    .collect(),
                style: Style::Analytic(k),
            });
        }
        draw(
            out,
            "fig06_height_radius",
            "Fig. 6: endogenous and Pelean domes, H against R_3D (Eq. 23)",
            ("R_3D, Eq. 23 (m)", "height H (m)"),
            &series,
        )?;
        // Fig. 7: τ₀ₐ against time, with the paper's band for the low dome.
        let mut series: Vec<Series> = fig6
            .iter()
            .enumerate()
            .map(|(k, r)| Series {
                label: label(r),
                points: over_time(r, |x| x.tau0a / 1e6),
                style: Style::Model(k),
            })
            .collect();
        let days = span(&fig6.iter().collect::<Vec<_>>());
        for (k, band) in [0.12, 0.15].into_iter().enumerate() {
            series.push(Series {
                label: format!("paper's low dome: τ₀ₐ = {band} MPa"),
                points: vec![(0.0, band), (days, band)],
                style: Style::Analytic(k),
            });
        }
        draw(
            out,
            "fig07_tau0a",
            "Fig. 7: apparent bulk yield strength (Eq. 16) against time",
            ("time (days)", "τ₀ₐ (MPa)"),
            &series,
        )?;
        done += 2;
    }

    // Fig. 9: three flow rates at τ_max = 0.9 MPa.
    let (series, n) = heights(
        dir,
        &["fig9_s4.8", "fig9_s3.425", "fig9_s1.96"],
        &[(0.9e6, 4.8, 1.0), (0.9e6, 3.425, 1.0), (0.9e6, 1.96, 1.0)],
    )?;
    if n == 0 {
        missing.push("fig09 (fig9_s4.8, fig9_s3.425, fig9_s1.96)");
    } else {
        draw(
            out,
            "fig09_flow_rate",
            "Fig. 9: height for three flow rates, τ_max = 0.9 MPa",
            ("time (days)", "height H (m)"),
            &series,
        )?;
        done += 1;
    }

    // Fig. 10: three bond strengths at S = 4.85 m³/s, Eq. 20 for each and
    // for 0.4 MPa (the paper's 0.2 MPa run follows the 0.4 MPa curve).
    let (series, n) = heights(
        dir,
        &["fig10_tau0.2", "fig10_tau0.6", "fig10_tau0.9"],
        &[
            (0.2e6, 4.85, 1.0),
            (0.6e6, 4.85, 1.0),
            (0.9e6, 4.85, 1.0),
            (0.4e6, 4.85, 1.0),
        ],
    )?;
    if n == 0 {
        missing.push("fig10 (fig10_tau0.2, fig10_tau0.6, fig10_tau0.9)");
    } else {
        draw(
            out,
            "fig10_yield_strength",
            "Fig. 10: height for three bond strengths, S = 4.85 m³/s",
            ("time (days)", "height H (m)"),
            &series,
        )?;
        done += 1;
    }

    // Fig. 12: radius, R_2D and R_3D by Eq. 23, against Eq. 21.
    if let Some(r) = load(dir, "fig12_radius")? {
        let days = span(&[&r]);
        let tau0 = r.scene.bonds.shear_strength;
        let series = vec![
            Series {
                label: "mean R_2D".into(),
                points: over_time(&r, |x| x.radius_2d),
                style: Style::Model(0),
            },
            Series {
                label: "R_3D, Eq. 23".into(),
                points: over_time(&r, |x| x.radius_3d_eq23),
                style: Style::Model(1),
            },
            Series {
                label: format!("Eq. 21: τ₀ = {:.2} MPa, S = 4.8, α = 1", tau0 / 1e6),
                points: blake_radius_curve(tau0, 4.8, 1.0, days),
                // Against R_3D, in its colour.
                style: Style::Analytic(1),
            },
        ];
        draw(
            out,
            "fig12_radius",
            &format!("Fig. 12: radius, {}", label(&r)),
            ("time (days)", "radius (m)"),
            &series,
        )?;
        done += 1;
    } else {
        missing.push("fig12 (fig12_radius)");
    }

    // Figs. 14–15: SHV October 1996, Eq. 20–21 with Table 4's fits, and the
    // observed 91 m at 23 days.
    let table4 = [(0.6e6, 0.7118, 1.0277), (0.894e6, 1.4786, 0.9662)];
    let (mut series, n) = heights(dir, &["shv_0.6", "shv_0.9"], &table4)?;
    if n == 0 {
        missing.push("fig14, fig15 (shv_0.6, shv_0.9)");
    } else {
        series.push(Series {
            label: "SHV observed, 23 days: 91 m".into(),
            points: vec![(23.0, 91.0)],
            style: Style::Observed,
        });
        draw(
            out,
            "fig14_shv_height",
            "Fig. 14: SHV October 1996, height (Eq. 25 flow)",
            ("time (days)", "height H (m)"),
            &series,
        )?;
        let runs: Vec<Run> = load_all(dir, &["shv_0.6", "shv_0.9"])?;
        let days = span(&runs.iter().collect::<Vec<_>>());
        let mut series: Vec<Series> = runs
            .iter()
            .enumerate()
            .map(|(k, r)| Series {
                label: format!("{}, R_3D by Eq. 23", label(r)),
                points: over_time(r, |x| x.radius_3d_eq23),
                style: Style::Model(k),
            })
            .collect();
        for (k, &(tau0, s, alpha)) in table4.iter().enumerate() {
            series.push(Series {
                label: format!("Eq. 21: τ₀ = {:.3} MPa, S = {s}, α = {alpha}", tau0 / 1e6),
                points: blake_radius_curve(tau0, s, alpha, days),
                style: Style::Analytic(k),
            });
        }
        draw(
            out,
            "fig15_shv_radius",
            "Fig. 15: SHV October 1996, R_3D (Eq. 23) against Eq. 21",
            ("time (days)", "R_3D (m)"),
            &series,
        )?;
        done += 2;
    }
    say!("{done} figures written to {}", out.display());
    for m in missing {
        say!(
            "no runs in {} for {m}: `cargo xtask run <scene>` first",
            dir.display()
        );
    }
    Ok(())
}
