//! The 3D judge of a bore under a surveyed site (`docs/site.md`, "The measures"): its
//! clearance to the hull mesh, its exit through the mudline beyond the hull's footprint, the
//! bit staying in the soil, and its separation from the bores drilled before it. The planner
//! (`super::plan`) plans against it; the job ensemble judges the bores as drilled with it.

use mudpen_core::bore::BoreStation;
use mudpen_core::site::measure;
use mudpen_core::site::separation::closest_approach;

use super::schema::Wire;

/// The 3D judge's measures of a bore in the site frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Judge3d {
    /// Clearance from the hole's wall to the mesh, m (negative: the hole cuts the hull).
    pub clearance_m: f64,
    /// The centreline's point of minimum clearance, site frame, m.
    pub clearance_at_m: [f64; 3],
    /// The closest point on the mesh, m.
    pub hull_point_m: [f64; 3],
    /// The index of the hull triangle it lies on.
    pub hull_triangle: usize,
    /// The exit through the mudline beyond the footprint, site frame, m.
    pub exit_point_m: Option<[f64; 3]>,
    /// Its MD, m.
    pub exit_md_m: Option<f64>,
    /// Horizontal miss of the exit target, m.
    pub exit_error_m: Option<f64>,
    /// Whether the bit stays in the soil from the entry to the exit.
    pub in_soil: bool,
    /// The highest point above the mudline before the exit, when not in the soil.
    pub above_mudline_at_m: Option<[f64; 3]>,
    /// The closest approach to each earlier bore ([`Obstacles`]), in their order.
    pub separations: Vec<Separation>,
    /// What fails, empty when feasible in 3D.
    pub violations: Vec<String>,
}

/// An earlier bore a wire must keep clear of.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Its name, for the verdicts.
    pub name: String,
    /// Its centreline's stations in the site frame, in MD order.
    pub stations: Vec<BoreStation>,
    /// Its own least centre-to-centre distance, m (`None`: the [`Obstacles`]' separation).
    pub separation_m: Option<f64>,
    /// Whether the 3D judge measures the distance to it; `false` for an obstacle that only
    /// steers the plan (a failed bore of the same wire, which shares its launch pit).
    pub judged: bool,
}

impl Obstacle {
    /// An earlier bore of the job, judged at the job's separation.
    pub fn bore(name: impl Into<String>, stations: Vec<BoreStation>) -> Self {
        Self {
            name: name.into(),
            stations,
            separation_m: None,
            judged: true,
        }
    }
}

/// The earlier bores a wire must keep clear of, and by how much (`super::plan`'s module doc).
#[derive(Debug, Clone, Default)]
pub struct Obstacles {
    /// The bores.
    pub bores: Vec<Obstacle>,
    /// The least centre-to-centre distance to each, m (≥ 0).
    pub separation_m: f64,
}

/// Where a bore comes closest to an earlier one.
#[derive(Debug, Clone, PartialEq)]
pub struct Separation {
    /// The earlier bore's name.
    pub name: String,
    /// Centre-to-centre distance, m.
    pub distance_m: f64,
    /// The point on this bore, site frame, m.
    pub at_m: [f64; 3],
    /// Its MD, m.
    pub md_m: f64,
    /// The point on the earlier bore, m.
    pub other_at_m: [f64; 3],
    /// Its MD along the earlier bore, m.
    pub other_md_m: f64,
}

/// Judges stations (site frame) against the site in 3D (`super::plan`'s module doc).
pub fn judge_3d(w: &Wire, stations: &[BoreStation]) -> Judge3d {
    judge_3d_among(w, stations, &Obstacles::default())
}

/// The closest approach of `stations` to each earlier bore, with a violation for each closer
/// than the separation.
fn separations(
    stations: &[BoreStation],
    obstacles: &Obstacles,
    why: &mut Vec<String>,
) -> Vec<Separation> {
    let mut out = Vec::new();
    for b in obstacles.bores.iter().filter(|b| b.judged) {
        let Some(a) = closest_approach(stations, &b.stations) else {
            continue;
        };
        let required = b.separation_m.unwrap_or(obstacles.separation_m);
        if a.distance_m < required {
            why.push(format!(
                "separation {:.3} m from bore \"{}\" < required {:.3} m at (north {:.3}, east \
                 {:.3}, depth {:.3}) m, MD {:.3} m",
                a.distance_m,
                b.name,
                required,
                a.point_a_m.x,
                a.point_a_m.y,
                a.point_a_m.z,
                a.md_a_m
            ));
        }
        out.push(Separation {
            name: b.name.clone(),
            distance_m: a.distance_m,
            at_m: a.point_a_m.into(),
            md_m: a.md_a_m,
            other_at_m: a.point_b_m.into(),
            other_md_m: a.md_b_m,
        });
    }
    out
}

/// [`judge_3d`] with the earlier bores of a job: their separations are judged too.
pub fn judge_3d_among(w: &Wire, stations: &[BoreStation], obstacles: &Obstacles) -> Judge3d {
    let mut why = Vec::new();
    let required = w.toml.constraints.clearance_m;
    let c =
        measure::clearance(stations, &w.site.hull, w.hole_radius_m).expect("a run has stations");
    if c.clearance_m < required {
        why.push(format!(
            "3D clearance {:.3} m < required {:.3} m (short by {:.3} m) at (north {:.3}, east \
             {:.3}, depth {:.3}) m, near hull triangle {}",
            c.clearance_m,
            required,
            required - c.clearance_m,
            c.centreline_m.x,
            c.centreline_m.y,
            c.centreline_m.z,
            c.triangle
        ));
    }
    let fp = w.site.hull.mesh().footprint();
    let exit = measure::exit(stations, &w.site.mudline, &fp);
    let (exit_point, exit_md, exit_error) = match &exit {
        Ok(x) => {
            let d = ((x.position_m.x - w.exit_m.x).powi(2) + (x.position_m.y - w.exit_m.y).powi(2))
                .sqrt();
            if d > w.toml.exit.tolerance_m {
                why.push(format!(
                    "exit miss {d:.3} m > tolerance {:.3} m",
                    w.toml.exit.tolerance_m
                ));
            }
            (Some(x.position_m.into()), Some(x.md_m), Some(d))
        }
        Err(e) => {
            why.push(format!("no exit through the mudline beyond the hull: {e}"));
            (None, None, None)
        }
    };
    let until = exit_md.unwrap_or(f64::INFINITY);
    let above = match measure::first_above_mudline(stations, &w.site.mudline, until) {
        Ok(a) => a,
        Err(e) => {
            why.push(format!("the mudline is not known along the bore: {e}"));
            None
        }
    };
    if let Some(a) = &above {
        why.push(format!(
            "the bit leaves the soil before the exit: {:.3} m above the mudline at MD {:.3} m",
            a.height_m, a.md_m
        ));
    }
    Judge3d {
        clearance_m: c.clearance_m,
        clearance_at_m: c.centreline_m.into(),
        hull_point_m: c.mesh_m.into(),
        hull_triangle: c.triangle,
        exit_point_m: exit_point,
        exit_md_m: exit_md,
        exit_error_m: exit_error,
        in_soil: above.is_none(),
        above_mudline_at_m: above.map(|a| a.position_m.into()),
        separations: separations(stations, obstacles, &mut why),
        violations: why,
    }
}
