//! The base of each kind of ensemble from its `[ensemble]` table: a stage, a wreck's bore, a
//! wire, or a job, with the schedule file and the robust plan.

use super::base::{Base, WireBase};
use super::closed_loop::{closed_loop_of, job_loop_of};
use crate::config::load_scenario;
use crate::config::read_text;
use crate::config::ScenarioError;
use crate::ensemble::job::JobBase;
use crate::wreck::load_wreck;
use crate::wreck::parse_schedule;
use anyhow::Result;
use mudpen_core::bore::validate_stage;
use mudpen_core::bore::BoreStage;
use mudpen_core::planner::ValidWreckSpec;
use std::path::Path;

/// The base of a stage ensemble: the run scenario's stage, on the fast path (no trajectory),
/// with the solver override; a stage has no schedule, closed loop or robust plan.
pub(super) fn stage_base_of(
    e: &crate::ensemble::schema::EnsembleToml,
    base_path: &Path,
    included: &dyn Fn(ScenarioError) -> ScenarioError,
) -> Result<(Base, Option<String>), ScenarioError> {
    for (key, given) in [
        ("schedule", e.schedule.is_some()),
        ("closed_loop", e.closed_loop.is_some()),
        ("robust", e.robust.is_some()),
    ] {
        if given {
            return Err(ScenarioError::Conflict {
                key_path: format!("ensemble.{key}"),
                message: "only a bore ensemble (kind = \"bore\") has a schedule and a \
                          closed loop"
                    .into(),
            });
        }
    }
    let sc = load_scenario(base_path).map_err(included)?;
    let mut spec = sc.spec.into_inner();
    spec.solver.output_interval_s = None; // the fast path: no trajectory
    if let Some(o) = &e.solver {
        o.apply(&mut spec.solver)?;
    }
    Ok((Base::Stage(Box::new(spec)), sc.title))
}

/// The base of a bore ensemble: the wreck (with the solver override), its schedule file,
/// closed loop and robust plan.
pub(super) fn bore_base_of(
    e: &crate::ensemble::schema::EnsembleToml,
    base_dir: &Path,
    base_path: &Path,
    included: &dyn Fn(ScenarioError) -> ScenarioError,
) -> Result<(Base, Option<String>), ScenarioError> {
    let mut w = load_wreck(base_path).map_err(included)?;
    if let Some(o) = &e.solver {
        // an override changes the validated job: validate the changed one
        let mut spec = w.spec.into_inner();
        o.apply(&mut spec.bore.solver)?;
        w.spec = ValidWreckSpec::new(spec)?;
    }
    let schedule = match &e.schedule {
        None => None,
        Some(file) => Some(load_schedule_at(base_dir, file)?),
    };
    let closed_loop = match &e.closed_loop {
        None => None,
        Some(c) => Some(closed_loop_of(c, w.spec.search)?),
    };
    let job = match (&e.closed_loop, &closed_loop) {
        (Some(c), Some(cl)) => job_loop_of(c, cl)?,
        _ => None,
    };
    let robust = e.robust.as_ref().map(|r| robust_of(e, r)).transpose()?;
    Ok((
        Base::Bore {
            wreck: Box::new(w.spec),
            schedule,
            closed_loop,
            job,
            robust,
        },
        w.title,
    ))
}

/// Whether `path` holds a wire file (a top-level `site` string, `docs/site.md`); an unreadable
/// file is not, and is reported by the wreck loader.
pub(super) fn is_wire_file(path: &Path) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| crate::site::is_wire_toml(&t))
}

/// The base of a bore ensemble of a wire file: the wire and its site, the schedule file, and
/// the robust plan and the surveyed closed loop (the only closed loop a wire is drilled with).
/// A wire has no noisy-fix loop or solver override.
pub(super) fn wire_base_of(
    e: &crate::ensemble::schema::EnsembleToml,
    base_dir: &Path,
    path: &Path,
) -> Result<WireBase, ScenarioError> {
    let conflict = |key: &str, message: &str| ScenarioError::Conflict {
        key_path: format!("ensemble.{key}"),
        message: format!("ensemble.base = \"{}\" is a wire file: {message}", e.base),
    };
    let robust = e.robust.as_ref().map(|r| robust_of(e, r)).transpose()?;
    if e.solver.is_some() {
        return Err(conflict("solver", "set [solver] in the wire file"));
    }
    let bad = |message: String| ScenarioError::InvalidValue {
        key_path: "ensemble.base".into(),
        value: format!("\"{}\"", e.base),
        message,
    };
    let wire = crate::site::load_wire(path).map_err(|err| bad(format!("{err:#}")))?;
    let spec = crate::site::plan::wire_spec(&wire).map_err(|err| bad(format!("{err:#}")))?;
    let schedule = match &e.schedule {
        None => None,
        Some(file) => Some(load_schedule_at(base_dir, file)?),
    };
    let surveyed = match &e.closed_loop {
        None => None,
        Some(c) => {
            let cl = closed_loop_of(c, spec.search)?;
            let Some(j) = job_loop_of(c, &cl)? else {
                return Err(conflict(
                    "closed_loop",
                    "a wire is drilled with the surveyed closed loop: add \
                     [ensemble.closed_loop.survey_tool] (the noisy position fixes are for a \
                     wreck file)",
                ));
            };
            Some(j)
        }
    };
    Ok(WireBase {
        constants: spec.bore().spec().constants,
        layers: spec.bore().spec().layers.clone(),
        wire: std::sync::Arc::new(wire),
        schedule,
        robust,
        surveyed,
    })
}

/// `[ensemble.robust]`: (scoring seabeds, seed, generators), without a schedule file.
fn robust_of(
    e: &crate::ensemble::schema::EnsembleToml,
    r: &crate::ensemble::schema::RobustToml,
) -> Result<(u64, u64, u64), ScenarioError> {
    if e.schedule.is_some() {
        return Err(ScenarioError::Conflict {
            key_path: "ensemble.robust".into(),
            message: "a robust plan replaces the planned nominal schedule: \
                      remove ensemble.schedule or [ensemble.robust]"
                .into(),
        });
    }
    if !(1..=100_000).contains(&r.samples) {
        return Err(ScenarioError::OutOfRange {
            key_path: "ensemble.robust.samples".into(),
            value: r.samples.to_string(),
            expected: "an integer in [1, 100000]".into(),
        });
    }
    let g = r.generators.unwrap_or(6);
    if !(0..=1000).contains(&g) {
        return Err(ScenarioError::OutOfRange {
            key_path: "ensemble.robust.generators".into(),
            value: g.to_string(),
            expected: "an integer in [0, 1000]".into(),
        });
    }
    Ok((r.samples as u64, r.seed.unwrap_or(1), g as u64))
}

fn load_schedule_at(base_dir: &Path, file: &str) -> Result<Vec<BoreStage>, ScenarioError> {
    let path = base_dir.join(file);
    let bad = |message: String| ScenarioError::InvalidValue {
        key_path: "ensemble.schedule".into(),
        value: format!("\"{file}\""),
        message,
    };
    let text = read_text(&path).map_err(|e| bad(e.to_string()))?;
    let schedule = parse_schedule(&text).map_err(|e| bad(e.to_string()))?;
    for (i, s) in schedule.iter().enumerate() {
        validate_stage(s, i).map_err(|e| bad(e.to_string()))?;
    }
    if schedule.is_empty() {
        return Err(bad("a schedule with at least one stage".into()));
    }
    Ok(schedule)
}

/// The base of a job ensemble: the job file at `path`, its wires' seabed, and the surveyed
/// closed loop every wire is drilled with (required).
pub(super) fn job_base_of(
    e: &crate::ensemble::schema::EnsembleToml,
    path: &Path,
) -> Result<JobBase, ScenarioError> {
    for (key, given) in [
        ("schedule", e.schedule.is_some()),
        ("robust", e.robust.is_some()),
        ("solver", e.solver.is_some()),
    ] {
        if given {
            return Err(ScenarioError::Conflict {
                key_path: format!("ensemble.{key}"),
                message: "a job ensemble plans every wire of its job file (set [solver] \
                          and [search] there)"
                    .into(),
            });
        }
    }
    let bad = |message: String| ScenarioError::InvalidValue {
        key_path: "ensemble.base".into(),
        value: format!("\"{}\"", e.base),
        message,
    };
    let job = crate::job::load_job(path).map_err(|err| bad(format!("{err:#}")))?;
    let first = &job.wires[0].wire;
    let spec = crate::site::plan::wire_spec(first).map_err(|err| bad(format!("{err:#}")))?;
    let Some(c) = &e.closed_loop else {
        return Err(ScenarioError::MissingKey {
            key_path: "ensemble.closed_loop.survey_tool".into(),
        });
    };
    let cl = closed_loop_of(c, spec.search)?;
    let Some(surveyed) = job_loop_of(c, &cl)? else {
        return Err(ScenarioError::MissingKey {
            key_path: "ensemble.closed_loop.survey_tool".into(),
        });
    };
    let redrills = e.job.as_ref().and_then(|j| j.redrills).unwrap_or(1);
    if !(0..=10).contains(&redrills) {
        return Err(ScenarioError::OutOfRange {
            key_path: "ensemble.job.redrills".into(),
            value: redrills.to_string(),
            expected: "an integer in [0, 10]".into(),
        });
    }
    Ok(JobBase {
        constants: spec.bore().spec().constants,
        layers: spec.bore().spec().layers.clone(),
        job: std::sync::Arc::new(job),
        surveyed: surveyed.surveyed,
        learning: surveyed.learning,
        oracle: surveyed.oracle,
        redrills: redrills as u32,
    })
}
