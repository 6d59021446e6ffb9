//! Layer horizons given as grids (`seabed.layers[i].horizon`) on the seeded family of site
//! wires (`mudpen_io::site::family`) whose seabed is two layers: a horizon that is the
//! mudline plus the layer's `top_depth_m` replays each witness to the bore of the
//! `top_depth_m` seabed (to 1e-6 m: the two grids' bilinear interpolants round differently),
//! and plans the first such wire to the same schedule; a horizon tilted along the wire gives
//! the wire-frame job the hand's layer top at the entry and changes the bore; horizons that
//! cross, or that stop short of the corridor, are refused naming the layers, the point or
//! the file.

use std::path::PathBuf;
use std::sync::Arc;

use mudpen_core::site::grid::{Grid, Mudline};
use mudpen_io::site::family::{generate_family, FamilyOptions, FamilyWire};
use mudpen_io::site::plan::{plan_wire, replay_wire, wire_spec};
use mudpen_io::site::{HorizonGrid, Wire};

/// The family's wires whose seabed is two layers (seeds 0..6), drawn once for both tests.
fn layered_wires() -> &'static [FamilyWire] {
    static WIRES: std::sync::OnceLock<Vec<FamilyWire>> = std::sync::OnceLock::new();
    WIRES.get_or_init(|| {
        (0..6)
            .flat_map(|seed| {
                generate_family(seed, &FamilyOptions::default())
                    .unwrap()
                    .wires
            })
            .filter(|w| {
                w.wire
                    .site
                    .seabed
                    .layers
                    .as_ref()
                    .is_some_and(|l| l.len() == 2)
            })
            .collect()
    })
}

/// The second layer's `top_depth_m`.
fn top_of(w: &Wire) -> f64 {
    w.site.seabed.layers.as_ref().unwrap()[1].top_depth_m
}

/// `w` with the second layer's top the horizon `f(north, east, mudline depth)` (on the
/// mudline grid's lattice).
fn with_horizon(w: &Wire, f: impl Fn(f64, f64, f64) -> f64) -> Wire {
    let Mudline::Grid(g) = &w.site.mudline else {
        panic!("family sites are gridded")
    };
    let mut spec = g.spec().clone();
    for r in 0..spec.rows {
        for c in 0..spec.cols {
            let (n, e) = g.node_position(r, c);
            let k = r * spec.cols + c;
            spec.values[k] = f(n, e, spec.values[k]);
        }
    }
    let mut out = w.clone();
    out.site.horizons = vec![
        None,
        Some(HorizonGrid {
            file: "horizon.asc".into(),
            path: PathBuf::from("horizon.asc"),
            grid: Arc::new(Grid::new(spec).unwrap()),
        }),
    ];
    out
}

fn max_gap(a: &[mudpen_core::bore::BoreStation], b: &[mudpen_core::bore::BoreStation]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p.position_m - q.position_m).norm())
        .fold(0.0, f64::max)
}

#[test]
fn a_horizon_parallel_to_the_mudline_is_its_top_depth_and_a_tilted_one_is_not() {
    let wires = layered_wires();
    assert!(wires.len() >= 3, "{} layered wires", wires.len());
    let mut changed = 0;
    for (k, fw) in wires.iter().enumerate() {
        let w = &fw.wire;
        let c = top_of(w);
        let parallel = with_horizon(w, |_, _, m| m + c);
        let a = replay_wire(w, &fw.witness).unwrap();
        let b = replay_wire(&parallel, &fw.witness).unwrap();
        let gap = max_gap(&a.stations, &b.stations);
        assert!(gap < 1e-6, "wire {k}: parallel horizon {gap} m off");
        assert_eq!(a.feasible, b.feasible, "wire {k}");
        // deepening by 1 m per 4 m along the wire from the layer's top at the entry
        let (n0, e0) = (w.entry_m.x, w.entry_m.y);
        let (ca, sa) = (w.azimuth_rad.cos(), w.azimuth_rad.sin());
        let tilted = with_horizon(w, |n, e, m| m + c + 0.25 * ((n - n0) * ca + (e - e0) * sa));
        let spec = wire_spec(&tilted).unwrap();
        let h = spec.bore().horizons();
        let at = h.layers_at(&spec.bore().layers, spec.bore().mudline(), 0.0, 0.0);
        assert!(
            (at[1].top_depth_m - c).abs() < 1e-9,
            "wire {k}: the top at the entry {} vs {c}",
            at[1].top_depth_m
        );
        // 10 m along the wire (wire frame north) the top is c + 2.5 m
        let expect = c + 2.5;
        let at = h.layers_at(&spec.bore().layers, spec.bore().mudline(), 10.0, 0.0);
        assert_eq!(at.len(), 2, "wire {k}");
        assert!(
            (at[1].top_depth_m - expect).abs() < 1e-9,
            "wire {k} (entry {n0:.1}, {e0:.1}): top {} 10 m along vs the hand's {expect}",
            at[1].top_depth_m
        );
        let t = replay_wire(&tilted, &fw.witness).unwrap();
        if t.stations.len() != a.stations.len() || max_gap(&a.stations, &t.stations) > 1e-3 {
            changed += 1;
        }
    }
    assert!(
        changed >= 1,
        "a tilted horizon changes some bore: {changed}"
    );
    // the planner, given the parallel horizon, makes the same plan
    let fw = &wires[0];
    let c = top_of(&fw.wire);
    let p = plan_wire(&fw.wire).unwrap();
    let q = plan_wire(&with_horizon(&fw.wire, |_, _, m| m + c)).unwrap();
    assert_eq!(p.report.schedule.len(), q.report.schedule.len());
    assert_eq!(p.feasible, q.feasible);
    assert!(max_gap(&p.stations, &q.stations) < 1e-6);
}

#[test]
fn crossing_and_short_horizons_are_refused_naming_layers_point_and_file() {
    let wires = layered_wires();
    let fw = &wires[0];
    let w = &fw.wire;
    // a horizon deeper than a third layer's fixed top somewhere in the corridor
    let mut three = w.clone();
    let mut layers = three.site.seabed.layers.clone().unwrap();
    let mut third = layers[1].clone();
    third.top_depth_m = top_of(w) + 1.0;
    layers.push(third);
    three.site.seabed.layers = Some(layers);
    let c = top_of(w);
    let (n0, e0) = (w.entry_m.x, w.entry_m.y);
    let mut crossing = with_horizon(&three, |n, e, m| {
        m + c + 0.5 * ((n - n0).abs() + (e - e0).abs())
    });
    crossing.site.horizons.push(None);
    let e = format!("{:#}", plan_wire(&crossing).unwrap_err());
    assert!(
        e.contains("seabed.layers[1] and seabed.layers[2] cross at (north"),
        "{e}"
    );
    // a horizon grid that stops short of the corridor
    let mut short = with_horizon(w, |_, _, m| m + c);
    let h = short.site.horizons[1].as_mut().unwrap();
    let mut spec = h.grid.spec().clone();
    spec.cols = 2;
    spec.rows = 2;
    spec.values.truncate(4);
    h.grid = Arc::new(Grid::new(spec).unwrap());
    let e = format!("{:#}", plan_wire(&short).unwrap_err());
    assert!(
        e.contains("horizon.asc") && e.contains("horizon grid of seabed.layers[1] must cover"),
        "{e}"
    );
}
