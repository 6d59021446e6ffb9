//! The geometric bound of [`super`]: the smallest bend measure that passes every envelope
//! point, by bisection (steps 2-4 of its proof).

use std::f64::consts::FRAC_PI_2;

use super::Ends;

/// The largest depth gain over north distance `d` (> 0) of a vertical-plane path with bend
/// radius `r`, from dip `g0` to dip `g1` (both already with their free end turns): `None` when
/// the dips cannot be joined, infinite when it can turn vertical. The bound needs only its
/// largest value over `g1`, the single arc (see [`descend`]); the tests check that claim on it.
#[cfg(test)]
pub(super) fn max_depth_gain(d: f64, g0: f64, g1: f64, r: f64) -> Option<f64> {
    let (s0, s1) = (g0.sin(), g1.sin());
    if d < r * (2.0 * s0.max(s1) - s0 - s1) {
        return None;
    }
    let sm = 0.5 * (d / r + s0 + s1);
    if sm >= 1.0 {
        return Some(f64::INFINITY);
    }
    Some(r * (g0.cos() + g1.cos() - 2.0 * (1.0 - sm * sm).sqrt()))
}

/// The deepest a vertical-plane path gets over north distance `d` (> 0) when its dip is at
/// most the envelope min(g0 + s/r, cap) of its arc length s (`g0` already with its free
/// turn): one arc of radius `r` from `g0`, then straight at `cap` once the arc reaches it.
/// Returns (the dip it arrives with, the depth gained, m), infinite when it can turn vertical.
/// The closed forms are written out so that rounding cannot reject the arc that defines them.
pub(super) fn descend(d: f64, g0: f64, cap: f64, r: f64) -> (f64, f64) {
    let cap = cap.min(FRAC_PI_2);
    let vertical = cap >= FRAC_PI_2 - 1e-12;
    if g0 >= cap {
        if vertical {
            return (FRAC_PI_2, f64::INFINITY);
        }
        return (cap, d * cap.tan());
    }
    let hi_s = g0.sin() + d / r;
    if hi_s < cap.sin() {
        let g1 = hi_s.asin();
        return (g1, r * (g0.cos() - g1.cos()));
    }
    if vertical {
        return (FRAC_PI_2, f64::INFINITY);
    }
    let arc_north = r * (cap.sin() - g0.sin());
    let gain = r * (g0.cos() - cap.cos()) + (d - arc_north).max(0.0) * cap.tan();
    (cap, gain)
}

/// Whether an axis path with bend measure ≤ `kappa` over window `window` can pass the
/// envelope point `k` at (`nk`, `zk`) for some split n₁ + n₂ = `e.steers` of its steers
/// before and after it (module doc of [`super`], step 3). `turn_ok[n₁]` says whether that
/// split gives the point the turn it needs (the turn bound).
fn passes(kappa: f64, window: f64, e: &Ends, nk: f64, zk: f64, turn_ok: &[bool]) -> bool {
    if nk - e.n0 <= 0.0 || e.ne - nk <= 0.0 {
        return true; // the point is not between entry and exit: it constrains nothing here
    }
    let r = 1.0 / kappa;
    let k = kappa * window;
    for n1 in 0..=e.steers {
        if !turn_ok.get(n1).copied().unwrap_or(true) {
            continue;
        }
        let n2 = e.steers - n1;
        let slack1 = n1 as f64 * e.offset;
        let slack2 = n2 as f64 * e.offset;
        // before the point: φ ≤ min(φ₀ + κ(s + W), φ₀ + n₁θ₁)
        let cap1 = e.phi0 + n1 as f64 * e.theta1;
        let (g1, gain) = descend(nk - e.n0 + slack1, (e.phi0 + k).min(cap1), cap1, r);
        if gain < zk - e.z0 - slack1 {
            continue;
        }
        // after it: φ starts at most at g1 (the forward envelope there), plus its own free
        // turn k, and grows by at most n₂θ₁
        let cap2 = g1 + n2 as f64 * e.theta1;
        let (_, rise) = descend(e.ne - nk + slack2, (g1 + k).min(cap2), cap2, r);
        if rise >= zk - e.ze - slack2 {
            return true;
        }
    }
    false
}

/// The geometric bound R\* of the envelope points `pts` from the ends `e` (module doc of
/// [`super`]), m: infinite when a straight enough bore passes, 0 when no bend radius does.
/// `turn_ok[k][n₁]` is the turn bound's verdict on point k with n₁ steers before it.
pub(super) fn radius(e: &Ends, window: f64, pts: &[(f64, f64)], turn_ok: &[Vec<bool>]) -> f64 {
    let ok = |kappa: f64| {
        pts.iter()
            .zip(turn_ok)
            .all(|(&(nk, zk), t)| passes(kappa, window, e, nk, zk, t))
    };
    let (mut lo, mut hi) = (1e-6, 1e3);
    if ok(lo) {
        return f64::INFINITY;
    }
    if !ok(hi) {
        return 0.0;
    }
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        if ok(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi / lo < 1.0 + 1e-10 {
            break;
        }
    }
    1.0 / hi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight line needs no bend: the gain along a constant dip is d·tan γ at any radius
    /// large enough, and the bang-bang formula reduces to it as the radius grows.
    #[test]
    fn depth_gain_hand_calcs() {
        // turning from horizontal to horizontal over d with radius r: two arcs, sin γm = d/2r,
        // depth 2 r (1 − cos γm)
        let (d, r) = (10.0_f64, 20.0_f64);
        let sm = d / (2.0 * r);
        let want = 2.0 * r * (1.0 - (1.0 - sm * sm).sqrt());
        assert!((max_depth_gain(d, 0.0, 0.0, r).unwrap() - want).abs() < 1e-12);
        // d ≥ 2r: it can turn vertical and go as deep as it likes
        assert_eq!(max_depth_gain(40.0, 0.0, 0.0, 20.0), Some(f64::INFINITY));
        // from 30° down to 30° up needs north r (sin 30 + sin 30) = r at least
        let s = std::f64::consts::FRAC_PI_6;
        assert!(max_depth_gain(10.1, s, -s, 10.0).is_some());
        assert!(max_depth_gain(9.9, s, -s, 10.0).is_none());
        // one arc into the cap, then straight: with the cap out of reach, the plain arc
        let g0 = -0.2_f64;
        let s0 = g0.sin() + 3.0 / 20.0;
        let want = 20.0 * (g0.cos() - (1.0 - s0 * s0).sqrt());
        assert!((descend(3.0, g0, FRAC_PI_2, 20.0).1 - want).abs() < 1e-12);
        // a cap of 0.1 rad from 0: the arc reaches it after r sin 0.1 of north, then a line
        let (r, cap) = (20.0_f64, 0.1_f64);
        let arc = r * cap.sin();
        let want = r * (1.0 - cap.cos()) + (5.0 - arc) * cap.tan();
        let (g1, gain) = descend(5.0, 0.0, cap, r);
        assert_eq!(g1, cap);
        assert!((gain - want).abs() < 1e-12);
        // starting at the cap: a straight line
        assert!((descend(5.0, 0.3, 0.3, r).1 - 5.0 * 0.3f64.tan()).abs() < 1e-12);
    }

    /// The capped envelope path is the deepest: no path whose dip stays under the envelope
    /// min(g0 + s/r, cap) gets deeper at the same north, on a seeded family of random paths
    /// (random arcs and straights under the envelope).
    #[test]
    fn the_capped_envelope_is_deepest() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        for _ in 0..500 {
            let g0 = rng.random_range(0.0..0.5);
            let cap = g0 + rng.random_range(0.0..0.8);
            let r = rng.random_range(3.0..30.0);
            let (mut s, mut n, mut z, mut g) = (0.0f64, 0.0f64, 0.0f64, g0);
            let ds = 0.01;
            while n < 8.0 {
                // any dip under the envelope, changing no faster than 1/r
                let env = (g0 + s / r).min(cap);
                let want = rng.random_range(-0.5..env.max(-0.5) + 1e-9);
                g = (g + (want - g).clamp(-ds / r, ds / r)).min(env);
                n += g.cos() * ds;
                z += g.sin() * ds;
                s += ds;
            }
            let (_, deepest) = descend(n, g0, cap, r);
            assert!(z <= deepest + 1e-6, "{z} > {deepest}");
        }
    }

    fn ends(offset: f64, steers: usize) -> Ends {
        Ends {
            n0: 0.0,
            z0: 1.0,
            phi0: 0.35,
            ne: 60.0,
            ze: 0.0,
            offset,
            steers,
            theta1: 0.3,
        }
    }

    fn radius_one(e: &Ends, nk: f64, zk: f64) -> f64 {
        let t = vec![true; e.steers + 1];
        let ok = |kappa: f64| passes(kappa, 3.0, e, nk, zk, &t);
        let (mut lo, mut hi) = (1e-6_f64, 1e3_f64);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if ok(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        1.0 / hi
    }

    /// Step 3 of the proof: over the arrival dips a path can reach, the deepest point comes
    /// with the steepest arrival (one arc down), on a grid of starts, distances and radii.
    #[test]
    fn the_steepest_arrival_is_deepest() {
        for g0 in [0.0, 0.2, 0.5, 1.0] {
            for d in [0.5, 2.0, 5.0, 12.0] {
                for r in [3.0, 10.0, 30.0] {
                    let hi_s = f64::sin(g0) + d / r;
                    if hi_s >= 1.0 {
                        continue;
                    }
                    let g1 = hi_s.asin();
                    let arc = r * (f64::cos(g0) - g1.cos());
                    for i in 0..=200 {
                        let g = -FRAC_PI_2 + (g1 + FRAC_PI_2) * i as f64 / 200.0;
                        if let Some(x) = max_depth_gain(d, g0, g, r) {
                            assert!(x <= arc + 1e-9, "{g0} {d} {r} {g}: {x} > {arc}");
                        }
                    }
                }
            }
        }
    }

    /// The bound is monotone: a deeper envelope point needs a tighter bend.
    #[test]
    fn deeper_needs_tighter() {
        let mut last = f64::INFINITY;
        for zk in [1.5, 3.0, 5.0, 8.0, 12.0] {
            let r = radius_one(&ends(0.0, 0), 30.0, zk);
            assert!(r <= last * (1.0 + 1e-9), "{zk}: {r} > {last}");
            last = r;
        }
    }

    /// Allowing for the steers' translation only loosens the bound: more offset per steer, or
    /// more steers, never makes the radius every bore needs tighter.
    #[test]
    fn translation_loosens() {
        for zk in [3.0, 6.0, 10.0] {
            let mut last = 0.0;
            for (offset, steers) in [(0.0, 0), (0.05, 5), (0.1, 5), (0.1, 20), (0.3, 20)] {
                let r = radius_one(&ends(offset, steers), 4.0, zk);
                assert!(
                    r >= last * (1.0 - 1e-9),
                    "{zk} {offset} {steers}: {r} < {last}"
                );
                last = r;
            }
        }
    }

    /// Hand calc, no slack: a point just after the start needs the bore to dive from φ₀ in
    /// one arc. From φ₀ = 0 (plus the free turn k = 3κ) over d = 4 m to a depth gain h, the
    /// arc's gain r (cos g₀ − cos g₁) with sin g₁ = sin g₀ + d/r must reach h: the bisection
    /// finds that r, and the exit side (60 m away) does not bind. One steer is allowed: with
    /// none, the bore is a straight line at φ₀ that never dives.
    #[test]
    fn one_arc_hand_calc() {
        let e = Ends {
            phi0: 0.0,
            theta1: 10.0,
            ..ends(0.0, 1)
        };
        let e = Ends { offset: 0.0, ..e };
        let h = 2.0;
        let r = radius_one(&e, 4.0, 1.0 + h);
        let k = 3.0 / r;
        let g0 = k;
        let g1 = (g0.sin() + 4.0 / r).asin();
        let gain = r * (g0.cos() - g1.cos());
        assert!((gain - h).abs() < 1e-6, "{r}: gain {gain}");
        // with no steer at all, a horizontal start never dives, however tight the bend
        let flat = Ends {
            phi0: 0.0,
            ..ends(0.0, 0)
        };
        assert!(!passes(1e3, 3.0, &flat, 4.0, 3.0, &[true]));
        assert!(passes(1e3, 3.0, &e, 4.0, 3.0, &[true, true]));
    }
}
