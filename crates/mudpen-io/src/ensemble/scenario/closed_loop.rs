//! `[ensemble.closed_loop]`: the noisy-fix closed loop ([`ClosedLoop`]) and the surveyed loop
//! ([`JobLoop`]) with its survey tool, learning, re-plan rule and margins.

use super::base::JobLoop;
use crate::config::ScenarioError;
use crate::ensemble::schema::ClosedLoopToml;
use anyhow::Result;
use mudpen_core::ensemble::ClosedLoop;
use mudpen_core::ensemble::FixNoise;
use mudpen_core::ensemble::Replan;
use mudpen_core::ensemble::SurveyedLoop;
use mudpen_core::learning::LearningOptions;
use mudpen_core::mwd::SurveyTool;
use mudpen_core::planner::PlanMargins;
use mudpen_core::planner::SearchOptions;

pub(super) fn closed_loop_of(
    c: &ClosedLoopToml,
    base_search: SearchOptions,
) -> Result<ClosedLoop, ScenarioError> {
    let p = "ensemble.closed_loop";
    let sd = |key: &str, v: Option<f64>| -> Result<f64, ScenarioError> {
        let v = v.unwrap_or(0.0);
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(ScenarioError::out_of_range(
                format!("{p}.{key}"),
                v,
                "a finite standard deviation >= 0",
            ))
        }
    };
    let noise = FixNoise {
        position_sd_m: sd("position_sd_m", c.position_sd_m)?,
        inclination_sd_rad: sd("inclination_sd_deg", c.inclination_sd_deg)?.to_radians(),
        azimuth_sd_rad: sd("azimuth_sd_deg", c.azimuth_sd_deg)?.to_radians(),
    };
    let replan = match c.replan_every_stages {
        None => Replan::AfterSteer,
        Some(k) if (1..=1000).contains(&k) => Replan::EveryStages(k as usize),
        Some(k) => {
            return Err(ScenarioError::OutOfRange {
                key_path: format!("{p}.replan_every_stages"),
                value: k.to_string(),
                expected: "an integer in [1, 1000]".into(),
            })
        }
    };
    let mut search = base_search;
    if let Some(s) = &c.search {
        let given = s.to_core(&format!("{p}.search"))?;
        if s.propulsion_levels.is_some() {
            search.propulsion_levels = given.propulsion_levels;
        }
        if s.spacing_levels.is_some() {
            search.spacing_levels = given.spacing_levels;
        }
        if s.spacing_growth.is_some() {
            search.spacing_growth = given.spacing_growth;
        }
        if s.max_drops.is_some() {
            search.max_drops = given.max_drops;
        }
        if s.clearance_step_m.is_some() {
            search.clearance_step_m = given.clearance_step_m;
        }
    }
    Ok(ClosedLoop {
        noise,
        replan,
        search,
    })
}

/// The surveyed loop of `[ensemble.closed_loop]`, if it has a `survey_tool` table.
pub(super) fn job_loop_of(
    c: &ClosedLoopToml,
    cl: &ClosedLoop,
) -> Result<Option<JobLoop>, ScenarioError> {
    let p = "ensemble.closed_loop";
    let Some(t) = &c.survey_tool else {
        for (key, given) in [
            ("learning", c.learning.is_some()),
            ("oracle", c.oracle == Some(true)),
            ("replan", c.replan.is_some()),
            ("repair", c.repair.is_some()),
            ("margins", c.margins.is_some()),
        ] {
            if given {
                return Err(ScenarioError::Conflict {
                    key_path: format!("{p}.{key}"),
                    message:
                        "needs the surveyed closed loop: add [ensemble.closed_loop.survey_tool]"
                            .into(),
                });
            }
        }
        return Ok(None);
    };
    for (key, given) in [
        ("position_sd_m", c.position_sd_m.is_some()),
        ("inclination_sd_deg", c.inclination_sd_deg.is_some()),
        ("azimuth_sd_deg", c.azimuth_sd_deg.is_some()),
        ("replan_every_stages", c.replan_every_stages.is_some()),
    ] {
        if given {
            return Err(ScenarioError::Conflict {
                key_path: format!("{p}.{key}"),
                message: "the surveyed closed loop ([ensemble.closed_loop.survey_tool]) \
                          measures its own fixes and re-plans after every stage"
                    .into(),
            });
        }
    }
    let d = SurveyTool::default();
    let deg = |v: Option<f64>, default_rad: f64| v.map_or(default_rad, f64::to_radians);
    let tool = SurveyTool {
        inclination_sd_rad: deg(t.inclination_sd_deg, d.inclination_sd_rad),
        azimuth_sd_rad: deg(t.azimuth_sd_deg, d.azimuth_sd_rad),
        md_sd_m: t.md_sd_m.unwrap_or(d.md_sd_m),
        station_interval_m: t.station_interval_m.unwrap_or(d.station_interval_m),
    };
    let dl = LearningOptions::default();
    let learning = match &c.learning {
        None => dl,
        Some(l) => LearningOptions {
            prior_ln_sd: l.prior_ln_sd.unwrap_or(dl.prior_ln_sd),
            deflection_sd_rad: deg(l.deflection_sd_deg, dl.deflection_sd_rad),
            advance_sd_m: l.advance_sd_m.unwrap_or(dl.advance_sd_m),
            boundary_sd_m: l.boundary_sd_m.unwrap_or(dl.boundary_sd_m),
            ..dl
        },
    };
    let replan_only_when_infeasible = match c.replan.as_deref() {
        Some("every_stage") => false,
        None | Some("when_infeasible") => true,
        Some(other) => {
            return Err(ScenarioError::InvalidValue {
                key_path: format!("{p}.replan"),
                value: format!("\"{other}\""),
                message: "expected \"every_stage\" or \"when_infeasible\"".into(),
            })
        }
    };
    if !replan_only_when_infeasible && c.repair == Some(true) {
        return Err(ScenarioError::Conflict {
            key_path: format!("{p}.repair"),
            message:
                "repairs a remainder that fails the check: it needs replan = \"when_infeasible\""
                    .into(),
        });
    }
    let dm = PlanMargins::default();
    let margins = c.margins.as_ref().map_or(dm, |m| PlanMargins {
        exit_tolerance_share: m.exit_tolerance_share.unwrap_or(dm.exit_tolerance_share),
        bend_curvature_share: m.bend_curvature_share.unwrap_or(dm.bend_curvature_share),
    });
    let surveyed = SurveyedLoop {
        tool,
        learning,
        search: cl.search,
        replan_only_when_infeasible,
        repair: replan_only_when_infeasible && c.repair != Some(false),
        margins,
    };
    surveyed.validate(p)?;
    Ok(Some(JobLoop {
        surveyed,
        learning: c.learning.is_some(),
        oracle: c.oracle == Some(true),
    }))
}
