//! Writes the survey files of `examples/site-barge/`: the barge's hull mesh (`barge.stl`, in
//! the hull frame, from `mudpen_core::site::generate::hull_mesh`) and the mudline
//! (`mudline.asc`: a 1:50 slope, deeper to the north, with a 1 m scour pit round the wreck),
//! and prints the wires' entry and exit points, square to the keel. Run once:
//!
//! ```sh
//! cargo run --example make_site_barge
//! ```

use mudpen_core::site::generate::{hull_mesh, HullKind, HullParams, ScourPit};
use mudpen_core::site::grid::GridSpec;
use mudpen_io::site::readers::{asc_text, stl_bytes};
use nalgebra::Vector2;

/// The barge's centre (north, east), m.
const CENTRE: (f64, f64) = (100.0, 100.0);
/// Heading of the bow, degrees.
const HEADING_DEG: f64 = 30.0;
/// The seabed's depth below the datum at the centre, before the pit, m.
const BASE_DEPTH_M: f64 = 20.0;

fn main() -> anyhow::Result<()> {
    let hull = hull_mesh(&HullParams {
        kind: HullKind::Barge,
        length_m: 60.0,
        beam_m: 14.0,
        depth_m: 4.0,
        bilge_m: 1.5,
        sections: 31,
        section_points: 24,
    })?;
    let h = HEADING_DEG.to_radians();
    let pit = ScourPit {
        centre_m: Vector2::new(CENTRE.0, CENTRE.1),
        heading_rad: h,
        semi_axes_m: (45.0, 16.0),
        depth_m: 1.0,
    };
    let depth = |n: f64, e: f64| BASE_DEPTH_M + (n - CENTRE.0) / 50.0 + pit.depression_m(n, e);
    let cell = 2.0;
    let (rows, cols) = (101, 101);
    let mut values = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            values.push(depth(r as f64 * cell, c as f64 * cell));
        }
    }
    let grid = GridSpec {
        origin_east_m: 0.0,
        origin_north_m: 0.0,
        cell_east_m: cell,
        cell_north_m: cell,
        rows,
        cols,
        values,
    };
    std::fs::write("examples/site-barge/barge.stl", stl_bytes(&hull))?;
    std::fs::write("examples/site-barge/mudline.asc", asc_text(&grid))?;
    println!("hull origin depth {:.3} m", depth(CENTRE.0, CENTRE.1) + 1.5);
    let (bow, stbd) = (
        (h.cos(), h.sin()),
        (
            (h + 0.5 * std::f64::consts::PI).cos(),
            (h + 0.5 * std::f64::consts::PI).sin(),
        ),
    );
    for (name, x) in [("wire-1", -15.0), ("wire-2", 18.0)] {
        let p = (CENTRE.0 + x * bow.0, CENTRE.1 + x * bow.1);
        let at = |s: f64| (p.0 + s * stbd.0, p.1 + s * stbd.1);
        let (e, x) = (at(-30.0), at(30.0));
        println!(
            "{name}: entry ({:.3}, {:.3}) exit ({:.3}, {:.3}) azimuth {}",
            e.0,
            e.1,
            x.0,
            x.1,
            HEADING_DEG + 90.0
        );
    }
    Ok(())
}
