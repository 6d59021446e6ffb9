//! Planning a wire under a hull mesh (`mudpen plan WIRE.toml`).
//!
//! **Method.** The existing 2D planner ([`mudpen_core::planner`]) is given a conservative
//! view of the site, and its choice is judged in 3D:
//! 1. the site is moved into the **wire frame**: the entry at the origin (north, east), +north
//!    along the wire's azimuth, depths shifted so that the mudline at the entry is at 0;
//! 2. the hull's **profile** along the wire: for each 0.25 m of the wire's length, the deepest
//!    point of the mesh within a band of ±(clearance + hole radius + margin) of the wire's
//!    vertical plane (each triangle clipped to the band and the bin, so a facet wider than the
//!    band counts too), joined so that the polyline is never above any bin's deepest point;
//! 3. the planner's clearance is the required clearance plus the hole radius plus the margin,
//!    and the bore lies under the **mudline** resampled into the wire frame on a 0.5 m grid
//!    ([`ValidWreckSpec::with_mudline`]);
//! 4. the chosen schedule's dense run is moved back into the site frame and **judged in 3D**
//!    with [`mudpen_core::site::measure`]: the exact clearance to the mesh minus the hole
//!    radius, the bit in the soil up to the exit, the exit through the mudline beyond the
//!    hull's footprint within the tolerance, with the 2D run's bend, stage and propulsion
//!    checks (a rigid motion keeps them). The plan is feasible only if the 3D judge says so;
//!    otherwise it is planned again with the margin doubled, up to [`ATTEMPTS`] times. The run
//!    judged is the replay of the schedule as `schedule.csv` commands it, so that
//!    `mudpen bore` gives the same files.
//!
//! **Earlier bores** ([`Obstacles`], a lifting job's anti-collision): the 3D judge measures the
//! least centre-to-centre distance to each ([`mudpen_core::site::separation`]) and fails a bore
//! closer than the separation. The planner is steered beneath an earlier bore that comes within
//! the separation of the wire's vertical plane under the hull: each such point p of it, at
//! sideways offset y, keeps the profile at least `p.z + sqrt(S² − y² − dx²)` less the planner's
//! clearance deep over |dx| < sqrt(S² − y²). Bores of a lift that lie side by side further apart
//! than S never enter the profile. A proof of infeasibility with an earlier bore in the profile
//! holds for passing beneath it only; the verdict says so.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use mudpen_core::bore::BoreStage;
use mudpen_core::bore::{BoreRun, BoreStation};
use mudpen_core::params::BitConstants;
use mudpen_core::planner::{commanded, BoreReport, HullProfile, ValidWreckSpec};
use mudpen_core::site::grid::{Grid, GridSpec, Mudline, ValidMudline};
use mudpen_core::site::horizon::LayerHorizons;
use mudpen_core::site::mesh::{Corridor, Mesh};
use mudpen_core::site::SiteError;
use mudpen_core::soil::Layer;
use nalgebra::{Rotation3, Vector3};

pub use super::judge::{judge_3d, judge_3d_among, Judge3d, Obstacle, Obstacles, Separation};
use super::schema::Wire;
use crate::config::{ConstantsToml, ScenarioError};
use crate::wreck::{EntryToml, ExitToml, HullToml, WreckToml};

/// How many times a plan that fails the 3D judge is planned again with a doubled margin.
pub const ATTEMPTS: usize = 4;
/// Bin length of the hull profile along the wire, m.
pub const PROFILE_BIN_M: f64 = 0.25;
/// Cell of the mudline resampled into the wire frame, m.
pub const WIRE_GRID_CELL_M: f64 = 0.5;

/// The rigid map between the site frame and the wire frame.
#[derive(Debug, Clone, Copy)]
pub struct WireFrame {
    /// The entry's (north, east) and the mudline's depth there, m.
    pub origin_m: Vector3<f64>,
    /// The wire's azimuth, rad.
    pub azimuth_rad: f64,
}

impl WireFrame {
    fn rot(&self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.azimuth_rad)
    }
    /// A site point in the wire frame.
    pub fn to_wire(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot().inverse() * (p - self.origin_m)
    }
    /// A wire-frame point in the site frame.
    pub fn to_site(&self, q: &Vector3<f64>) -> Vector3<f64> {
        self.rot() * q + self.origin_m
    }
    /// A wire-frame direction in the site frame.
    pub fn dir_to_site(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rot() * v
    }
}

/// A seabed other than the site's, for a plan ([`plan_wire_with`]): the bit constants and
/// the layers below the mudline, as the core's wire-frame job has them.
#[derive(Debug, Clone, Copy)]
pub struct SeabedOverride<'a> {
    /// The bit constants.
    pub constants: &'a BitConstants,
    /// The layers.
    pub layers: &'a [Layer],
}

/// A wire planned (or a schedule replayed) under its site.
#[derive(Debug, Clone)]
pub struct SitePlan {
    /// The 2D job of the last attempt (wire frame).
    pub spec: ValidWreckSpec,
    /// The 2D assessment of the chosen schedule's dense run (wire frame).
    pub report: BoreReport,
    /// Candidate schedules the last attempt simulated (0 for a replay).
    pub candidates: usize,
    /// The wire frame.
    pub frame: WireFrame,
    /// The dense run's stations in the site frame.
    pub stations: Vec<BoreStation>,
    /// The 3D judge.
    pub judge: Judge3d,
    /// Feasible: the 2D plan's constraints and the 3D judge both hold.
    pub feasible: bool,
    /// The margin of each attempt, m.
    pub margins_m: Vec<f64>,
    /// Wall time of the whole planning, s.
    pub planning_time_s: f64,
}

/// The deepest point of a polygon's vertices.
fn deepest(poly: &[Vector3<f64>]) -> Option<f64> {
    poly.iter().map(|p| p.z).reduce(f64::max)
}

/// Clips a convex polygon to the half-space `f(p) <= 0` (Sutherland-Hodgman; `f` affine).
fn clip(poly: &[Vector3<f64>], f: impl Fn(&Vector3<f64>) -> f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (fa, fb) = (f(&a), f(&b));
        if fa <= 0.0 {
            out.push(a);
        }
        if (fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0) {
            out.push(a + (b - a) * (fa / (fa - fb)));
        }
    }
    out
}

/// The hull's conservative profile along the wire (see the module doc), in the wire frame;
/// `None` when no part of the hull lies in the band.
pub fn wire_profile(wire_mesh: &[[Vector3<f64>; 3]], band_m: f64) -> Option<HullProfile> {
    let mut bins: std::collections::BTreeMap<i64, f64> = Default::default();
    for tri in wire_mesh {
        let band = clip(&clip(tri, |p| p.y - band_m), |p| -band_m - p.y);
        if band.is_empty() {
            continue;
        }
        let lo = band.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
        let hi = band.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
        for k in (lo / PROFILE_BIN_M).floor() as i64..=(hi / PROFILE_BIN_M).floor() as i64 {
            let (a, b) = (k as f64 * PROFILE_BIN_M, (k + 1) as f64 * PROFILE_BIN_M);
            let cell = clip(&clip(&band, |p| a - p.x), |p| p.x - b);
            if let Some(z) = deepest(&cell) {
                let e = bins.entry(k).or_insert(f64::NEG_INFINITY);
                *e = e.max(z);
            }
        }
    }
    let (&k0, _) = bins.iter().next()?;
    let (&k1, _) = bins.iter().next_back()?;
    let at = |k: i64| bins.get(&k).copied();
    let mut points = Vec::new();
    // a point at every bin edge, the deeper of the two bins beside it: the polyline is at or
    // below every bin's deepest point (a gap is bridged by its neighbours)
    for k in k0..=k1 + 1 {
        let z = match (at(k - 1), at(k)) {
            (Some(a), Some(b)) => a.max(b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => continue,
        };
        points.push((k as f64 * PROFILE_BIN_M, z));
    }
    Some(HullProfile { points })
}

/// The site's mudline and layer horizons in the wire frame ([`wire_frame_mudline`]).
#[derive(Debug, Clone)]
struct WireGround {
    /// The mudline, depths less the entry's mudline depth.
    mudline: ValidMudline,
    /// The layers' horizons, depths less the same; empty when the layers follow the mudline.
    horizons: LayerHorizons,
}

/// `grid` (a surface of depths below the site's datum) resampled into the wire frame (depths
/// less the entry's mudline depth), over north [`n0`, `n1`] × east [−`half_width`,
/// `half_width`] of the wire frame; an error names `what` and `file` and what the grid lacks
/// there.
fn wire_resampled(
    grid: &Grid,
    frame: &WireFrame,
    what: &str,
    file: &std::path::Path,
    n0: f64,
    n1: f64,
    half_width: f64,
) -> Result<ValidMudline> {
    let cell = WIRE_GRID_CELL_M;
    let depth = |q: Vector3<f64>| {
        let p = frame.to_site(&q);
        grid.depth_at(p.x, p.y).with_context(|| {
            format!(
                "{}: the {what} must cover the bore's corridor (±{half_width:.1} m \
                 about the wire: constraints.clearance_m + wire.hole_radius_m + the largest \
                 band margin + {WIRE_GRID_SIDE_M} m; from {:.1} m before the entry to \
                 {n1:.1} m along it: 20 m past the farther of the exit target (exit.north_m, \
                 exit.east_m) and the hull as site.pose places it)",
                file.display(),
                -n0
            )
        })
    };
    // the corridor's corners first: a corridor the grid cannot cover (a hull placed far off
    // the survey) is refused before its lattice is allocated
    for (x, y) in [
        (n0, -half_width),
        (n1, -half_width),
        (n0, half_width),
        (n1, half_width),
    ] {
        depth(Vector3::new(x, y, 0.0))?;
    }
    let rows = ((n1 - n0) / cell).ceil() as usize + 1;
    let cols = (2.0 * half_width / cell).ceil() as usize + 1;
    let mut values = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            let q = Vector3::new(n0 + r as f64 * cell, -half_width + c as f64 * cell, 0.0);
            values.push(depth(q)? - frame.origin_m.z);
        }
    }
    let g = Grid::new(GridSpec {
        origin_east_m: -half_width,
        origin_north_m: n0,
        cell_east_m: cell,
        cell_north_m: cell,
        rows,
        cols,
        values,
    })?;
    Ok(ValidMudline::new(Mudline::Grid(Arc::new(g)))?)
}

/// The site's mudline and horizons resampled into the wire frame over north [`n0`, `n1`] ×
/// east [−`half_width`, `half_width`] of it (see [`wire_resampled`]).
fn wire_ground(
    w: &Wire,
    frame: &WireFrame,
    n0: f64,
    n1: f64,
    half_width: f64,
) -> Result<WireGround> {
    let mudline = match &w.site.mudline {
        Mudline::Flat { .. } => ValidMudline::default(),
        Mudline::Grid(g) => {
            let file = w.site.grid_path.as_deref().unwrap_or(w.site.path.as_path());
            wire_resampled(g, frame, "mudline grid", file, n0, n1, half_width)?
        }
    };
    let mut tops = Vec::with_capacity(w.site.horizons.len());
    for (i, h) in w.site.horizons.iter().enumerate() {
        tops.push(match h {
            None => None,
            Some(h) => {
                let what = format!("horizon grid of seabed.layers[{i}]");
                Some(wire_resampled(
                    &h.grid, frame, &what, &h.path, n0, n1, half_width,
                )?)
            }
        });
    }
    Ok(WireGround {
        mudline,
        horizons: LayerHorizons::new(tops),
    })
}

/// Checks that the layers' tops do not cross at any node of the wire frame's grid of the
/// horizons (where the bore can go): between nodes every top below the mudline is the
/// bilinear blend of its values at the cell's nodes, so their order at the nodes holds
/// everywhere. The error names the site file, the two layers and the point (site frame).
fn check_horizons(
    w: &Wire,
    frame: &WireFrame,
    ground: &WireGround,
    layers: &[Layer],
) -> Result<()> {
    let h = &ground.horizons;
    if !h.any() {
        return Ok(());
    }
    if h.len() != layers.len() {
        anyhow::bail!(
            "{}: seabed.layers: {} layers for {} horizon entries: a seabed drawn for the wire \
             must keep the site's layers",
            w.site.path.display(),
            layers.len(),
            h.len()
        );
    }
    let Some(Mudline::Grid(g)) = h.tops().iter().flatten().next().map(|m| m.mudline()) else {
        return Ok(());
    };
    let s = g.spec();
    for r in 0..s.rows {
        for c in 0..s.cols {
            let (n, e) = g.node_position(r, c);
            if let Some(x) = h.crossing_at(layers, &ground.mudline, n, e) {
                let p = frame.to_site(&Vector3::new(n, e, 0.0));
                anyhow::bail!(
                    "{}: seabed.layers[{}] and seabed.layers[{}] cross at (north {:.3}, east \
                     {:.3}) m: the top of layer {} is {:.3} m below the mudline there, above \
                     the top of layer {} at {:.3} m; expected each layer's top at or below the \
                     one before",
                    w.site.path.display(),
                    x.upper,
                    x.lower,
                    p.x,
                    p.y,
                    x.lower,
                    x.lower_top_m,
                    x.upper,
                    x.upper_top_m
                );
            }
        }
    }
    Ok(())
}

/// The 2D job in the wire frame with the clearance margin `margin_m`.
fn wire_job(
    w: &Wire,
    frame: &WireFrame,
    ground: &WireGround,
    margin_m: f64,
    obstacles: &Obstacles,
    seabed: Option<SeabedOverride>,
) -> Result<ValidWreckSpec> {
    let t = &w.toml;
    let c = t.constraints.clearance_m.max(0.0);
    let band = c + w.hole_radius_m + margin_m;
    let tris: Vec<[Vector3<f64>; 3]> = (0..w.site.hull.mesh().triangles().len())
        .map(|i| w.site.hull.mesh().triangle(i).map(|p| frame.to_wire(&p)))
        .collect();
    let hull = wire_profile(&tris, band).with_context(|| {
        let (e, p) = (&t.entry, &w.site.pose);
        format!(
            "{}: the hull does not come within {band:.2} m of the wire's vertical plane: \
             the wire (entry.north_m = {}, entry.east_m = {}, entry.azimuth_deg = {}) does not \
             pass under the hull as {} places it (site.pose.north_m = {}, site.pose.east_m = \
             {}, site.pose.heading_deg = {:.3})",
            w.path.display(),
            e.north_m,
            e.east_m,
            e.azimuth_deg,
            w.site.path.display(),
            p.position_m.x,
            p.position_m.y,
            p.heading_rad.to_degrees()
        )
    })?;
    let hull = keep_beneath(hull, obstacles, frame, band);
    let exit_w = frame.to_wire(&w.exit_m);
    let profile: Vec<Vec<f64>> = hull.points.iter().map(|&(n, z)| vec![n, z]).collect();
    let wreck = WreckToml {
        title: t.title.clone(),
        constants: t.constants.clone(),
        bit: t.bit.clone(),
        plate: t.plate.clone(),
        soils: w.site.soils.clone(),
        seabed: w.site.seabed.clone(),
        hull: HullToml {
            kind: None,
            centre_north_m: None,
            beam_m: None,
            keel_tvd_m: None,
            bilge_radius_m: None,
            profile: Some(profile),
        },
        entry: EntryToml {
            north_m: Some(0.0),
            east_m: Some(0.0),
            tvd_m: Some(w.entry_below_mudline_m),
            inclination_deg: t.entry.inclination_deg,
            azimuth_deg: Some(0.0),
        },
        exit: ExitToml {
            kind: None,
            north_m: exit_w.x,
            east_m: Some(exit_w.y),
            tvd_m: None,
            tolerance_m: t.exit.tolerance_m,
        },
        constraints: t.constraints.clone(),
        search: t.search.clone(),
        solver: t.solver.clone(),
        bore: t.bore.clone(),
    };
    let base = crate::config::base_dir_of(&w.path);
    let included = ConstantsToml::load_optional(t.constants.as_ref(), Some(base))
        .with_context(|| w.path.display().to_string())?;
    let scenario = wreck
        .to_wreck_with(included.as_ref())
        .map_err(|e| wire_key_error(e, w))?;
    let mut spec = scenario.spec.into_inner();
    spec.clearance_m = c + w.hole_radius_m + margin_m;
    if let Some(sb) = seabed {
        spec.bore.constants = *sb.constants;
        spec.bore.layers = sb.layers.to_vec();
    }
    // the exit target's depth in the wire frame: on the mudline
    spec.exit_m.z = exit_w.z;
    check_horizons(w, frame, ground, &spec.bore.layers)?;
    let valid =
        ValidWreckSpec::new(spec).map_err(|e| anyhow::anyhow!("{}: {e}", w.path.display()))?;
    let valid = valid
        .with_mudline(ground.mudline.clone())
        .map_err(|e| anyhow::anyhow!("{}: {e}", w.path.display()))?;
    if !ground.horizons.any() {
        return Ok(valid);
    }
    valid
        .with_horizons(ground.horizons.clone())
        .map_err(|e| anyhow::anyhow!("{}: {e}", w.path.display()))
}

/// The profile deepened beneath every earlier bore that comes within the separation of the
/// wire's plane (see the module doc); `clearance_m` is the planner's clearance below the
/// profile.
fn keep_beneath(
    hull: HullProfile,
    obstacles: &Obstacles,
    frame: &WireFrame,
    clearance_m: f64,
) -> HullProfile {
    let mut near = Vec::new();
    for b in &obstacles.bores {
        let s = b.separation_m.unwrap_or(obstacles.separation_m);
        for pair in b.stations.windows(2) {
            let (p, q) = (
                frame.to_wire(&pair[0].position_m),
                frame.to_wire(&pair[1].position_m),
            );
            let n = ((q - p).norm() / (0.5 * PROFILE_BIN_M)).ceil().max(1.0) as usize;
            near.extend(
                (0..=n)
                    .map(|k| (p + (q - p) * (k as f64 / n as f64), s))
                    .filter(|(v, s)| v.y.abs() < *s),
            );
        }
    }
    if near.is_empty() {
        return hull;
    }
    let points = hull
        .points
        .iter()
        .map(|&(x, z)| {
            let need = near
                .iter()
                .filter_map(|(p, s)| {
                    let r2 = s * s - p.y * p.y - (x - p.x) * (x - p.x);
                    (r2 > 0.0).then(|| p.z + r2.sqrt() - clearance_m)
                })
                .fold(z, f64::max);
            (x, need)
        })
        .collect();
    HullProfile { points }
}

/// An error of the shared tables (`[constants]`, `[bit]`, `[plate]`, `[constraints]`,
/// `[search]`, `[solver]`, `[bore]`, `[seabed]`), with the wire file's name. The entry and
/// exit were checked in the site frame before ([`super::load_wire`]).
fn wire_key_error(e: ScenarioError, w: &Wire) -> anyhow::Error {
    let key = e.key_path().to_owned();
    let e = anyhow::Error::new(e);
    // the 2D job's entry and exit are the wire's seen along it: say which keys made them
    let e = if key.starts_with("exit") || key.starts_with("entry") {
        let (t, x) = (&w.toml.entry, &w.toml.exit);
        e.context(format!(
            "{key} of the wire frame, from entry.north_m = {}, entry.east_m = {}, \
             entry.azimuth_deg = {}, exit.north_m = {}, exit.east_m = {}",
            t.north_m, t.east_m, t.azimuth_deg, x.north_m, x.east_m
        ))
    } else {
        e
    };
    e.context(w.path.display().to_string())
}

/// The run's stations moved into the site frame.
pub fn site_stations(run: &BoreRun, frame: &WireFrame) -> Vec<BoreStation> {
    stations_to_site(&run.stations, frame)
}

/// Wire-frame stations moved into the site frame.
pub fn stations_to_site(stations: &[BoreStation], frame: &WireFrame) -> Vec<BoreStation> {
    stations
        .iter()
        .map(|s| BoreStation {
            position_m: frame.to_site(&s.position_m),
            tangent: frame.dir_to_site(&s.tangent),
            axis: frame.dir_to_site(&s.axis),
            ..*s
        })
        .collect()
}

/// Half the width of the mudline resampled into the wire frame, m, beyond the band: the
/// bore drifts sideways by far less than this.
pub const WIRE_GRID_SIDE_M: f64 = 10.0;

/// The wire frame of `w`.
pub fn wire_frame(w: &Wire) -> WireFrame {
    WireFrame {
        origin_m: Vector3::new(
            w.entry_m.x,
            w.entry_m.y,
            w.entry_m.z - w.entry_below_mudline_m,
        ),
        azimuth_rad: w.azimuth_rad,
    }
}

/// The mudline and the layers' horizons in the wire frame, over the same region whatever the margin (so a replay
/// runs under the mudline its plan ran under): from 20 m before the entry to 20 m past the
/// farther of the exit and the hull, and ±(clearance + hole radius + the largest margin +
/// [`WIRE_GRID_SIDE_M`]) about the wire.
fn wire_frame_mudline(w: &Wire, frame: &WireFrame) -> Result<WireGround> {
    let far = w
        .site
        .hull
        .mesh()
        .vertices()
        .iter()
        .map(|v| frame.to_wire(v).x)
        .fold(frame.to_wire(&w.exit_m).x, f64::max);
    let largest = w.band_margin_m.max(0.25) * 2f64.powi(ATTEMPTS as i32 - 1);
    let half =
        w.toml.constraints.clearance_m.max(0.0) + w.hole_radius_m + largest + WIRE_GRID_SIDE_M;
    wire_ground(w, frame, -20.0, far + 20.0, half)
}

/// Checks that the hull mesh is closed where the wire passes: no boundary edge within the
/// largest band of the wire's vertical plane, between the entry and the exit, at the hull's
/// depths ([`Mesh::check_closed_near`] on the mesh in the wire frame). A mesh closed
/// everywhere (known since it was indexed) has no boundary edge there: it is not checked again.
fn check_closed_under_wire(w: &Wire, frame: &WireFrame) -> Result<()> {
    if w.site.hull.is_closed() {
        return Ok(());
    }
    let mesh = w.site.hull.mesh();
    let vertices = mesh.vertices().iter().map(|v| frame.to_wire(v)).collect();
    let wired = Mesh::new(vertices, mesh.triangles().to_vec())?;
    let (lo, hi) = wired.bounding_box();
    let largest = w.band_margin_m.max(0.25) * 2f64.powi(ATTEMPTS as i32 - 1);
    let band = w.toml.constraints.clearance_m.max(0.0) + w.hole_radius_m + largest;
    let corridor = Corridor::Box {
        min_m: Vector3::new(0.0, -band, lo.z - 1.0),
        max_m: Vector3::new(frame.to_wire(&w.exit_m).x, band, hi.z + 1.0),
    };
    // the edge's position is reported in the site frame, as the survey has it
    let site_frame = |e: SiteError| match e {
        SiteError::OpenInCorridor {
            a,
            b,
            boundary_edges,
            ..
        } => {
            let p = mesh.vertices()[a as usize];
            SiteError::OpenInCorridor {
                a,
                b,
                at_m: [p.x, p.y, p.z],
                boundary_edges,
            }
        }
        e => e,
    };
    wired
        .check_closed_near(&corridor)
        .map_err(site_frame)
        .with_context(|| {
            format!(
                "{}: site.hull = \"{}\"",
                w.site.path.display(),
                w.site.hull_file
            )
        })
}

/// Plans `w` under its site (see the module doc). Pure: no I/O. An infeasible plan is a value.
pub fn plan_wire(w: &Wire) -> Result<SitePlan> {
    plan_wire_among(w, &Obstacles::default())
}

/// [`plan_wire`] keeping clear of earlier bores (see the module doc).
pub fn plan_wire_among(w: &Wire, obstacles: &Obstacles) -> Result<SitePlan> {
    plan_wire_with(w, obstacles, None)
}

/// [`plan_wire_among`] on a seabed other than the site's (a seabed learnt on the job, or one
/// drawn for an ensemble): `seabed` replaces the wire-frame job's bit constants and layers.
pub fn plan_wire_with(
    w: &Wire,
    obstacles: &Obstacles,
    seabed: Option<SeabedOverride>,
) -> Result<SitePlan> {
    let t0 = Instant::now();
    let frame = wire_frame(w);
    check_closed_under_wire(w, &frame)?;
    let mudline = wire_frame_mudline(w, &frame)?;
    let mut margins = Vec::new();
    let mut margin = w.band_margin_m;
    loop {
        margins.push(margin);
        let plan = attempt(w, &frame, &mudline, margin, obstacles, seabed)?;
        // a plan the 2D planner finds infeasible is not retried: a larger margin only makes
        // its job harder
        if plan.feasible || !plan.report.feasible || margins.len() == ATTEMPTS {
            return Ok(SitePlan {
                margins_m: margins,
                planning_time_s: t0.elapsed().as_secs_f64(),
                ..plan
            });
        }
        margin = (2.0 * margin).max(0.25);
    }
}

/// The wire-frame 2D job of `w` with its own margin, no earlier bores and the site's seabed,
/// unplanned: what its seabed and constants are in the core's terms.
pub fn wire_spec(w: &Wire) -> Result<ValidWreckSpec> {
    let frame = wire_frame(w);
    check_closed_under_wire(w, &frame)?;
    let mudline = wire_frame_mudline(w, &frame)?;
    wire_job(
        w,
        &frame,
        &mudline,
        w.band_margin_m,
        &Obstacles::default(),
        None,
    )
}

/// One attempt of [`plan_wire`] alone (no earlier bores, the site's seabed): `w` planned with
/// the clearance margin `margin_m` and its choice judged in 3D (`margins_m` is
/// `[margin_m]`), as [`plan_wire`]'s attempt with that margin is.
pub fn plan_attempt(w: &Wire, margin_m: f64) -> Result<SitePlan> {
    let t0 = Instant::now();
    let frame = wire_frame(w);
    check_closed_under_wire(w, &frame)?;
    let mudline = wire_frame_mudline(w, &frame)?;
    let plan = attempt(w, &frame, &mudline, margin_m, &Obstacles::default(), None)?;
    Ok(SitePlan {
        planning_time_s: t0.elapsed().as_secs_f64(),
        ..plan
    })
}

/// Plans `w` in the wire frame with the margin `margin_m` among `obstacles` on `seabed`
/// ([`plan_wire_with`]) and judges its choice in 3D.
fn attempt(
    w: &Wire,
    frame: &WireFrame,
    mudline: &WireGround,
    margin_m: f64,
    obstacles: &Obstacles,
    seabed: Option<SeabedOverride>,
) -> Result<SitePlan> {
    let t0 = Instant::now();
    let spec = wire_job(w, frame, mudline, margin_m, obstacles, seabed)?;
    let plan = spec
        .plan()
        .with_context(|| format!("planning {}", w.path.display()))?;
    // the run judged and written is the commanded schedule's (a drill cut at the mudline
    // commanded to the next millimetre past the cut), so that `mudpen bore` replaying
    // `schedule.csv` gives these files byte for byte
    let commanded: Vec<BoreStage> = plan.report.run.stages.iter().map(commanded).collect();
    let report = spec
        .replay(&commanded)
        .with_context(|| format!("simulating the plan of {}", w.path.display()))?;
    let stations = site_stations(&report.run, frame);
    let judge = judge_3d_among(w, &stations, obstacles);
    let feasible = report.feasible && judge.violations.is_empty();
    Ok(SitePlan {
        spec,
        report,
        candidates: plan.candidates,
        frame: *frame,
        stations,
        judge,
        feasible,
        margins_m: vec![margin_m],
        planning_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// Replays `schedule` for `w` under its site (the wire frame's job with the wire's own
/// margin, [`ValidWreckSpec::replay`]) and judges it in 3D as [`plan_wire`] does. Pure.
pub fn replay_wire(w: &Wire, schedule: &[BoreStage]) -> Result<SitePlan> {
    let t0 = Instant::now();
    let frame = wire_frame(w);
    check_closed_under_wire(w, &frame)?;
    let mudline = wire_frame_mudline(w, &frame)?;
    let spec = wire_job(
        w,
        &frame,
        &mudline,
        w.band_margin_m,
        &Obstacles::default(),
        None,
    )?;
    let report = spec
        .replay(schedule)
        .with_context(|| format!("simulating the schedule for {}", w.path.display()))?;
    let stations = site_stations(&report.run, &frame);
    let judge = judge_3d(w, &stations);
    let feasible = report.feasible && judge.violations.is_empty();
    Ok(SitePlan {
        spec,
        report,
        candidates: 0,
        frame,
        stations,
        judge,
        feasible,
        margins_m: vec![w.band_margin_m],
        planning_time_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::{wire_profile, WireFrame, PROFILE_BIN_M};
    use nalgebra::Vector3;

    /// A facet far wider than the band, sloping down across the wire (deeper to +east) and
    /// along it: the profile is at or below the facet everywhere in the band, and no deeper
    /// than the facet's deepest point in the band's bins.
    #[test]
    fn the_profile_is_never_shallower_than_the_mesh_in_the_band() {
        let z = |x: f64, y: f64| 2.0 + 0.1 * x + 0.3 * y;
        let corner = |x: f64, y: f64| Vector3::new(x, y, z(x, y));
        let tri = [corner(-50.0, -40.0), corner(60.0, -40.0), corner(5.0, 60.0)];
        let band = 1.5;
        let p = wire_profile(&[tri], band).unwrap();
        for k in 0..200 {
            let x = 0.1 * k as f64;
            let Some(b) = p.bottom_at(x) else { continue };
            // the deepest point of the facet in the band at this x is at y = +band
            assert!(
                b >= z(x, band) - 1e-9,
                "x {x}: profile {b} above the mesh {}",
                z(x, band)
            );
            assert!(
                b <= z(x + 2.0 * PROFILE_BIN_M, band) + 1e-9,
                "x {x}: profile {b} too deep"
            );
        }
        assert!(wire_profile(&[tri.map(|v| v + Vector3::new(0.0, 100.0, 0.0))], band).is_none());
    }

    #[test]
    fn the_wire_frame_puts_the_azimuth_along_north_and_round_trips() {
        let f = WireFrame {
            origin_m: Vector3::new(10.0, 20.0, 5.0),
            azimuth_rad: 120f64.to_radians(),
        };
        let ahead = Vector3::new(
            10.0 + 120f64.to_radians().cos(),
            20.0 + 120f64.to_radians().sin(),
            5.0,
        );
        assert!((f.to_wire(&ahead) - Vector3::x()).norm() < 1e-12);
        let p = Vector3::new(3.0, -4.0, 7.0);
        assert!((f.to_site(&f.to_wire(&p)) - p).norm() < 1e-12);
    }
}
