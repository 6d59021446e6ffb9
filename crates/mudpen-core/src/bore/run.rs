//! Running a schedule: the entry pose, each stage from the pose the last left, and the free
//! functions [`run_bore`] and [`run_bore_from`].

use nalgebra::{Rotation3, Unit, Vector3};

use super::frame::{attitude_from_axes, toolface_direction};
use super::records::{
    BitPose, BoreRun, BoreStation, Detail, StageRecord, StationKind, Surfacing, SURFACE_TOL_M,
};
use super::steer::{drill_cut, set_steer, soil_depth};
use super::{BoreSpec, BoreStage, ValidBoreSpec, DOWN};
use crate::error::StageError;
use crate::site::grid::Mudline;
use crate::soil::Seabed;
use crate::stage::summary::Summary;
use crate::stage::{OutputGrid, StageRun, StageSpec, ValidStageSpec};
use crate::survey::tangent;

/// The entry pose of a bore.
pub fn entry_pose(spec: &BoreSpec) -> BitPose {
    let t = tangent(spec.entry_inc_rad, spec.entry_azi_rad);
    let d = toolface_direction(&t, std::f64::consts::PI);
    BitPose {
        md_m: 0.0,
        position_m: spec.entry_m,
        attitude: attitude_from_axes(&t, &d),
    }
}

/// Simulates a bore schedule from the entry.
///
/// Validates `spec` and the schedule first. A bore run more than once (a planner, an ensemble)
/// validates its spec once instead, as a [`ValidBoreSpec`], and runs through
/// [`ValidBoreSpec::run`].
pub fn run_bore(
    spec: &BoreSpec,
    schedule: &[BoreStage],
    detail: Detail,
) -> Result<BoreRun, StageError> {
    run_bore_from(spec, &entry_pose(spec), schedule, detail)
}

/// Simulates a bore schedule from an arbitrary pose (e.g. a position fix during a job).
/// Stage indices in the records count from 0 at `start`. Validates `spec` and the schedule
/// first (see [`run_bore`]).
pub fn run_bore_from(
    spec: &BoreSpec,
    start: &BitPose,
    schedule: &[BoreStage],
    detail: Detail,
) -> Result<BoreRun, StageError> {
    ValidBoreSpec::new(spec.clone())?.run_from(start, schedule, detail)
}

pub(super) fn run_schedule(
    spec: &ValidBoreSpec,
    stage_spec: &mut ValidStageSpec,
    start: &BitPose,
    schedule: &[BoreStage],
    detail: Detail,
) -> Result<BoreRun, StageError> {
    let mut pose = *start;
    let mut stations = vec![BoreStation::entry(&pose)];
    let mut stages = Vec::with_capacity(schedule.len());
    let mut surfaced = None;
    for (index, stage) in schedule.iter().enumerate() {
        let (next, record) = advance(spec, stage_spec, &pose, index, stage, detail, &mut stations)?;
        let (depth_next, depth_pose) = (
            soil_depth(&spec.mudline, &next.position_m),
            soil_depth(&spec.mudline, &pose.position_m),
        );
        let reached_seabed = record.surfaced
            || (depth_next <= SURFACE_TOL_M
                && depth_next < depth_pose
                && record.md_end_m > record.md_start_m);
        if detail == Detail::StageEnds {
            stations.push(BoreStation {
                md_m: next.md_m,
                position_m: next.position_m,
                tangent: next.axis(),
                axis: next.axis(),
                stage: index,
                toolface_rad: match stage {
                    BoreStage::Steer { toolface_rad, .. } => Some(*toolface_rad),
                    BoreStage::Drill { .. } => None,
                },
                kind: match stage {
                    BoreStage::Steer { .. } => StationKind::Steer,
                    BoreStage::Drill { .. } => StationKind::Drill,
                },
            });
        }
        stages.push(record);
        pose = next;
        if reached_seabed {
            surfaced = Some(Surfacing {
                stage: index,
                md_m: next.md_m,
                position_m: next.position_m,
            });
            if let Some(r) = stages.last_mut() {
                r.surfaced = true;
            }
            break;
        }
    }
    // MD is non-decreasing by construction up to round-off (ξ/ζ samples and the summary's
    // S_final are the same numbers reached by different sums); make it exact.
    for i in 1..stations.len() {
        if stations[i].md_m < stations[i - 1].md_m {
            stations[i].md_m = stations[i - 1].md_m;
        }
    }
    Ok(BoreRun {
        stations,
        stages,
        end: pose,
        surfaced,
    })
}

/// The stage spec of a steer stage from `pose` under the flat seabed at TVD 0 (exposed for
/// tests and sensitivities; a bore given a mudline builds its own, [`ValidBoreSpec`]). It is
/// not validated: a run of it validates it ([`crate::stage::run_stage`]); inside the crate a
/// bore's steer stages come from [`ValidBoreSpec`] and are not checked again.
pub fn steer_stage_spec(
    spec: &BoreSpec,
    pose: &BitPose,
    toolface_rad: f64,
    propulsion_n: f64,
) -> (StageSpec, Vector3<f64>, Vector3<f64>) {
    let t = pose.axis();
    let d = toolface_direction(&t, toolface_rad);
    let stage = StageSpec {
        constants: spec.constants,
        plate: spec.plate,
        propulsion_n,
        initial_depth_m: pose.position_m.z.max(0.0),
        seabed: Seabed {
            layers: spec.layers.clone(),
            changes: vec![],
        },
        solver: spec.solver,
        depth_gradient: [t.dot(&DOWN).clamp(-1.0, 1.0), d.dot(&DOWN).clamp(-1.0, 1.0)],
    };
    (stage, t, d)
}

fn advance(
    spec: &ValidBoreSpec,
    stage_spec: &mut ValidStageSpec,
    pose: &BitPose,
    index: usize,
    stage: &BoreStage,
    detail: Detail,
    stations: &mut Vec<BoreStation>,
) -> Result<(BitPose, StageRecord), StageError> {
    let (next, deflection_rad, summary, surfaced, drilled) = match *stage {
        BoreStage::Drill { length_m } => {
            let (next, length_m, cut) =
                advance_drill(spec, pose, index, length_m, detail, stations);
            (next, 0.0, None, cut, BoreStage::Drill { length_m })
        }
        BoreStage::Steer {
            toolface_rad,
            propulsion_n,
        } => {
            let (t, d) = set_steer(stage_spec, spec, pose, toolface_rad, propulsion_n);
            let frame = SteerFrame {
                pose,
                t,
                d,
                alpha: spec.plate.guiding_angle_rad,
                index,
                toolface_rad,
            };
            let (next, theta, summary, cut) =
                advance_steer(spec, stage_spec, &frame, detail, stations)?;
            (next, theta, Some(summary), cut, *stage)
        }
    };
    Ok((
        next,
        StageRecord {
            index,
            stage: drilled,
            md_start_m: pose.md_m,
            md_end_m: next.md_m,
            deflection_rad,
            depth_start_m: soil_depth(&spec.mudline, &pose.position_m),
            summary,
            surfaced,
        },
    ))
}

/// A drill stage along the axis from `pose`: the pose it ends at, the length drilled, and
/// whether it was cut where it would lift G out of the soil (at the seabed).
fn advance_drill(
    spec: &ValidBoreSpec,
    pose: &BitPose,
    index: usize,
    length_m: f64,
    detail: Detail,
    stations: &mut Vec<BoreStation>,
) -> (BitPose, f64, bool) {
    let t = pose.axis();
    let cut = drill_cut(&spec.mudline, &pose.position_m, &t, length_m);
    let length_m = cut.unwrap_or(length_m);
    if detail == Detail::Stations {
        let n = (length_m / spec.drill_station_spacing_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            let s = length_m * k as f64 / n as f64;
            stations.push(BoreStation {
                md_m: pose.md_m + s,
                position_m: pose.position_m + t * s,
                tangent: t,
                axis: t,
                stage: index,
                toolface_rad: None,
                kind: StationKind::Drill,
            });
        }
    }
    let next = BitPose {
        md_m: pose.md_m + length_m,
        position_m: pose.position_m + t * length_m,
        attitude: pose.attitude,
    };
    (next, length_m, cut.is_some())
}

/// A steer stage's frame: its start pose, the axis t and toolface direction d there, and the
/// plate's guiding angle. The stage's (ξ, ζ, θ) are coordinates in it.
struct SteerFrame<'p> {
    pose: &'p BitPose,
    t: Vector3<f64>,
    d: Vector3<f64>,
    alpha: f64,
    index: usize,
    toolface_rad: f64,
}

impl SteerFrame<'_> {
    /// G's position at (ξ, ζ).
    fn place(&self, xi: f64, zeta: f64) -> Vector3<f64> {
        self.pose.position_m + self.t * xi + self.d * zeta
    }

    /// The direction at angle β from the start axis, in the steer plane.
    fn dir(&self, beta: f64) -> Vector3<f64> {
        self.t * beta.cos() + self.d * beta.sin()
    }

    /// A steer station at (S, ξ, ζ, θ).
    fn station(&self, s: f64, xi: f64, zeta: f64, theta: f64) -> BoreStation {
        BoreStation {
            md_m: self.pose.md_m + s,
            position_m: self.place(xi, zeta),
            tangent: self.dir(self.alpha + theta),
            axis: self.t * theta.cos() + self.d * theta.sin(),
            stage: self.index,
            toolface_rad: Some(self.toolface_rad),
            kind: StationKind::Steer,
        }
    }
}

/// A steer stage from the frame's pose: the pose it ends at (or surfaces at), its deflection,
/// its summary, and whether it surfaced.
fn advance_steer(
    spec: &ValidBoreSpec,
    stage_spec: &mut ValidStageSpec,
    frame: &SteerFrame<'_>,
    detail: Detail,
    stations: &mut Vec<BoreStation>,
) -> Result<(BitPose, f64, Summary, bool), StageError> {
    let (summary, dense) = steer_run(spec, stage_spec, frame, detail)?;
    // (S, ξ, ζ, θ) at the stage end, or at the surfacing point
    let mut end = (
        summary.s_final_m,
        summary.x_final_m,
        summary.z_final_m,
        summary.theta_final_deg().to_radians(),
    );
    let mut cut_at = None;
    if let Some(run) = &dense {
        if let Some((k, at)) = surfacing(spec, frame, run) {
            end = at;
            cut_at = Some(k);
        }
    }
    if detail == Detail::Stations {
        let run = dense.as_ref().expect("the dense run of a recorded stage");
        push_steer_stations(frame, run, cut_at, end, stations);
    }
    let (t, d) = (frame.t, frame.d);
    let theta = end.3;
    let axis = Unit::new_normalize(t.cross(&d));
    let rot = Rotation3::from_axis_angle(&axis, theta);
    let attitude = rot * attitude_from_axes(&t, &d);
    let next = BitPose {
        md_m: frame.pose.md_m + end.0,
        position_m: frame.place(end.1, end.2),
        attitude,
    };
    if detail == Detail::Stations {
        let new_axis = next.axis();
        if let Some(last) = stations.last_mut() {
            // the last steer station is G's final position; make it exact
            if last.kind == StationKind::Steer {
                last.position_m = next.position_m;
                last.md_m = next.md_m;
            }
        }
        stations.push(BoreStation {
            md_m: next.md_m,
            position_m: next.position_m,
            tangent: new_axis,
            axis: new_axis,
            stage: frame.index,
            toolface_rad: Some(frame.toolface_rad),
            kind: StationKind::Kink,
        });
    }
    Ok((next, theta, summary, cut_at.is_some()))
}

/// The steer stage's summary, and its dense run when one is needed: for the stations, and to
/// locate a surfacing point. Both detail levels locate it on the same dense run, so their
/// stage ends agree.
fn steer_run(
    spec: &ValidBoreSpec,
    stage_spec: &mut ValidStageSpec,
    frame: &SteerFrame<'_>,
    detail: Detail,
) -> Result<(Summary, Option<StageRun>), StageError> {
    if detail == Detail::Stations {
        let run = stage_spec.run()?;
        return Ok((run.summary.clone(), Some(run)));
    }
    let soil = |p: Vector3<f64>| soil_depth(&spec.mudline, &p);
    // under a gridded mudline the soil depth along the plate need not be monotone
    let flat = matches!(spec.mudline.mudline(), Mudline::Flat { .. });
    // no output grid: the stage end is the same to the bit, and a grid the caller never sees
    // cost 59 % of a closed-loop sample's instructions
    let grid = stage_spec.solver.output_interval_s;
    stage_spec.set_output_grid(OutputGrid::None);
    let summary = stage_spec.summary();
    stage_spec.set_output_grid(OutputGrid::Restore(grid));
    let summary = summary?;
    let theta = summary.theta_final_deg().to_radians();
    let end_z = soil(frame.place(summary.x_final_m, summary.z_final_m));
    // On the flat seabed G's height along the plate is monotone unless its direction turns
    // from up to down inside the stage (then it can poke out and back). Under a grid, G stays
    // within its path length S of the start, where the mudline is within S · slope bound of
    // its depth at the start: a stage that starts deeper than S (1 + slope bound) cannot
    // reach it.
    let hump = if flat {
        frame.dir(frame.alpha).z < 0.0 && frame.dir(frame.alpha + theta).z > 0.0
    } else {
        let reach = summary.s_final_m * (1.0 + spec.mudline.slope_bound());
        soil(frame.pose.position_m) <= reach
    };
    if end_z < -SURFACE_TOL_M || hump {
        let run = stage_spec.run()?;
        Ok((run.summary.clone(), Some(run)))
    } else {
        Ok((summary, None))
    }
}

/// Where the dense run first lifts G out of the soil: the sample index after the crossing and
/// (S, ξ, ζ, θ) interpolated to the seabed.
fn surfacing(
    spec: &ValidBoreSpec,
    frame: &SteerFrame<'_>,
    run: &StageRun,
) -> Option<(usize, (f64, f64, f64, f64))> {
    let z_of =
        |st: &crate::stage::State| soil_depth(&spec.mudline, &frame.place(st.xi_m, st.zeta_m));
    for k in 1..run.trajectory.len() {
        let (a, b) = (&run.trajectory[k - 1].state, &run.trajectory[k].state);
        let (za, zb) = (z_of(a), z_of(b));
        if zb < -SURFACE_TOL_M {
            let w = if za > zb {
                (za.max(0.0) / (za - zb)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let lerp = |x: f64, y: f64| x + w * (y - x);
            let at = (
                lerp(a.s_m, b.s_m),
                lerp(a.xi_m, b.xi_m),
                lerp(a.zeta_m, b.zeta_m),
                lerp(a.theta_rad, b.theta_rad),
            );
            return Some((k, at));
        }
    }
    None
}

/// A recorded steer stage's stations: the kink at its start (the tangent jumps from the axis
/// to the plate direction), a station at each new position of G, and the surfacing point.
fn push_steer_stations(
    frame: &SteerFrame<'_>,
    run: &StageRun,
    cut_at: Option<usize>,
    end: (f64, f64, f64, f64),
    stations: &mut Vec<BoreStation>,
) {
    stations.push(BoreStation {
        md_m: frame.pose.md_m,
        position_m: frame.pose.position_m,
        tangent: frame.dir(frame.alpha),
        axis: frame.t,
        stage: frame.index,
        toolface_rad: Some(frame.toolface_rad),
        kind: StationKind::Kink,
    });
    let mut last_s = 0.0;
    let samples = &run.trajectory[..cut_at.unwrap_or(run.trajectory.len())];
    for s in samples {
        let st = &s.state;
        if st.s_m <= last_s {
            continue; // G at rest: no new point of the centreline
        }
        last_s = st.s_m;
        stations.push(frame.station(st.s_m, st.xi_m, st.zeta_m, st.theta_rad));
    }
    if cut_at.is_some() {
        stations.push(frame.station(end.0, end.1, end.2, end.3));
    }
}
