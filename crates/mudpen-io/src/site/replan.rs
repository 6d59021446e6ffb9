//! `mudpen replan WIRE.toml --done done.csv --survey survey.csv --out DIR`: the rest of a wire
//! under a surveyed site re-planned from its survey (`docs/site.md` § Re-planning a wire).
//!
//! The inputs are those of `mudpen replan` for a wreck file (`crate::replan`), with the
//! survey's azimuths **from north in the site frame**, as the survey tool reads them. The
//! survey is turned into the wire frame (the azimuth less the wire's), and the re-plan is
//! the wreck file's (the checks, the estimate, the seabed learnt from the executed steer
//! stages, the remainder in hand kept, repaired or searched) on the wire's 2D job under the
//! resampled mudline and the hull's profile ([`super::plan::wire_spec`]). The whole bore, the
//! survey's positions then the planned rest, is moved back into the site frame and judged in
//! 3D as `mudpen plan WIRE.toml` judges a plan: the rest is feasible only if both hold.
//!
//! Outputs: `pose.json` (the estimate in the site frame: position, its covariance rotated,
//! the azimuth from north), and the files of `mudpen plan WIRE.toml` for the whole bore
//! (`plan.json` with `"command": "replan"`, `schedule.csv` of the rest numbered on from the
//! executed stages, `path.csv` of the whole bore in the site frame, the 3D view and the
//! figures).

use std::f64::consts::TAU;
use std::path::Path;

use anyhow::Result;
use mudpen_core::mwd::PoseEstimate;
use nalgebra::Rotation3;

use super::files::{site_files, SitePlanJson};
use super::plan::{judge_3d, site_stations, wire_frame, wire_spec, SitePlan};
use crate::replan::{replan_in, ReplanInputs, ReplanOptions, ReplanReport};

/// `mudpen replan` of a wire file (see the module doc). Every input is checked before
/// anything is written.
pub fn replan_wire_command(
    wire_toml: &Path,
    done_csv: &Path,
    survey_csv: &Path,
    remainder_csv: Option<&Path>,
    out: &Path,
    opts: &ReplanOptions,
) -> Result<ReplanReport> {
    let w = super::load_wire(wire_toml)?;
    let frame = wire_frame(&w);
    let spec = wire_spec(&w)?;
    let mut inputs = ReplanInputs::load(done_csv, survey_csv, remainder_csv)?;
    // the survey's azimuths from north, turned into the wire frame's (+north along the wire)
    for s in &mut inputs.survey {
        s.azi_rad = (s.azi_rad - w.azimuth_rad).rem_euclid(TAU);
    }
    let t0 = std::time::Instant::now();
    let mut r = replan_in(&spec, inputs, opts)?;
    let stations = site_stations(&r.run, &frame);
    let judge = judge_3d(&w, &stations);
    let feasible = r.rest.feasible && judge.violations.is_empty();
    let mut report = r.rest.clone();
    report.run = r.run.clone();
    let plan = SitePlan {
        spec: r.view.clone(),
        report,
        candidates: r.candidates,
        frame,
        stations,
        judge,
        feasible,
        margins_m: vec![w.band_margin_m],
        planning_time_s: t0.elapsed().as_secs_f64(),
    };
    let json = SitePlanJson::new("replan", &w, &plan);
    let mut files = site_files(&json, &w, &plan)?;
    // `plan.json`, as a wreck file's re-plan names it
    files.files[0].0 = "plan.json".to_owned();
    // the verdict of the whole bore, in 3D too
    r.rest.feasible = feasible;
    let est = site_estimate(&r.est, &frame);
    let pose = r.pose_json(opts, &est);
    let pose_bytes = crate::output::json_bytes(&pose)?;
    files.write(out)?;
    crate::output::write_atomic(&out.join("pose.json"), &pose_bytes)?;
    Ok(r.report(est))
}

/// A wire-frame estimate in the site frame: the position moved, its covariance rotated, the
/// azimuth from north.
fn site_estimate(e: &PoseEstimate, frame: &super::plan::WireFrame) -> PoseEstimate {
    let rot = Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), frame.azimuth_rad);
    let m = rot.matrix();
    PoseEstimate {
        position_m: frame.to_site(&e.position_m),
        position_cov_m2: m * e.position_cov_m2 * m.transpose(),
        azi_rad: (e.azi_rad + frame.azimuth_rad).rem_euclid(TAU),
        ..*e
    }
}
