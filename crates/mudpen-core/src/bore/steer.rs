//! A steer stage's soil under the mudline: its depth, the depth's rate along a direction, where a
//! drill comes up through the mudline, and the shared stage spec set for one steer.

use nalgebra::Vector3;

use super::frame::toolface_direction;
use super::records::{BitPose, SURFACE_TOL_M};
use super::{ValidBoreSpec, DOWN};
use crate::site::grid::{Mudline, ValidMudline};
use crate::stage::ValidStageSpec;

/// Points the shared steer-stage spec at a steer from `pose` under the bore's mudline, with
/// the layers at G when the bore has horizons; returns (t, d).
pub(super) fn set_steer(
    stage: &mut ValidStageSpec,
    bore: &ValidBoreSpec,
    pose: &BitPose,
    toolface_rad: f64,
    propulsion_n: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let mudline = bore.mudline();
    let t = pose.axis();
    let d = toolface_direction(&t, toolface_rad);
    let p = pose.position_m;
    let h = bore.horizons();
    if h.any() {
        stage.set_layers(h.layers_at(&bore.layers, mudline, p.x, p.y));
    }
    stage.set_steer(
        propulsion_n,
        soil_depth(mudline, &p).max(0.0),
        [
            depth_rate(mudline, &p, &t).clamp(-1.0, 1.0),
            depth_rate(mudline, &p, &d).clamp(-1.0, 1.0),
        ],
    );
    (t, d)
}

/// The soil depth of `p`: its depth below the mudline (its TVD on the flat seabed at 0).
pub(super) fn soil_depth(mudline: &ValidMudline, p: &Vector3<f64>) -> f64 {
    match mudline.mudline() {
        Mudline::Flat { depth_m } => p.z - depth_m,
        Mudline::Grid(_) => mudline.depth_below(p),
    }
}

/// How fast the soil depth grows along the unit direction `v` at `p`: v·down on a flat
/// mudline, v·down − ∇m·v_h under a sloping one.
pub(super) fn depth_rate(mudline: &ValidMudline, p: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    match mudline.mudline() {
        Mudline::Flat { .. } => v.dot(&DOWN),
        Mudline::Grid(_) => {
            let [gn, ge] = mudline.gradient_at(p.x, p.y);
            v.dot(&DOWN) - (gn * v.x + ge * v.y)
        }
    }
}

/// The length after which a drill of `length_m` along `t` from `p0` reaches the mudline, if it
/// comes out of the soil (more than [`SURFACE_TOL_M`] above it) within that length.
pub(super) fn drill_cut(
    mudline: &ValidMudline,
    p0: &Vector3<f64>,
    t: &Vector3<f64>,
    length_m: f64,
) -> Option<f64> {
    match mudline.mudline() {
        Mudline::Flat { .. } => {
            let z0 = soil_depth(mudline, p0);
            (t.z < 0.0 && z0 + t.z * length_m < -SURFACE_TOL_M)
                .then(|| (z0.max(0.0) / -t.z).clamp(0.0, length_m))
        }
        Mudline::Grid(_) => mudline
            .first_exit(p0, &(p0 + t * length_m))
            .map(|s| (s * length_m).clamp(0.0, length_m)),
    }
}
