//! The tangent shooting that the search and the repair share: Broyden's rank-one update of
//! a 2×2 Jacobian, Newton's step on the unknowns in play, the step halved until it lands
//! inside its bounds, and the test for a lateral unknown.

use crate::bore::BitPose;
use nalgebra::Vector3;

/// Broyden's rank-one update of the 2×2 Jacobian estimate `j` after a step `(sl, sd)` that
/// moved the residual from `r` to `next`: the secant condition J·step = Δr with the least
/// change to J. The tangent shooting of the search and of the repair share it.
pub(crate) fn broyden_update(
    j: &mut [[f64; 2]; 2],
    (sl, sd): (f64, f64),
    r: &[f64; 2],
    next: &[f64; 2],
) {
    let dr = [next[0] - r[0], next[1] - r[1]];
    let nn = sl * sl + sd * sd;
    for (i, row) in j.iter_mut().enumerate() {
        let jd = row[0] * sl + row[1] * sd;
        row[0] += (dr[i] - jd) * sl / nn;
        row[1] += (dr[i] - jd) * sd / nn;
    }
}

/// Newton's step on the unknowns in play of a two-unknown shooting (the tangent's length
/// and the toolface offset), from the Jacobian `j` of the residual `r`: both (the 2×2
/// solve), the length on the in-plane residual, or the offset on the lateral one. `None`
/// where the Jacobian is singular (|det| or the pivot below 1e-12).
pub(crate) fn newton_step(
    j: &[[f64; 2]; 2],
    r: &[f64; 2],
    (use_l, use_d): (bool, bool),
) -> Option<(f64, f64)> {
    match (use_l, use_d) {
        (true, true) => {
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det.abs() < 1e-12 {
                return None;
            }
            Some((
                -(j[1][1] * r[0] - j[0][1] * r[1]) / det,
                -(-j[1][0] * r[0] + j[0][0] * r[1]) / det,
            ))
        }
        (true, false) => {
            if j[0][0].abs() < 1e-12 {
                return None;
            }
            Some((-r[0] / j[0][0], 0.0))
        }
        _ => {
            if j[1][1].abs() < 1e-12 {
                return None;
            }
            Some((0.0, -r[1] / j[1][1]))
        }
    }
}

/// The shooting's damped step from `(l, d)` (tangent length, toolface offset): tries
/// `(l, d) + step`, clamped to `l` in `l_range` and `d` in [−1.2, 1.2], and halves the step
/// (at most three times) while `shoot` finds that the bore never comes out (`None`). Returns
/// the point reached with its shot, or `None` when the clamped step no longer moves or every
/// try failed. The tangent shooting of the search and of the repair share it.
pub(crate) fn halved_step<S, E>(
    (l, d): (f64, f64),
    (mut dl, mut dd): (f64, f64),
    (lo, hi): (f64, f64),
    mut shoot: impl FnMut(f64, f64) -> Result<Option<S>, E>,
) -> Result<Option<(f64, f64, S)>, E> {
    for _ in 0..4 {
        let (nl, nd) = ((l + dl).clamp(lo, hi), (d + dd).clamp(-1.2, 1.2));
        if (nl - l).abs() < 1e-9 && (nd - d).abs() < 1e-9 {
            return Ok(None);
        }
        if let Some(s) = shoot(nl, nd)? {
            return Ok(Some((nl, nd, s)));
        }
        dl *= 0.5;
        dd *= 0.5;
    }
    Ok(None)
}

/// Whether `target` lies off the vertical plane of `start`'s axis: the test for a lateral
/// unknown (the toolface offset) in the search's and the repair's shooting. False for a
/// vertical axis.
pub(crate) fn off_vertical_plane(start: &BitPose, target: &Vector3<f64>) -> bool {
    let side = start.axis().cross(&Vector3::new(0.0, 0.0, 1.0));
    side.norm() > 1e-9 && ((target - start.position_m).dot(&side.normalize())).abs() > 1e-6
}

#[cfg(test)]
mod tests {
    use super::newton_step;

    /// The step solves J·step = −r on the unknowns in play, and a singular Jacobian gives none.
    #[test]
    fn newton_step_solves_the_unknowns_in_play() {
        let j = [[2.0, 1.0], [1.0, 3.0]];
        let r = [1.0, -2.0];
        let (dl, dd) = newton_step(&j, &r, (true, true)).unwrap();
        assert!((j[0][0] * dl + j[0][1] * dd + r[0]).abs() < 1e-12);
        assert!((j[1][0] * dl + j[1][1] * dd + r[1]).abs() < 1e-12);
        assert_eq!(newton_step(&j, &r, (true, false)), Some((-0.5, 0.0)));
        let (l, d) = newton_step(&j, &r, (false, true)).unwrap();
        assert_eq!(l, 0.0);
        assert!((d - 2.0 / 3.0).abs() < 1e-15);
        assert_eq!(
            newton_step(&[[1.0, 2.0], [2.0, 4.0]], &r, (true, true)),
            None
        );
        assert_eq!(
            newton_step(&[[0.0, 1.0], [1.0, 0.0]], &r, (true, false)),
            None
        );
    }
}
