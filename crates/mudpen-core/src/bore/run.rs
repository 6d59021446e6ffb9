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
use crate::stage::{OutputGrid, StageSpec, ValidStageSpec};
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
    let mut stations = vec![BoreStation {
        md_m: pose.md_m,
        position_m: pose.position_m,
        tangent: pose.axis(),
        axis: pose.axis(),
        stage: 0,
        toolface_rad: None,
        kind: StationKind::Entry,
    }];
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
            let t = pose.axis();
            // a drill that would lift G out of the soil is cut where it reaches the seabed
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
            (
                next,
                0.0,
                None,
                cut.is_some(),
                BoreStage::Drill { length_m },
            )
        }
        BoreStage::Steer {
            toolface_rad,
            propulsion_n,
        } => {
            let (t, d) = set_steer(stage_spec, &spec.mudline, pose, toolface_rad, propulsion_n);
            let soil = |p: Vector3<f64>| soil_depth(&spec.mudline, &p);
            // under a gridded mudline the soil depth along the plate need not be monotone
            let flat = matches!(spec.mudline.mudline(), Mudline::Flat { .. });
            let alpha = spec.plate.guiding_angle_rad;
            let place = |xi: f64, zeta: f64| pose.position_m + t * xi + d * zeta;
            let dir = |beta: f64| t * beta.cos() + d * beta.sin();
            // The dense run is needed for the stations, and to locate a surfacing point; both
            // detail levels locate it on the same dense run, so their stage ends agree.
            let (summary, dense) = match detail {
                Detail::StageEnds => {
                    // no output grid: the stage end is the same to the bit, and a grid the
                    // caller never sees cost 59 % of a closed-loop sample's instructions
                    let grid = stage_spec.solver.output_interval_s;
                    stage_spec.set_output_grid(OutputGrid::None);
                    let summary = stage_spec.summary();
                    stage_spec.set_output_grid(OutputGrid::Restore(grid));
                    let summary = summary?;
                    let theta = summary.theta_final_deg().to_radians();
                    let end_z = soil(place(summary.x_final_m, summary.z_final_m));
                    // On the flat seabed G's height along the plate is monotone unless its
                    // direction turns from up to down inside the stage (then it can poke out
                    // and back). Under a grid, G stays within its path length S of the start,
                    // where the mudline is within S · slope bound of its depth at the start:
                    // a stage that starts deeper than S (1 + slope bound) cannot reach it.
                    let hump = if flat {
                        dir(alpha).z < 0.0 && dir(alpha + theta).z > 0.0
                    } else {
                        let reach = summary.s_final_m * (1.0 + spec.mudline.slope_bound());
                        soil(pose.position_m) <= reach
                    };
                    if end_z < -SURFACE_TOL_M || hump {
                        let run = stage_spec.run()?;
                        (run.summary.clone(), Some(run))
                    } else {
                        (summary, None)
                    }
                }
                Detail::Stations => {
                    let run = stage_spec.run()?;
                    (run.summary.clone(), Some(run))
                }
            };
            // (S, ξ, ζ, θ) at the stage end, or at the surfacing point
            let mut end = (
                summary.s_final_m,
                summary.x_final_m,
                summary.z_final_m,
                summary.theta_final_deg().to_radians(),
            );
            let mut cut_at = None;
            if let Some(run) = &dense {
                let z_of = |st: &crate::stage::State| soil(place(st.xi_m, st.zeta_m));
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
                        end = (
                            lerp(a.s_m, b.s_m),
                            lerp(a.xi_m, b.xi_m),
                            lerp(a.zeta_m, b.zeta_m),
                            lerp(a.theta_rad, b.theta_rad),
                        );
                        cut_at = Some(k);
                        break;
                    }
                }
            }
            if detail == Detail::Stations {
                let run = dense.as_ref().expect("the dense run of a recorded stage");
                // the tangent jumps from the axis to the plate direction
                stations.push(BoreStation {
                    md_m: pose.md_m,
                    position_m: pose.position_m,
                    tangent: dir(alpha),
                    axis: t,
                    stage: index,
                    toolface_rad: Some(toolface_rad),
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
                    stations.push(BoreStation {
                        md_m: pose.md_m + st.s_m,
                        position_m: place(st.xi_m, st.zeta_m),
                        tangent: dir(alpha + st.theta_rad),
                        axis: t * st.theta_rad.cos() + d * st.theta_rad.sin(),
                        stage: index,
                        toolface_rad: Some(toolface_rad),
                        kind: StationKind::Steer,
                    });
                }
                if cut_at.is_some() {
                    stations.push(BoreStation {
                        md_m: pose.md_m + end.0,
                        position_m: place(end.1, end.2),
                        tangent: dir(alpha + end.3),
                        axis: t * end.3.cos() + d * end.3.sin(),
                        stage: index,
                        toolface_rad: Some(toolface_rad),
                        kind: StationKind::Steer,
                    });
                }
            }
            let theta = end.3;
            let axis = Unit::new_normalize(t.cross(&d));
            let rot = Rotation3::from_axis_angle(&axis, theta);
            let attitude = rot * attitude_from_axes(&t, &d);
            let next = BitPose {
                md_m: pose.md_m + end.0,
                position_m: place(end.1, end.2),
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
                    stage: index,
                    toolface_rad: Some(toolface_rad),
                    kind: StationKind::Kink,
                });
            }
            (next, theta, Some(summary), cut_at.is_some(), *stage)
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
