//! Scenes other than a flat-floored dome: regions packed with disks (a talus
//! column that slumps) and a floor with topography (a dome on a slope).
#![allow(clippy::unwrap_used)]

use dome_sim::{Region, RegionMaterial, Scene, SceneError, Simulation, TALUS};

#[test]
fn a_talus_column_is_packed_without_overlaps_and_slumps() {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.regions = vec![Region {
        material: RegionMaterial::Talus,
        rectangle: Some([50.0, 0.0, 80.0, 45.0]),
        polygon: None,
    }];
    let text = scene.to_toml().unwrap();
    assert_eq!(Scene::from_toml(&text).unwrap(), scene);
    let mut sim = Simulation::new(scene).unwrap();
    let talus: Vec<usize> = (0..sim.engine().particles().len())
        .filter(|&i| sim.engine().particles().bodies()[i].material == TALUS)
        .collect();
    // A hexagonal lattice of pitch 2R(1.1) = 3.3 m and row spacing 2.86 m,
    // the first disk half a pitch in from the corner: 16 rows of 9 in
    // 30 × 45 m (odd rows are shifted by half a pitch and still hold 9).
    assert_eq!(talus.len(), 16 * 9);
    let b = sim.engine().particles().bodies();
    for (k, &i) in talus.iter().enumerate() {
        for &j in &talus[k + 1..] {
            let gap = (b[j].position - b[i].position).length() - b[i].radius - b[j].radius;
            assert!(gap >= -1e-9, "disks {i} and {j} overlap by {}", -gap);
        }
        assert!(b[i].position.y >= b[i].radius - 1e-9);
    }
    let extent = |sim: &Simulation| {
        let b = sim.engine().particles().bodies();
        talus
            .iter()
            .fold((f64::MAX, f64::MIN, f64::MIN), |(lo, hi, top), &i| {
                (
                    lo.min(b[i].position.x),
                    hi.max(b[i].position.x),
                    top.max(b[i].position.y),
                )
            })
    };
    let (lo0, hi0, top0) = extent(&sim);
    sim.run_until(600.0, |_, _| true).unwrap();
    let (lo1, hi1, top1) = extent(&sim);
    // The column, 1.5 times taller than wide, collapses and spreads.
    assert!(top1 < 0.8 * top0, "top {top0:.1} -> {top1:.1} m");
    assert!(
        hi1 - lo1 > 1.3 * (hi0 - lo0),
        "width {:.1} -> {:.1} m",
        hi0 - lo0,
        hi1 - lo1
    );
}

#[test]
fn a_dome_on_a_slope_spreads_downhill() {
    // The same seed on a flat floor and on a 10° slope down to the right,
    // 300 m each way so that few of the disks that roll downhill leave. A
    // flank's extent varies by 10–20 % between seeds, so the test reads
    // the centroid of the deposit, against the flat run's.
    let grow = |degrees: f64| {
        let mut scene = Scene::builtin("quick").unwrap();
        scene.geometry.floor_half_width = 300.0;
        let drop = 300.0 * degrees.to_radians().tan();
        scene.geometry.topography = Some(vec![[-300.0, drop], [300.0, -drop]]);
        let mut sim = Simulation::new(scene).unwrap();
        sim.run_until(1800.0, |_, _| true).unwrap();
        let last = *sim.records().last().unwrap();
        // Centroid (area-weighted x) of the disks above the local floor.
        let geometry = &sim.scene().geometry;
        let (mut moment, mut area) = (0.0, 0.0);
        for b in sim.engine().particles().bodies() {
            if b.position.y > geometry.floor_height(b.position.x) {
                moment += b.radius * b.radius * b.position.x;
                area += b.radius * b.radius;
            }
        }
        (last, moment / area)
    };
    let (flat, flat_centroid) = grow(0.0);
    let (slope, slope_centroid) = grow(10.0);
    eprintln!(
        "flat: H {:.1} m, left {:.1} m, right {:.1} m, centroid {flat_centroid:.2} m; \
         slope: H {:.1} m, left {:.1} m, right {:.1} m, centroid {slope_centroid:.2} m, removed {}",
        flat.height,
        flat.radius_left,
        flat.radius_right,
        slope.height,
        slope.radius_left,
        slope.radius_right,
        slope.removed
    );
    // Heights over the local floor.
    assert!(slope.height > 10.0, "{slope:?}");
    // Over three seeds (7, 1, 2) the slope moved the centroid downhill by
    // 4.2, 4.7 and 3.7 m; the flanks' extents moved by −18 to +18 m.
    assert!(
        slope_centroid - flat_centroid > 2.0,
        "centroid {flat_centroid:.2} m flat, {slope_centroid:.2} m on the slope"
    );
}

#[test]
fn bad_topography_and_regions_are_refused_with_their_field() {
    let field = |scene: &Scene| match scene.validate() {
        Err(SceneError::InvalidValue { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    let mut scene = Scene::builtin("quick").unwrap();
    scene.geometry.topography = Some(vec![[-150.0, 0.0], [-160.0, 1.0], [150.0, 0.0]]);
    assert_eq!(field(&scene), "geometry.topography");
    scene.geometry.topography = Some(vec![[-150.0, 0.0], [-20.0, f64::NAN], [150.0, 0.0]]);
    assert_eq!(field(&scene), "geometry.topography");
    scene.geometry.topography = Some(vec![[0.0, 0.0], [150.0, 0.0]]);
    assert_eq!(field(&scene), "geometry.topography");
    let mut scene = Scene::builtin("quick").unwrap();
    scene.regions = vec![Region {
        material: RegionMaterial::Core,
        rectangle: Some([10.0, 0.0, 5.0, 20.0]),
        polygon: None,
    }];
    assert_eq!(field(&scene), "regions.rectangle");
    scene.regions[0].rectangle = None;
    assert_eq!(field(&scene), "regions");
    scene.regions[0].polygon = Some(vec![[0.0, 0.0], [1.0, 1.0]]);
    assert_eq!(field(&scene), "regions.polygon");
}
