//! The files of `mudpen job JOB.toml`, rendered in memory and then written atomically:
//! `job.json` (each wire's verdict, margins and binding constraint, the least separation to
//! every other bore, the job's verdict), one folder `wires/NAME/` per wire with the files of
//! `mudpen plan WIRE.toml`, `plots/plan_view.svg` with every bore, and the 3D view of every
//! bore (`view.html`, `scene.glb`).

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use super::plan::{plan_job, JobPlan, PlannedWire};
use super::schema::{load_job, Job, JobWire};
use crate::output::json_bytes_with;
use crate::site::figures::{plan_view_svg, PlanViewBore};
use crate::site::files::{mudline_grid, push_bore, site_files, site_scene, view_box, SitePlanJson};
use crate::site_view::{scene_glb, scene_html};
use crate::wreck::WreckFiles;

/// A wire's least separation from another bore of the job, in `job.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SeparationJson {
    /// The other wire's name.
    pub to: String,
    /// Centre-to-centre distance, m.
    pub distance_m: f64,
    /// Where, on this bore (north, east, depth below the datum), m.
    pub at_m: [f64; 3],
    /// Its MD along this bore, m.
    pub md_m: f64,
    /// The closest point on the other bore, m.
    pub other_at_m: [f64; 3],
    /// Its MD along the other bore, m.
    pub other_md_m: f64,
    /// The least separation factor of the pair: the distance over the two 2σ position radii
    /// along it, wherever along the bores it is least (`null`: no position error).
    pub separation_factor: Option<f64>,
}

/// One wire in `job.json`.
#[derive(Debug, Clone, Serialize)]
pub struct JobWireJson {
    /// The wire's name (its folder under `wires/`).
    pub name: String,
    /// Its place in the drilling order, from 1.
    pub drilled: usize,
    /// The lift station along the keel, m.
    pub station_m: f64,
    /// The entry's side.
    pub side: &'static str,
    /// Feasible among the bores drilled before it.
    pub feasible: bool,
    /// Why, in words (the wire's `plan.json` reason).
    pub reason: String,
    /// The constraint with the smallest relative margin.
    pub binding_constraint: String,
    /// Its relative margin (dimensionless; negative: violated).
    pub binding_margin_rel: f64,
    /// Number of stages.
    pub stages: usize,
    /// Bore length, m.
    pub bore_length_m: f64,
    /// The smallest 3D clearance to the hull, m.
    pub clearance_min_m: f64,
    /// Required clearance, m.
    pub clearance_required_m: f64,
    /// Horizontal miss of the exit target, m; `null` without an exit.
    pub exit_error_m: Option<f64>,
    /// Exit tolerance, m.
    pub exit_tolerance_m: f64,
    /// Whether it was planned again among the earlier bores (one came near its plane).
    pub replanned: bool,
    /// The least separation factor to the hull: the distance from the centreline to the mesh
    /// over the 2σ position radius along it (`null`: no position error).
    pub hull_separation_factor: Option<f64>,
    /// The least separation to every other bore of the job, in `[[wires]]` order.
    pub separations: Vec<SeparationJson>,
}

/// `job.json`.
#[derive(Debug, Clone, Serialize)]
pub struct JobJson {
    /// The job file's title.
    pub title: Option<String>,
    /// Every wire feasible, and no two bores closer than the separation.
    pub feasible: bool,
    /// Why, in words.
    pub reason: String,
    /// Required least centre-to-centre distance between bores, m.
    pub separation_required_m: f64,
    /// The job's least separation, m (`null` for one wire).
    pub separation_min_m: Option<f64>,
    /// Between which wires.
    pub separation_min_between: Option<[String; 2]>,
    /// The least separation factor required (`null`: none).
    pub separation_factor_required: Option<f64>,
    /// The job's least separation factor (`null`: one wire, or no position error).
    pub separation_factor_min: Option<f64>,
    /// Between which wires.
    pub separation_factor_min_between: Option<[String; 2]>,
    /// The datum depths are below.
    pub datum: String,
    /// The wires, in `[[wires]]` order.
    pub wires: Vec<JobWireJson>,
    /// Wall time, s (not part of any comparison).
    pub planning_time_s: f64,
}

/// The constraint with the smallest relative margin: 3D clearance ((c − required) /
/// max(required, 0.1 m)), bend (1 − R_min / R), exit (1 − miss / tolerance), stages
/// ((max − used) / max) and separation ((d − S) / max(S, 0.1 m)).
fn binding(w: &JobWire, p: &PlannedWire, least_separation_m: Option<f64>, s: f64) -> (String, f64) {
    let t = &w.wire.toml.constraints;
    let (r, j) = (&p.plan.report, &p.plan.judge);
    let mut m = vec![
        (
            "clearance",
            (j.clearance_m - t.clearance_m) / t.clearance_m.max(0.1),
        ),
        (
            "bend radius",
            1.0 - t.min_bend_radius_m / r.tightest_radius_m,
        ),
        (
            "exit",
            j.exit_error_m
                .map_or(-1.0, |e| 1.0 - e / w.wire.toml.exit.tolerance_m),
        ),
        (
            "stages",
            (t.max_stages as f64 - r.schedule.len() as f64) / t.max_stages as f64,
        ),
    ];
    if let Some(d) = least_separation_m {
        m.push(("separation", (d - s) / s.max(0.1)));
    }
    m.sort_by(|x, y| x.1.total_cmp(&y.1));
    (m[0].0.to_owned(), m[0].1)
}

impl JobJson {
    /// The keys that are `null` when absent (see their docs).
    pub const NULLABLE: [&'static str; 9] = [
        "title",
        "exit_error_m",
        "separation_min_m",
        "separation_min_between",
        "separation_factor",
        "hull_separation_factor",
        "separation_factor_required",
        "separation_factor_min",
        "separation_factor_min_between",
    ];

    /// The JSON of a planned job.
    pub fn new(job: &Job, plan: &JobPlan) -> Self {
        let name = |i: usize| job.wires[i].name.clone();
        let wires: Vec<JobWireJson> = plan
            .wires
            .iter()
            .map(|p| {
                let w = &job.wires[p.index];
                let json = SitePlanJson::new("plan", &w.wire, &p.plan);
                let separations: Vec<SeparationJson> = (0..job.wires.len())
                    .filter(|&o| o != p.index)
                    .filter_map(|o| plan.pair(p.index, o).map(|x| (o, x)))
                    .map(|(o, x)| {
                        let mine = x.a == p.index;
                        SeparationJson {
                            to: name(o),
                            distance_m: x.distance_m,
                            at_m: if mine { x.at_a_m } else { x.at_b_m },
                            md_m: if mine { x.md_a_m } else { x.md_b_m },
                            other_at_m: if mine { x.at_b_m } else { x.at_a_m },
                            other_md_m: if mine { x.md_b_m } else { x.md_a_m },
                            separation_factor: x.separation_factor.map(|f| f.0),
                        }
                    })
                    .collect();
                let least = separations.iter().map(|s| s.distance_m).reduce(f64::min);
                let (binding_constraint, binding_margin_rel) =
                    binding(w, p, least, job.separation_m);
                JobWireJson {
                    name: w.name.clone(),
                    drilled: p.drilled + 1,
                    station_m: w.station_m,
                    side: w.side.name(),
                    feasible: p.plan.feasible,
                    reason: json.reason,
                    binding_constraint,
                    binding_margin_rel,
                    stages: json.stages,
                    bore_length_m: json.bore_length_m,
                    clearance_min_m: json.clearance_min_m,
                    clearance_required_m: json.clearance_required_m,
                    exit_error_m: json.exit_error_m,
                    exit_tolerance_m: json.exit_tolerance_m,
                    replanned: p.replanned,
                    hull_separation_factor: p.hull_factor,
                    separations,
                }
            })
            .collect();
        let least = plan.least_separation();
        let least_factor = plan
            .pairs
            .iter()
            .filter_map(|p| p.separation_factor.map(|f| (f.0, p)))
            .min_by(|x, y| x.0.total_cmp(&y.0));
        let reason = job_reason(job, plan, &wires, least_factor.map(|f| f.0));
        Self {
            title: job.toml.title.clone(),
            feasible: plan.feasible,
            reason,
            separation_required_m: job.separation_m,
            separation_min_m: least.map(|l| l.distance_m),
            separation_min_between: least.map(|l| [name(l.a), name(l.b)]),
            separation_factor_required: job.min_separation_factor,
            separation_factor_min: least_factor.map(|f| f.0),
            separation_factor_min_between: least_factor.map(|(_, l)| [name(l.a), name(l.b)]),
            datum: job.site.datum.clone(),
            wires,
            planning_time_s: plan.planning_time_s,
        }
    }
}

/// The job's verdict in words.
fn job_reason(
    job: &Job,
    plan: &JobPlan,
    wires: &[JobWireJson],
    least_factor: Option<f64>,
) -> String {
    let least = plan.least_separation();
    let failed: Vec<&str> = wires
        .iter()
        .filter(|w| !w.feasible)
        .map(|w| w.name.as_str())
        .collect();
    if plan.feasible {
        let mut r = format!("feasible: all {} wires threaded", wires.len());
        if let Some(l) = least {
            r += &format!(
                ", least separation {:.3} m (required {:.3} m)",
                l.distance_m, job.separation_m
            );
        }
        if let Some(f) = least_factor {
            r += &format!(", least separation factor {f:.2}");
            if let Some(min) = job.min_separation_factor {
                r += &format!(" (required {min:.2})");
            }
        }
        r
    } else if !failed.is_empty() {
        format!(
            "infeasible: {} of {} wires cannot be planned: {}",
            failed.len(),
            wires.len(),
            failed.join(", ")
        )
    } else if least.is_some_and(|l| l.distance_m < job.separation_m) {
        "infeasible: two bores closer than the separation".to_owned()
    } else {
        format!(
            "infeasible: least separation factor {:.2} < required {:.2}",
            least_factor.unwrap_or(f64::NAN),
            job.min_separation_factor.unwrap_or(f64::NAN)
        )
    }
}

/// Renders every file of a planned job (see the module doc).
pub fn job_files(json: &JobJson, job: &Job, plan: &JobPlan) -> Result<WreckFiles> {
    let mut files = vec![(
        "job.json".to_owned(),
        json_bytes_with(json, &JobJson::NULLABLE)?,
    )];
    for p in &plan.wires {
        let w = &job.wires[p.index];
        let one = SitePlanJson::new("plan", &w.wire, &p.plan);
        let rendered = site_files(&one, &w.wire, &p.plan)
            .with_context(|| format!("rendering the files of wire \"{}\"", w.name))?;
        files.extend(
            rendered
                .files
                .into_iter()
                .map(|(rel, bytes)| (format!("wires/{}/{rel}", w.name), bytes)),
        );
    }
    let bores: Vec<PlanViewBore> = plan
        .wires
        .iter()
        .map(|p| {
            let w = &job.wires[p.index];
            PlanViewBore {
                label: format!("{} ({})", w.name, p.drilled + 1),
                points: p.plan.stations.iter().map(|s| s.position_m).collect(),
                target_m: (w.wire.exit_m.x, w.wire.exit_m.y),
                tolerance_m: w.wire.toml.exit.tolerance_m,
            }
        })
        .collect();
    let title = job.toml.title.clone().unwrap_or_else(|| "job".into());
    let svg = plan_view_svg(&job.site, &format!("{title}: plan view"), &bores)?;
    files.push(("plots/plan_view.svg".to_owned(), svg.into_bytes()));
    let paths: Vec<&[_]> = plan
        .wires
        .iter()
        .map(|p| p.plan.stations.as_slice())
        .collect();
    let grid = mudline_grid(&job.site, paths.iter().copied());
    let view = view_box(&job.site, paths.iter().copied());
    let mut scene = site_scene(title, &job.site, &grid, &view).context("building the 3D view")?;
    for p in &plan.wires {
        let w = &job.wires[p.index];
        push_bore(&mut scene, &format!("{} ", w.name), &w.wire, &p.plan)
            .context("building the 3D view")?;
    }
    files.push(("view.html".to_owned(), scene_html(&scene).into_bytes()));
    files.push(("scene.glb".to_owned(), scene_glb(&scene)));
    Ok(WreckFiles { files })
}

/// `mudpen job JOB.toml --out DIR`: loads the job and its site, plans every wire
/// ([`plan_job`]) and writes the files under `out`. Nothing is written when an input is
/// rejected.
pub fn job_command(job_toml: &Path, out: &Path) -> Result<(JobPlan, JobJson)> {
    let job = load_job(job_toml)?;
    let plan = plan_job(&job)?;
    let json = JobJson::new(&job, &plan);
    job_files(&json, &job, &plan)?.write(out)?;
    Ok((plan, json))
}
