//! Outputs: the time series as CSV and a picture of the dome as SVG.

use std::path::Path;

use plotters::prelude::*;

use crate::sim::{Record, Simulation, CORE};

/// Write the records as CSV, one row per output time.
pub fn write_time_series(
    path: &Path,
    records: &[Record],
) -> Result<(), Box<dyn std::error::Error>> {
    let mut w = csv::Writer::from_path(path)?;
    for r in records {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Write the run's events (the guard's warnings, strength changes, mass
/// scaling changes: [`Simulation::events`]) as CSV: `time` (s) and `event`.
pub fn write_events(
    path: &Path,
    events: &[(f64, String)],
) -> Result<(), Box<dyn std::error::Error>> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["time", "event"])?;
    for (time, event) in events {
        w.write_record([time.to_string(), event.clone()])?;
    }
    w.flush()?;
    Ok(())
}

/// How the disks of a picture are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Colouring {
    /// Core red, talus yellow, as in the paper.
    State,
    /// Each disk's strain rate ([`Simulation::strain_rates`]) on a viridis
    /// scale, logarithmic from 10⁻⁷ to 10⁻² s⁻¹ (the paper's Fig. 5 spans
    /// 10⁻⁶–10⁻³); disks without neighbours grey.
    StrainRate,
}

/// Draw the dome, core red and talus yellow (as in the paper), with the
/// floor and conduit walls: SVG if `path` ends in `.svg`, PNG otherwise.
pub fn write_snapshot(path: &Path, sim: &Simulation) -> Result<(), Box<dyn std::error::Error>> {
    write_snapshot_coloured(path, sim, Colouring::State)
}

/// [`write_snapshot`] with a choice of colouring.
pub fn write_snapshot_coloured(
    path: &Path,
    sim: &Simulation,
    colouring: Colouring,
) -> Result<(), Box<dyn std::error::Error>> {
    let g = &sim.scene().geometry;
    let top = sim
        .engine()
        .particles()
        .bodies()
        .iter()
        .map(|b| b.position.y + b.radius)
        .fold(10.0f64, f64::max);
    let (x0, x1) = (-g.floor_half_width, g.floor_half_width);
    let (y0, y1) = (
        -g.conduit_depth.min(0.5 * g.floor_half_width),
        (1.2 * top).max(20.0),
    );
    let width = 1200u32;
    let height = ((width as f64) * (y1 - y0) / (x1 - x0)).clamp(200.0, 1200.0) as u32 + 60;
    let frame = Frame {
        x0,
        x1,
        y0,
        y1,
        width,
    };
    if path.extension().is_some_and(|e| e == "svg") {
        draw(
            SVGBackend::new(path, (width, height)).into_drawing_area(),
            sim,
            &frame,
            colouring,
        )
    } else {
        draw(
            BitMapBackend::new(path, (width, height)).into_drawing_area(),
            sim,
            &frame,
            colouring,
        )
    }
}

/// The drawn window (m) and the picture's width (px).
struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    width: u32,
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    sim: &Simulation,
    f: &Frame,
    colouring: Colouring,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let g = &sim.scene().geometry;
    let bodies = sim.engine().particles().bodies();
    root.fill(&WHITE)?;
    let legend = match colouring {
        Colouring::State => "core red, talus yellow",
        Colouring::StrainRate => "strain rate, log scale 1e-7 (dark) to 1e-2 1/s (yellow)",
    };
    let caption = match sim.records().last() {
        Some(r) => format!(
            "{}: t = {:.0} s, H = {:.1} m, R_2D = {:.1} m, core {}, talus {}; {legend}",
            sim.scene().name,
            r.time,
            r.height,
            r.radius_2d,
            r.core,
            r.talus
        ),
        None => sim.scene().name.clone(),
    };
    let rates = match colouring {
        Colouring::StrainRate => sim.strain_rates(),
        Colouring::State => Vec::new(),
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(f.x0..f.x1, f.y0..f.y1)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()?;
    let scale = (f.width as f64 - 60.0) / (f.x1 - f.x0);
    chart.draw_series(
        bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| b.position.y > f.y0)
            .map(|(i, b)| {
                let colour = match colouring {
                    Colouring::State if b.material == CORE => RGBColor(200, 30, 30),
                    Colouring::State => RGBColor(240, 200, 40),
                    Colouring::StrainRate => match rates.get(i) {
                        Some(&r) if r.is_finite() => ViridisRGB::get_color_normalized(
                            r.max(1e-12).log10().clamp(-7.0, -2.0),
                            -7.0,
                            -2.0,
                        ),
                        _ => RGBColor(160, 160, 160),
                    },
                };
                Circle::new(
                    (b.position.x, b.position.y),
                    (b.radius * scale).max(1.0) as i32,
                    colour.filled(),
                )
            }),
    )?;
    for wall in g.walls(f.y0) {
        chart.draw_series(LineSeries::new(wall, BLACK.stroke_width(2)))?;
    }
    root.present()?;
    Ok(())
}

/// Write the disks as a VTK XML unstructured grid (`.vtu`, for ParaView):
/// one vertex per disk at `(x, y, 0)`, with point data `radius` (m),
/// `state` (0 core, 1 talus), `velocity` (m/s, half-step, mechanical
/// time), `strain_rate` (1/s of eruption time, NaN without neighbours) and
/// `id`.
pub fn write_vtu(path: &Path, sim: &Simulation) -> Result<(), Box<dyn std::error::Error>> {
    use vtkio::model::{
        Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
        VertexNumbers, Vtk,
    };
    let p = sim.engine().particles();
    let bodies = p.bodies();
    let n = bodies.len() as u64;
    let points: Vec<f64> = bodies
        .iter()
        .flat_map(|b| [b.position.x, b.position.y, 0.0])
        .collect();
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n).collect(),
                offsets: (1..=n).collect(),
            },
            types: vec![CellType::Vertex; bodies.len()],
        },
        data: Attributes {
            point: vec![
                Attribute::scalars("radius", 1)
                    .with_data(bodies.iter().map(|b| b.radius).collect::<Vec<f64>>()),
                Attribute::scalars("state", 1).with_data(
                    bodies
                        .iter()
                        .map(|b| i32::from(b.material != CORE))
                        .collect::<Vec<i32>>(),
                ),
                Attribute::vectors("velocity").with_data(
                    bodies
                        .iter()
                        .flat_map(|b| [b.velocity.x, b.velocity.y, 0.0])
                        .collect::<Vec<f64>>(),
                ),
                Attribute::scalars("strain_rate", 1).with_data(sim.strain_rates()),
                Attribute::scalars("id", 1).with_data(p.id().to_vec()),
            ],
            cell: Vec::new(),
        },
    };
    Vtk {
        version: Version::new(),
        title: sim.scene().name.clone(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    }
    .export(path)?;
    Ok(())
}

/// Write a ParaView collection (`.pvd`) of `.vtu` files: `(time s, file
/// name relative to the collection)`.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), Box<dyn std::error::Error>> {
    use std::fmt::Write as _;
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n",
    );
    for (time, file) in entries {
        writeln!(
            xml,
            "    <DataSet timestep=\"{time:.17e}\" part=\"0\" file=\"{file}\"/>"
        )?;
    }
    xml.push_str("  </Collection>\n</VTKFile>\n");
    std::fs::write(path, xml)?;
    Ok(())
}
