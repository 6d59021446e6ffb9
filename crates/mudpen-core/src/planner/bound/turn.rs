//! The turn every bore needs, in 3D, and the fewest steers and stages that give it (the turn
//! bound of [`super`]).

use std::cell::RefCell;
use std::collections::HashMap;

use nalgebra::Vector3;

use super::Ends;

/// The distance on the unit sphere from the direction `t` to the hemisphere {u : u·m ≥ 0}
/// (`m` a unit normal), rad.
fn to_hemisphere(t: &Vector3<f64>, m: &Vector3<f64>) -> f64 {
    (-t.dot(m).clamp(-1.0, 1.0).asin()).max(0.0)
}

/// Most evaluations of one branch and bound ([`lipschitz_min`]).
const MAX_EVALS: usize = 4000;

/// A cell of [`lipschitz_min`]: [a, b], the value at its midpoint and its lower bound.
#[derive(Debug, Clone, Copy)]
struct Cell {
    a: f64,
    b: f64,
    mid: f64,
    lb: f64,
}

impl PartialEq for Cell {
    fn eq(&self, other: &Self) -> bool {
        self.lb.total_cmp(&other.lb).is_eq()
    }
}

impl Eq for Cell {}

impl PartialOrd for Cell {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Cell {
    /// The heap pops the cell of the lowest lower bound first.
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.lb.total_cmp(&self.lb)
    }
}

/// A lower bound on the smallest value over [lo, hi] of `f`, which is `lip`-Lipschitz, within
/// 1e-5 unless [`MAX_EVALS`] evaluations do not suffice (then looser, still a bound): best-first
/// branch and bound on cells, each bounded by its midpoint less `lip` times its half-width.
/// The cell of the lowest bound is split first, so the answer, the lowest bound of the cells
/// left open, is the tightest the evaluations spent allow.
fn lipschitz_min(f: impl Fn(f64) -> f64, lo: f64, hi: f64, lip: f64) -> f64 {
    let cell = |a: f64, b: f64| {
        let mid = f(0.5 * (a + b));
        Cell {
            a,
            b,
            mid,
            lb: mid - lip * 0.5 * (b - a),
        }
    };
    let n = 24;
    let w0 = (hi - lo) / n as f64;
    let mut heap: std::collections::BinaryHeap<Cell> = (0..n)
        .map(|i| cell(lo + w0 * i as f64, lo + w0 * (i + 1) as f64))
        .collect();
    let mut best = heap.iter().map(|c| c.mid).fold(f64::INFINITY, f64::min);
    let mut evals = n;
    while let Some(c) = heap.pop() {
        // every open cell's bound is at least c's: c.lb bounds f from below everywhere
        if c.lb >= best - 1e-5 || c.b - c.a < 1e-9 || evals >= MAX_EVALS {
            return c.lb.min(best);
        }
        let m = 0.5 * (c.a + c.b);
        for half in [cell(c.a, m), cell(m, c.b)] {
            best = best.min(half.mid);
            heap.push(half);
        }
        evals += 2;
    }
    best
}

/// The least turn of a path of directions from `t0` that visits the hemisphere of `m1` and
/// then the hemisphere of `m2` (`None`: the whole sphere), rad, a lower bound within 1e-5:
/// the smallest d(t0, t1) + d(t1, H2) over t1 in H1. When t0 is in H1 it is d(t0, H2) (the
/// triangle inequality); otherwise the best t1 lies on the great circle bounding H1 (a path
/// into H1 crosses it first), over which the sum is 2-Lipschitz in the arc.
pub(super) fn turn_between(
    t0: &Vector3<f64>,
    m1: Option<&Vector3<f64>>,
    m2: Option<&Vector3<f64>>,
) -> f64 {
    let after = |t: &Vector3<f64>| m2.map_or(0.0, |m| to_hemisphere(t, m));
    let Some(m1) = m1 else {
        return after(t0);
    };
    let c = t0.dot(m1);
    if c >= 0.0 {
        return after(t0);
    }
    // the great circle {t·m1 = 0}: u is t0's nearest point on it, v completes the frame
    let u = t0 - c * m1;
    if u.norm() < 1e-12 {
        // t0 = −m1: every point of the circle is a right angle away, and a great circle
        // always meets a closed hemisphere
        return std::f64::consts::FRAC_PI_2;
    }
    let u = u.normalize();
    let v = m1.cross(&u);
    let f = |w: f64| {
        let t1 = w.cos() * u + w.sin() * v;
        t0.dot(&t1).clamp(-1.0, 1.0).acos() + after(&t1)
    };
    lipschitz_min(f, -std::f64::consts::PI, std::f64::consts::PI, 2.0).max(0.0)
}

/// (point, steers before, steers after) → (turn of the whole bore, turn before the point).
type TurnCache = HashMap<(usize, usize, usize), (f64, f64)>;

/// The turn a bore needs at each envelope point, by the split of the steers before and after
/// it (module doc of [`super`], the turn bound), cached.
pub(super) struct Turns<'a> {
    ends: &'a Ends,
    t0: Vector3<f64>,
    pts: &'a [(f64, f64)],
    cache: RefCell<TurnCache>,
}

impl<'a> Turns<'a> {
    /// The turns of the envelope points `pts` from the entry axis `axis`.
    pub(super) fn new(ends: &'a Ends, axis: &Vector3<f64>, pts: &'a [(f64, f64)]) -> Self {
        Self {
            ends,
            t0: axis.normalize(),
            pts,
            cache: RefCell::new(HashMap::new()),
        }
    }

    /// (turn of the whole bore, turn before the point) the envelope point `k` needs with `n1`
    /// steers before it and `n2` after, each moving G at most `ends.offset` off the axis path,
    /// rad. A point not between the entry and the exit needs none.
    pub(super) fn at(&self, k: usize, n1: usize, n2: usize) -> (f64, f64) {
        if let Some(v) = self.cache.borrow().get(&(k, n1, n2)) {
            return *v;
        }
        let e = self.ends;
        let (nk, zk) = self.pts[k];
        let (o1, o2) = (n1 as f64 * e.offset, n2 as f64 * e.offset);
        // before: A gains at least z1 in depth over at most n1_m of north, so somewhere its
        // axis is in {t_z ≥ c1 t_x}; after: A rises at least z2 over at most n2_m, so later
        // somewhere in {−t_z ≥ c2 t_x}
        let (z1, n1_m) = (zk - e.z0 - o1, nk - e.n0 + o1);
        let (z2, n2_m) = (zk - e.ze - o2, e.ne - nk + o2);
        let v = if nk <= e.n0 || nk >= e.ne || n1_m <= 0.0 || n2_m <= 0.0 {
            (0.0, 0.0)
        } else {
            let m1 = (z1 > 0.0).then(|| Vector3::new(-z1 / n1_m, 0.0, 1.0).normalize());
            let m2 = (z2 > 0.0).then(|| Vector3::new(-z2 / n2_m, 0.0, -1.0).normalize());
            (
                turn_between(&self.t0, m1.as_ref(), m2.as_ref()),
                turn_between(&self.t0, m1.as_ref(), None),
            )
        };
        self.cache.borrow_mut().insert((k, n1, n2), v);
        v
    }

    /// Whether `n` steers, each turning the axis at most `theta1`, can give every point the
    /// turn it needs for some split of them before and after it.
    fn enough(&self, n: usize, theta1: f64) -> bool {
        let have = |m: usize| m as f64 * theta1 * (1.0 + 1e-9);
        (0..self.pts.len()).all(|k| {
            (0..=n).any(|n1| {
                let (all, before) = self.at(k, n1, n - n1);
                all <= have(n) && before <= have(n1)
            })
        })
    }

    /// The fewest steers any schedule needs (at most `limit + 1`: more than `limit`), and the
    /// turn they must give (the largest over the points of the least over the splits), rad.
    pub(super) fn steers_needed(&self, theta1: f64, limit: usize) -> (usize, f64) {
        let n = (0..=limit)
            .find(|&n| self.enough(n, theta1))
            .unwrap_or(limit + 1);
        let m = n.min(limit);
        let turn = (0..self.pts.len())
            .map(|k| {
                (0..=m)
                    .map(|n1| self.at(k, n1, m - n1).0)
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        (n, turn)
    }
}

/// The fewest stages of a schedule with at least `steers` steers whose G must travel at least
/// `distance_m`: each steer moves G at most `translation_m`, so when the steers cannot cover
/// the distance a drill is needed too, unless more steers do it.
pub(super) fn stages_needed(steers: usize, translation_m: f64, distance_m: f64) -> usize {
    if steers as f64 * translation_m >= distance_m {
        return steers;
    }
    let by_steers = if translation_m > 0.0 {
        (distance_m / translation_m)
            .ceil()
            .min(usize::MAX as f64 / 2.0) as usize
    } else {
        usize::MAX
    };
    (steers + 1).min(by_steers.max(steers))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Hand calcs in the vertical plane: from a dip g0 to a hemisphere of dips at least gd
    /// and then of rises at least gu, the least turn is (gd − g0)⁺ + max(g0, gd) + gu, the
    /// vertical-plane turn (leaving the plane never helps).
    #[test]
    fn hemisphere_turn_hand_calcs() {
        let dir = |g: f64| Vector3::new(g.cos(), 0.0, g.sin());
        let dip_at_least = |g: f64| Vector3::new(-g.tan(), 0.0, 1.0).normalize();
        let rise_at_least = |g: f64| Vector3::new(-g.tan(), 0.0, -1.0).normalize();
        for (g0, gd, gu) in [
            (0.2f64, 0.4, 0.3),
            (0.4, 0.2, 0.3),
            (0.0, 0.1, 0.05),
            (0.3, 0.3, 0.6),
        ] {
            let want = (gd - g0).max(0.0) + f64::max(g0, gd) + gu;
            let got = turn_between(&dir(g0), Some(&dip_at_least(gd)), Some(&rise_at_least(gu)));
            assert!((got - want).abs() < 1e-5, "{g0} {gd} {gu}: {got} vs {want}");
        }
        // no constraint before: the turn to the rise alone
        let got = turn_between(&dir(0.2), None, Some(&rise_at_least(0.1)));
        assert!((got - 0.3).abs() < 1e-9);
        // a start heading east: the rise hemisphere contains it, the dip one is 0.4 away
        let east = Vector3::new(0.0, 1.0, 0.0);
        assert!(turn_between(&east, None, Some(&rise_at_least(0.1))) < 1e-12);
        let got = turn_between(&east, Some(&dip_at_least(0.4)), None);
        assert!(got.abs() < 1e-9, "{got}");
        assert!(
            (turn_between(&dir(-FRAC_PI_2), Some(&dip_at_least(0.0)), None) - FRAC_PI_2).abs()
                < 1e-5
        );
    }

    /// The bound is a bound: on a seeded family of random paths of directions (random kinks),
    /// any path that visits H1 and then H2 turns at least as much as `turn_between` says.
    #[test]
    fn hemisphere_turn_is_a_lower_bound_on_random_paths() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        let mut checked = 0;
        for _ in 0..3000 {
            let g0: f64 = rng.random_range(-0.5..0.8);
            let t0 = Vector3::new(g0.cos(), 0.0, g0.sin());
            let m1 = Vector3::new(-rng.random_range(0.0..1.0), 0.0, 1.0).normalize();
            let m2 = Vector3::new(-rng.random_range(0.0..1.0), 0.0, -1.0).normalize();
            let bound = turn_between(&t0, Some(&m1), Some(&m2));
            let mut t = t0;
            let (mut turned, mut seen1) = (0.0, t.dot(&m1) >= 0.0);
            for _ in 0..40 {
                let axis = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let perp = (axis - axis.dot(&t) * t).normalize();
                let a: f64 = rng.random_range(0.0..0.3);
                t = (a.cos() * t + a.sin() * perp).normalize();
                turned += a;
                seen1 |= t.dot(&m1) >= 0.0;
                if seen1 && t.dot(&m2) >= 0.0 {
                    assert!(turned >= bound - 1e-6, "{turned} < {bound}");
                    checked += 1;
                    break;
                }
            }
        }
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn stages_hand_calcs() {
        assert_eq!(stages_needed(3, 0.3, 0.5), 3);
        assert_eq!(stages_needed(3, 0.3, 20.0), 4);
        assert_eq!(stages_needed(0, 0.3, 0.5), 1);
        assert_eq!(stages_needed(0, 0.0, 0.5), 1);
        assert_eq!(stages_needed(2, 0.3, 0.65), 3);
    }
}
