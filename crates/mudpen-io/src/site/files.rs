//! The files of `mudpen plan WIRE.toml`, rendered in memory and then written atomically:
//! `plan.json` (the verdict with the 3D measures), `schedule.csv`, `path.csv` in the site
//! frame, `hull.stl` (the placed mesh), `profile.csv` (the planner's 2D profile, wire frame),
//! `mudline.asc`, `view.html`, `scene.glb` and `plots/profile.svg`, `plots/plan_view.svg`.

use std::path::Path;

use anyhow::{Context, Result};
use mudpen_core::site::grid::{GridSpec, Mudline};
use serde::Serialize;

use super::figures::{site_plan_view_svg, site_profile_svg};
use super::plan::SitePlan;
use super::readers::{asc_text, stl_bytes};
use super::schema::{Site, Wire};
use crate::output::json_bytes_with;
use crate::site_view::{
    scene_glb, scene_html, ColourMap, Marker, Rgba, Scene, SceneLine, SceneMesh,
};
use crate::wreck::{hull_csv, path_csv, schedule_csv, WreckFiles};
use mudpen_core::bore::BoreStation;

/// `plan.json` of a wire.
#[derive(Debug, Clone, Serialize)]
pub struct SitePlanJson {
    /// `"plan"` or `"bore"`.
    pub command: &'static str,
    /// The wire file's title.
    pub title: Option<String>,
    /// Feasible: the 2D plan's constraints and the 3D judge both hold.
    pub feasible: bool,
    /// Why, in words.
    pub reason: String,
    /// The 2D planner's verdict on its profile (wire frame).
    pub feasible_2d: bool,
    /// The 2D planner's reason.
    pub reason_2d: String,
    /// Number of stages.
    pub stages: usize,
    /// Bore length, m.
    pub bore_length_m: f64,
    /// Required 3D clearance (from the hole's wall), m.
    pub clearance_required_m: f64,
    /// The hole radius, m.
    pub hole_radius_m: f64,
    /// The smallest 3D clearance: distance from the centreline to the mesh less the hole
    /// radius, m.
    pub clearance_min_m: f64,
    /// The centreline's point of smallest clearance (north, east, depth below datum), m.
    pub clearance_min_at_m: [f64; 3],
    /// The closest point on the hull, m.
    pub hull_point_m: [f64; 3],
    /// The index (0-based, in `hull.stl` order) of the hull triangle it lies on.
    pub hull_triangle: usize,
    /// The exit through the mudline beyond the hull's footprint, m; `null` if none.
    pub exit_point_m: Option<[f64; 3]>,
    /// MD of the exit, m.
    pub exit_md_m: Option<f64>,
    /// The exit target (north, east, mudline depth), m.
    pub exit_target_m: [f64; 3],
    /// Horizontal miss of the target, m.
    pub exit_error_m: Option<f64>,
    /// Exit tolerance, m.
    pub exit_tolerance_m: f64,
    /// Whether the bit stays in the soil from the entry to the exit.
    pub in_soil: bool,
    /// The bend radius the bore needs, m (`null`: straight).
    pub tightest_radius_m: Option<f64>,
    /// Minimum bend radius allowed, m.
    pub min_bend_radius_m: f64,
    /// The datum depths are below.
    pub datum: String,
    /// The margin of each attempt, m (the last one made this plan).
    pub band_margins_m: Vec<f64>,
    /// Candidate schedules simulated by the last attempt.
    pub candidates: usize,
    /// Wall time, s (not part of any comparison).
    pub planning_time_s: f64,
}

impl SitePlanJson {
    /// The keys that are `null` when absent: an infeasible bore may have no exit, a straight
    /// one no bend radius, a file no title.
    pub const NULLABLE: [&'static str; 5] = [
        "title",
        "exit_point_m",
        "exit_md_m",
        "exit_error_m",
        "tightest_radius_m",
    ];

    /// The JSON of a planned wire.
    pub fn new(command: &'static str, w: &Wire, p: &SitePlan) -> Self {
        let r = &p.report;
        let j = &p.judge;
        let reason = if p.feasible {
            format!(
                "feasible: {} stages; 3D clearance {:.3} m (required {:.3} m), exit miss {:.3} m",
                r.schedule.len(),
                j.clearance_m,
                w.toml.constraints.clearance_m,
                j.exit_error_m.unwrap_or(f64::NAN)
            )
        } else {
            let mut why = j.violations.clone();
            if !r.feasible {
                why.insert(0, format!("2D plan: {}", r.reason));
            }
            format!("infeasible: {}", why.join("; "))
        };
        Self {
            command,
            title: w.toml.title.clone(),
            feasible: p.feasible,
            reason,
            feasible_2d: r.feasible,
            reason_2d: r.reason.clone(),
            stages: r.schedule.len(),
            bore_length_m: r.bore_length_m,
            clearance_required_m: w.toml.constraints.clearance_m,
            hole_radius_m: w.hole_radius_m,
            clearance_min_m: j.clearance_m,
            clearance_min_at_m: j.clearance_at_m,
            hull_point_m: j.hull_point_m,
            hull_triangle: j.hull_triangle,
            exit_point_m: j.exit_point_m,
            exit_md_m: j.exit_md_m,
            exit_target_m: w.exit_m.into(),
            exit_error_m: j.exit_error_m,
            exit_tolerance_m: w.toml.exit.tolerance_m,
            in_soil: j.in_soil,
            tightest_radius_m: r
                .tightest_radius_m
                .is_finite()
                .then_some(r.tightest_radius_m),
            min_bend_radius_m: w.toml.constraints.min_bend_radius_m,
            datum: w.site.datum.clone(),
            band_margins_m: p.margins_m.clone(),
            candidates: p.candidates,
            planning_time_s: p.planning_time_s,
        }
    }
}

/// The mudline as a grid for `mudline.asc`: the site's grid, or for a flat mudline a 2 × 2
/// grid over the hull's footprint and the bore, 10 m wider each side.
pub(crate) fn mudline_grid<'a>(
    site: &Site,
    bores: impl IntoIterator<Item = &'a [BoreStation]>,
) -> GridSpec {
    match &site.mudline {
        Mudline::Grid(g) => g.spec().clone(),
        Mudline::Flat { depth_m } => {
            let bore_points = bores
                .into_iter()
                .flat_map(|s| s.iter().map(|s| &s.position_m));
            let pts = site.hull.mesh().vertices().iter().chain(bore_points);
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for v in pts {
                lo = [lo[0].min(v.x), lo[1].min(v.y)];
                hi = [hi[0].max(v.x), hi[1].max(v.y)];
            }
            let cell = (hi[0] - lo[0]).max(hi[1] - lo[1]) + 20.0;
            GridSpec {
                origin_east_m: lo[1] - 10.0,
                origin_north_m: lo[0] - 10.0,
                cell_east_m: cell,
                cell_north_m: cell,
                rows: 2,
                cols: 2,
                values: vec![*depth_m; 4],
            }
        }
    }
}

/// The horizontal box the view shows: the hull's and the bores' extent, [`VIEW_BORDER_M`]
/// wider each side: (north min, north max, east min, east max), m.
pub(crate) fn view_box<'a>(
    site: &Site,
    bores: impl IntoIterator<Item = &'a [BoreStation]>,
) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let bore_points = bores
        .into_iter()
        .flat_map(|s| s.iter().map(|s| &s.position_m));
    let pts = site.hull.mesh().vertices().iter().chain(bore_points);
    for v in pts {
        b = [b[0].min(v.x), b[1].max(v.x), b[2].min(v.y), b[3].max(v.y)];
    }
    [
        b[0] - VIEW_BORDER_M,
        b[1] + VIEW_BORDER_M,
        b[2] - VIEW_BORDER_M,
        b[3] + VIEW_BORDER_M,
    ]
}

/// How far the view's mudline surface reaches beyond the hull and the bore, m.
pub const VIEW_BORDER_M: f64 = 10.0;

/// The mudline as a triangulated surface over the grid's cells that meet `view` (north min,
/// north max, east min, east max); cells with a nodata corner are left out.
pub(crate) fn mudline_surface(grid: &GridSpec, view: &[f64; 4]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let span = |lo: f64, hi: f64, o: f64, d: f64, n: usize| {
        let a = ((lo - o) / d).floor().clamp(0.0, (n - 1) as f64) as usize;
        let b = ((hi - o) / d).ceil().clamp(0.0, (n - 1) as f64) as usize;
        (a, b.max(a + 1).min(n - 1))
    };
    let (r0, r1) = span(
        view[0],
        view[1],
        grid.origin_north_m,
        grid.cell_north_m,
        grid.rows,
    );
    let (c0, c1) = span(
        view[2],
        view[3],
        grid.origin_east_m,
        grid.cell_east_m,
        grid.cols,
    );
    let node = |r: usize, c: usize| {
        [
            grid.origin_north_m + r as f64 * grid.cell_north_m,
            grid.origin_east_m + c as f64 * grid.cell_east_m,
            grid.values[r * grid.cols + c],
        ]
    };
    let width = c1 - c0 + 1;
    let mut vertices = Vec::new();
    for r in r0..=r1 {
        for c in c0..=c1 {
            let v = node(r, c);
            vertices.push(if v[2].is_nan() { [v[0], v[1], 0.0] } else { v });
        }
    }
    let id = |r: usize, c: usize| ((r - r0) * width + (c - c0)) as u32;
    let mut triangles = Vec::new();
    for r in r0..r1 {
        for c in c0..c1 {
            let corners = [
                node(r, c),
                node(r + 1, c),
                node(r, c + 1),
                node(r + 1, c + 1),
            ];
            if corners.iter().any(|v| v[2].is_nan()) {
                continue;
            }
            triangles.push([id(r, c), id(r + 1, c), id(r + 1, c + 1)]);
            triangles.push([id(r, c), id(r + 1, c + 1), id(r, c + 1)]);
        }
    }
    (vertices, triangles)
}

/// A 3D scene of the site alone: the hull and the mudline surface over `view` (see
/// [`view_box`]).
pub(crate) fn site_scene(
    title: String,
    site: &Site,
    grid: &GridSpec,
    view: &[f64; 4],
) -> Result<Scene> {
    let mut s = Scene::new(title);
    let mesh = site.hull.mesh();
    let verts = mesh.vertices().iter().map(|v| [v.x, v.y, v.z]).collect();
    s.meshes.push(SceneMesh::new(
        "hull",
        verts,
        mesh.triangles().to_vec(),
        Rgba::rgb(150, 110, 80),
    )?);
    let (mv, mt) = mudline_surface(grid, view);
    s.meshes.push(SceneMesh::new(
        "mudline",
        mv,
        mt,
        Rgba::rgb(120, 140, 90).with_opacity(0.6),
    )?);
    Ok(s)
}

/// Adds a planned wire's bore to a scene, coloured by its clearance, with its entry, exit and
/// point of minimum clearance; `prefix` starts the names (empty for a single wire).
pub(crate) fn push_bore(s: &mut Scene, prefix: &str, w: &Wire, p: &SitePlan) -> Result<()> {
    let pts: Vec<[f64; 3]> = p.stations.iter().map(|s| s.position_m.into()).collect();
    let values: Vec<f64> = p
        .stations
        .iter()
        .map(|st| {
            w.site
                .hull
                .clearance(&[st.position_m], w.hole_radius_m)
                .map_or(0.0, |c| c.clearance_m)
        })
        .collect();
    let map = ColourMap::clearance(w.toml.constraints.clearance_m)?;
    s.lines
        .push(SceneLine::new(format!("{prefix}bore"), pts, values, map)?);
    s.markers.push(Marker::new(
        format!("{prefix}entry"),
        format!("{prefix}entry"),
        w.entry_m.into(),
        Rgba::rgb(30, 100, 200),
    )?);
    if let Some(x) = p.judge.exit_point_m {
        s.markers.push(Marker::new(
            format!("{prefix}exit"),
            format!("{prefix}exit"),
            x,
            Rgba::rgb(40, 170, 80),
        )?);
    }
    let label = format!("{prefix}min clearance {:.2} m", p.judge.clearance_m);
    s.markers.push(Marker::new(
        format!("{prefix}min-clearance"),
        label,
        p.judge.clearance_at_m,
        Rgba::rgb(215, 25, 28),
    )?);
    Ok(())
}

/// The 3D scene: hull, mudline surface, the bore coloured by its clearance, and markers.
fn scene(w: &Wire, p: &SitePlan, grid: &GridSpec) -> Result<Scene> {
    let view = view_box(&w.site, [p.stations.as_slice()]);
    let title = w.toml.title.clone().unwrap_or_else(|| "wire".into());
    let mut s = site_scene(title, &w.site, grid, &view)?;
    push_bore(&mut s, "", w, p)?;
    Ok(s)
}

/// Renders every file of a planned wire (`plan.json`) or a replayed schedule (`bore.json`).
pub fn site_files(json: &SitePlanJson, w: &Wire, p: &SitePlan) -> Result<WreckFiles> {
    let grid = mudline_grid(&w.site, [p.stations.as_slice()]);
    let scene = scene(w, p, &grid).context("building the 3D view")?;
    let files = vec![
        (
            format!("{}.json", json.command),
            json_bytes_with(json, &SitePlanJson::NULLABLE)?,
        ),
        (
            "schedule.csv".to_owned(),
            schedule_csv(&p.report.run.stages)?,
        ),
        ("path.csv".to_owned(), path_csv(&p.stations)?),
        ("hull.stl".to_owned(), stl_bytes(w.site.hull.mesh())),
        ("profile.csv".to_owned(), hull_csv(&p.spec.hull)?),
        ("mudline.asc".to_owned(), asc_text(&grid).into_bytes()),
        ("view.html".to_owned(), scene_html(&scene).into_bytes()),
        ("scene.glb".to_owned(), scene_glb(&scene)),
        (
            "plots/profile.svg".to_owned(),
            site_profile_svg(w, p)?.into_bytes(),
        ),
        (
            "plots/plan_view.svg".to_owned(),
            site_plan_view_svg(w, p)?.into_bytes(),
        ),
    ];
    Ok(WreckFiles { files })
}

/// `mudpen plan WIRE.toml --out DIR`: loads the wire and its site, plans under the mesh
/// ([`super::plan_wire`]) and writes the files under `out`. Nothing is written when an input
/// is rejected.
pub fn plan_wire_command(wire_toml: &Path, out: &Path) -> Result<(SitePlan, SitePlanJson)> {
    let w = super::load_wire(wire_toml)?;
    let p = super::plan_wire(&w)?;
    let json = SitePlanJson::new("plan", &w, &p);
    site_files(&json, &w, &p)?.write(out)?;
    Ok((p, json))
}

/// `mudpen bore WIRE.toml --schedule schedule.csv --out DIR`: replays a schedule under the
/// site ([`super::plan::replay_wire`]) and writes `bore.json` and the other files of
/// [`plan_wire_command`] under `out`. Both inputs are validated before anything is written.
pub fn bore_wire_command(
    wire_toml: &Path,
    schedule_csv: &Path,
    out: &Path,
) -> Result<(SitePlan, SitePlanJson)> {
    let w = super::load_wire(wire_toml)?;
    let schedule = crate::wreck::load_schedule(schedule_csv)?;
    let p = super::plan::replay_wire(&w, &schedule)?;
    let json = SitePlanJson::new("bore", &w, &p);
    site_files(&json, &w, &p)?.write(out)?;
    Ok((p, json))
}
