//! A bore ensemble of a wire file (`kind = "bore"`, `base = "WIRE.toml"`, `docs/ensemble.md`
//! § Wires under a surveyed site): one sample draws the seabed once and drills the wire under
//! its hull mesh and gridded mudline, each policy's bore judged in 3D as `mudpen plan
//! WIRE.toml` judges a plan.
//!
//! **Policies**, on the same drawn seabed (and the same survey noise for the surveyed loops),
//! in the bore ensemble's column groups:
//! - `open`: the nominal schedule (planned under the site on the nominal seabed, or the
//!   ensemble's `schedule` file) drilled blind, its last drill pushed on to break out
//!   ([`mudpen_core::ensemble::open_loop_run`]);
//! - `closed` (with `[ensemble.closed_loop.survey_tool]`): the surveyed closed loop from the
//!   nominal seabed ([`mudpen_core::ensemble::job_loop`]), as a job ensemble drills each wire;
//! - `learn` (with `[ensemble.closed_loop.learning]`): the same loop learning the seabed from
//!   the wire's steer stages;
//! - `oracle` (with `oracle = true`): the wire planned under the site knowing the drawn seabed
//!   ([`plan_wire_with`]), the ceiling.
//!
//! **Success**: in the wire frame, the stage budget, the propulsion and bend limits and the
//! bit staying in the soil up to a seabed exit (the core's judge on a wire-frame job that
//! leaves the clearance and the exit to the 3D judge); in 3D, the clearance to the hull mesh
//! and the exit through the mudline beyond the footprint within the tolerance
//! (`site::judge`). This is a job ensemble's judge of its first wire, so a bore ensemble of a
//! wire and a one-wire job ensemble without re-drills agree sample by sample: the job's
//! `closed` policy is this `learn` loop when the job learns, this `closed` loop when it does
//! not, and the oracles are one.

use mudpen_core::bore::BoreStage;
use mudpen_core::ensemble::{job_loop, open_loop_run, BoreOutcome};
use mudpen_core::params::BitConstants;
use mudpen_core::soil::Layer;
use mudpen_core::stats::standard_normal;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::job::drawn_truth;
use super::scenario::WireBase;
use crate::site::plan::{
    judge_3d, plan_wire_with, stations_to_site, Judge3d, Obstacles, SeabedOverride, SitePlan,
};
use crate::site::Wire;

/// What one policy did to the wire on one drawn seabed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireOutcome {
    /// The bore as drilled meets every constraint, in its wire frame and in 3D.
    pub success: bool,
    /// The least 3D clearance from the hole's wall to the hull mesh, m.
    pub clearance_min_m: f64,
    /// The horizontal miss of the exit through the mudline beyond the footprint, m (`None`:
    /// the bore does not come out there).
    pub exit_error_m: Option<f64>,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Stages drilled.
    pub stages: usize,
    /// Re-plans made: repairs plus full searches.
    pub replans: usize,
    /// Re-plans answered by a repair.
    pub repairs: usize,
}

impl WireOutcome {
    /// A wire-frame outcome judged in 3D.
    fn judged(o: &BoreOutcome, j: &Judge3d) -> Self {
        Self {
            success: o.success && j.violations.is_empty(),
            clearance_min_m: j.clearance_m,
            exit_error_m: j.exit_error_m,
            bore_length_m: o.bore_length_m,
            stages: o.stages,
            replans: o.replans,
            repairs: o.repairs,
        }
    }

    /// The planner's verdict on a plan under the site.
    fn planned(p: &SitePlan) -> Self {
        Self {
            success: p.feasible,
            clearance_min_m: p.judge.clearance_m,
            exit_error_m: p.judge.exit_error_m,
            bore_length_m: p.report.bore_length_m,
            stages: p.report.schedule.len(),
            replans: 0,
            repairs: 0,
        }
    }
}

/// Every policy of `base` on one drawn seabed (`constants`, `layers`), in the bore ensemble's
/// group order (open, closed, learn, oracle; `None` for a policy not configured), from the
/// nominal plan `plan`; the surveyed loops see the same survey noise, from `noise`.
pub fn wire_sample(
    base: &WireBase,
    plan: &SitePlan,
    constants: &BitConstants,
    layers: &[Layer],
    noise: &Xoshiro256PlusPlus,
) -> Result<[Option<WireOutcome>; 4], String> {
    let w = &base.wire;
    let truth = drawn_truth(plan, constants, layers)?;
    let schedule = &plan.report.schedule;
    let judge = |stations: &[mudpen_core::bore::BoreStation]| {
        judge_3d(w, &stations_to_site(stations, &plan.frame))
    };
    let mut out = [
        Some(open_in_3d(w, plan, &truth, schedule)?),
        None,
        None,
        None,
    ];
    let Some(j) = &base.surveyed else {
        return Ok(out);
    };
    let view = plan.spec.spec();
    let mut groups = vec![(1, false)];
    if j.learning {
        groups.push((2, true));
    }
    for (g, learn) in groups {
        let mut n = noise.clone();
        let trace = job_loop(&truth, view, schedule, &j.surveyed, learn, &mut || {
            standard_normal(&mut n)
        })
        .map_err(|e| e.to_string())?;
        out[g] = Some(WireOutcome::judged(&trace.outcome, &judge(&trace.stations)));
    }
    if j.oracle {
        let seabed = SeabedOverride { constants, layers };
        let p =
            plan_wire_with(w, &Obstacles::default(), Some(seabed)).map_err(|e| format!("{e:#}"))?;
        out[3] = Some(WireOutcome::planned(&p));
    }
    Ok(out)
}

/// The open loop of `schedule` in the drawn wire-frame job `truth` (from `drawn_truth` of
/// `plan`), its last drill pushed on to break out, judged in 3D in `plan`'s frame.
pub(crate) fn open_in_3d(
    w: &Wire,
    plan: &SitePlan,
    truth: &mudpen_core::planner::ValidWreckSpec,
    schedule: &[BoreStage],
) -> Result<WireOutcome, String> {
    let (o, run) = open_loop_run(truth, schedule).map_err(|e| e.to_string())?;
    let j = judge_3d(w, &stations_to_site(&run.stations, &plan.frame));
    Ok(WireOutcome::judged(&o, &j))
}

/// The nominal plan of a bore ensemble of a wire: the ensemble's schedule file replayed under
/// the site ([`crate::site::plan::replay_wire`]), else the wire planned there
/// ([`crate::site::plan_wire`]), on the nominal seabed.
pub(crate) fn nominal_plan(base: &WireBase) -> anyhow::Result<SitePlan> {
    use anyhow::Context;
    let w = &base.wire;
    match &base.schedule {
        Some(s) => crate::site::plan::replay_wire(w, s).context("replaying the nominal schedule"),
        None => crate::site::plan_wire(w).context("planning the wire on the nominal seabed"),
    }
}

/// What `ensemble.json` records of the nominal plan: its source and its 3D verdict.
pub(crate) fn nominal_json(base: &WireBase, p: &SitePlan) -> serde_json::Value {
    serde_json::json!({
        "source": match (&base.schedule, base.robust) {
            (Some(_), _) => "schedule file, replayed under the site",
            (None, Some(_)) => "robust plan over the ensemble's distributions, judged in 3D",
            (None, None) => "planned under the site on the nominal seabed (mudpen plan WIRE.toml)",
        },
        "stages": p.report.schedule.len(),
        "success": p.feasible,
        "clearance_min_m": p.judge.clearance_m,
        "exit_error_m": p.judge.exit_error_m,
        "bore_length_m": p.report.bore_length_m,
    })
}
