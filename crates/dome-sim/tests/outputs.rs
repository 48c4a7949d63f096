//! Outputs: the VTK file reads back with the disks it was written from;
//! the time series and pictures are written.
#![allow(clippy::unwrap_used)]

use dome_sim::{output, Scene, Simulation};

#[test]
fn outputs_are_written_and_the_vtu_reads_back() {
    let mut sim = Simulation::new(Scene::builtin("quick").unwrap()).unwrap();
    sim.run_until(120.0, |_, _| true).unwrap();
    let dir = std::env::temp_dir().join(format!("dome-sim-outputs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let vtu = dir.join("dome.vtu");
    output::write_vtu(&vtu, &sim).unwrap();
    let back = vtkio::Vtk::import(&vtu).unwrap();
    let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = back.data else {
        panic!("not an unstructured grid");
    };
    let piece = match &pieces[0] {
        vtkio::model::Piece::Inline(p) => p.clone(),
        other => panic!("piece not inline: {other:?}"),
    };
    let n = sim.engine().particles().len();
    assert_eq!(piece.num_points(), n);
    let names: Vec<String> = piece
        .data
        .point
        .iter()
        .filter_map(|a| match a {
            vtkio::model::Attribute::DataArray(d) => Some(d.name.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(names, ["radius", "state", "velocity", "strain_rate", "id"]);
    // Every disk of the packed conduit and the young dome has neighbours.
    let rates = sim.strain_rates();
    assert_eq!(rates.len(), n);
    assert!(
        rates.iter().all(|r| r.is_finite() && *r >= 0.0),
        "{rates:?}"
    );
    output::write_pvd(&dir.join("dome.pvd"), &[(120.0, "dome.vtu".into())]).unwrap();
    assert!(std::fs::read_to_string(dir.join("dome.pvd"))
        .unwrap()
        .contains("file=\"dome.vtu\""));
    output::write_time_series(&dir.join("series.csv"), sim.records()).unwrap();
    let csv = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    assert_eq!(csv.lines().count(), sim.records().len() + 1);
    assert!(csv.starts_with("time,height,radius_left,radius_right,radius_2d,radius_3d_eq23"));
    for picture in ["dome.svg", "dome.png"] {
        output::write_snapshot(&dir.join(picture), &sim).unwrap();
        assert!(std::fs::metadata(dir.join(picture)).unwrap().len() > 1000);
        let coloured = dir.join(format!("rate_{picture}"));
        output::write_snapshot_coloured(&coloured, &sim, output::Colouring::StrainRate).unwrap();
        assert!(std::fs::metadata(&coloured).unwrap().len() > 1000);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The events read back from `events.csv` as the run recorded them, text
/// with commas and quotes included.
#[test]
fn the_events_read_back_from_their_csv() {
    let mut scene = Scene::builtin("quick").unwrap();
    scene
        .set("run.adaptive_mass_scaling.inertial_number", "1e-3")
        .unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    sim.run_until(120.0, |_, _| true).unwrap();
    assert!(!sim.events().is_empty());
    let mut events = sim.events().to_vec();
    events.push((1.5, "a \"quoted\", comma'd event".to_string()));
    let dir = std::env::temp_dir().join(format!("dome-sim-events-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("events.csv");
    output::write_events(&path, &events).unwrap();
    let back: Vec<(f64, String)> = csv::Reader::from_path(&path)
        .unwrap()
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(back, events);
    std::fs::remove_dir_all(&dir).unwrap();
}
