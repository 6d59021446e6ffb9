//! The tangent shooting that the search and the repair share: Broyden's rank-one update of
//! a 2×2 Jacobian, and the step halved until it lands inside its bounds.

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
