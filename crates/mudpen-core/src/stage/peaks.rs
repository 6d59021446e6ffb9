//! The summary's maxima (docs/model.md §9), found on the integrator's dense output.
//!
//! Every accepted step leaves a [`Segment`]: its dense output. The machine feeds the value of
//! each tracked quantity at every step end, and at the end of the partial step that reaches an
//! event (evaluated *before* the event changes the modes). Where a quantity rises into a step
//! end and does not rise out of it, its maximum lies in the two steps around that end, and it
//! is maximised there on the dense output by Brent's method (parabolic steps safeguarded by
//! golden sections), to 1e-7 of the bracket in time, which is well below 1e-12 relative in the
//! value at a smooth maximum. A peak in the step that ends at an event is found the same way.
//! Values are never extrapolated: every candidate is a model evaluation on the interpolant.
//!
//! Brent's method is hand-written: it is twenty lines, and it runs on a function of one
//! variable that borrows the model, which argmin's executor would need boxed per search.
#![allow(clippy::needless_range_loop)]

use super::dense::{Basis, Segment};
use super::model::{Hybrid, Model};
use super::spec::{Peaks, Sample, NQ, NSTATES};

const N: usize = NSTATES;
/// The tracked quantities of a sample.
#[inline]
pub(crate) fn quantities(s: &Sample) -> [f64; NQ] {
    let f = &s.forces;
    [
        s.v_xi_m_s.abs(),
        s.v_zeta_m_s.abs(),
        s.state.q_rad_s.abs(),
        f.p1_n.abs(),
        f.p2_n.abs(),
        f.p3_n.abs(),
        f.p4_n.abs(),
        f.p5_n.abs(),
        s.pipe_torque_n_m.abs(),
    ]
}

/// One point of the chain of step ends.
#[derive(Debug, Clone, Copy)]
struct Point {
    t: f64,
    f: [f64; NQ],
}

impl Segment {
    /// A segment to be filled in.
    const EMPTY: Segment = Segment {
        t0: 0.0,
        t1: 0.0,
        y0: [0.0; N],
        data: [[0.0; N]; 7],
        basis: Basis::Tsit5,
        hybrid: Hybrid {
            modes: crate::dynamics::Modes {
                translation: crate::dynamics::DofMode::Stuck,
                rotation: crate::dynamics::DofMode::Stuck,
            },
            epoch: 0,
            layer: 0,
            rotation_armed: false,
        },
    };
}

/// Finds the maxima as the machine steps.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PeakFinder {
    best: [f64; NQ],
    /// The last two step ends and the segment that ends at the second:
    /// `pts[0]`–`segs[1 − cur]`–`pts[1]` (that segment valid if `has_prev`).
    pts: [Option<Point>; 2],
    /// The segments of the last two steps, filled in place ([`Self::slot`]): `segs[cur]` is
    /// the step being ended, `segs[1 − cur]` the one before it. Nothing is copied between them.
    segs: [Segment; 2],
    cur: usize,
    has_prev: bool,
    /// The last step given to [`Self::step_end`] was probed as a chain's first step.
    probed: bool,
}

impl Default for PeakFinder {
    fn default() -> Self {
        Self {
            best: [0.0; NQ],
            pts: [None; 2],
            segs: [Segment::EMPTY; 2],
            cur: 0,
            has_prev: false,
            probed: false,
        }
    }
}

impl PeakFinder {
    /// A value that is a plain sample of the stage (initial, grid, event, final).
    pub(crate) fn observe(&mut self, f: &[f64; NQ]) {
        for (b, v) in self.best.iter_mut().zip(f) {
            if *v > *b {
                *b = *v;
            }
        }
    }

    /// Starts a new chain at an event's state (after its mode change).
    pub(crate) fn restart(&mut self, t: f64, f: [f64; NQ]) {
        self.observe(&f);
        self.pts = [None, Some(Point { t, f })];
        self.has_prev = false;
    }

    /// The segment of the step being ended, to fill in before [`Self::step_end`].
    pub(crate) fn slot(&mut self) -> &mut Segment {
        &mut self.segs[self.cur]
    }

    /// The step whose segment is in [`Self::slot`] has ended at `t_end` (its end, or a root
    /// inside it) with values `f`; refines any maximum in the two steps around the previous
    /// step end.
    pub(crate) fn step_end(&mut self, model: &Model<'_>, t_end: f64, f: [f64; NQ]) {
        self.observe(&f);
        let p1 = Point { t: t_end, f };
        self.probed = false;
        let best = &mut self.best;
        let seg = &self.segs[self.cur];
        let prev = self.has_prev.then(|| &self.segs[1 - self.cur]);
        match (&self.pts, prev) {
            ([Some(pm), Some(p0)], Some(s0)) => {
                for j in 0..NQ {
                    let (fa, fb, fc) = (pm.f[j], p0.f[j], p1.f[j]);
                    if fb > fa && fb >= fc && might_beat(pm.t, fa, p0.t, fb, p1.t, fc, best[j]) {
                        let v =
                            maximise(model, s0, seg, p0.t, j, (pm.t, fa), (p0.t, fb), (p1.t, fc));
                        if v > best[j] {
                            best[j] = v;
                        }
                    }
                }
            }
            ([_, Some(p0)], None) => {
                // the first step of a chain: no step end before it to bracket a maximum
                probe(model, seg, *p0, p1, best);
                self.probed = true;
            }
            _ => {}
        }
        self.pts = [self.pts[1], Some(p1)];
        self.has_prev = true;
        self.cur = 1 - self.cur;
    }

    /// The step just given to [`Self::step_end`] ended at an event or a stop time at
    /// `t_end`: the end of a chain. A maximum inside that step has no later step end to show
    /// its fall, so the step is probed as a chain's first step is ([`probe`]), unless it was
    /// that first step too.
    pub(crate) fn chain_end(&mut self, model: &Model<'_>, t_end: f64) {
        let seg = &self.segs[1 - self.cur]; // step_end has moved on: the slot just ended
        if let [Some(p0), Some(p1)] = self.pts {
            if !self.probed && p1.t == t_end {
                probe(model, seg, p0, p1, &mut self.best);
            }
        }
    }

    /// The maxima found.
    pub(crate) fn peaks(&self) -> Peaks {
        let b = &self.best;
        Peaks {
            v_xi_m_s: b[0],
            v_zeta_m_s: b[1],
            q_rad_s: b[2],
            p_n: [b[3], b[4], b[5], b[6], b[7]],
            pipe_torque_n_m: b[8],
        }
    }
}

/// A maximum inside one step from `p0` to `p1` without a step end on either side to bracket
/// it (a chain's first or last step): the dense output is probed at the midpoint and 2⁻²⁰ of
/// the step from each end, and a probe above its neighbours among the five points brackets a
/// maximum, refined by [`maximise`]. The probes near the ends catch a maximum close to an end
/// (the quantity rising out of the event that starts the chain, or falling into the one that
/// ends it); a maximum closer to an end than the probe exceeds the end value by a term of
/// order 2⁻⁴⁰ of the step's curvature, far below any tolerance.
fn probe(model: &Model<'_>, seg: &Segment, p0: Point, p1: Point, best: &mut [f64; NQ]) {
    if p1.t <= p0.t {
        return;
    }
    let d = (p1.t - p0.t) * (-20f64).exp2();
    let ts = [p0.t, p0.t + d, 0.5 * (p0.t + p1.t), p1.t - d, p1.t];
    let mut fs = [p0.f, [0.0; NQ], [0.0; NQ], [0.0; NQ], p1.f];
    for k in 1..4 {
        fs[k] = model.quantities(&seg.hybrid, &seg.at(ts[k]));
        for j in 0..NQ {
            best[j] = best[j].max(fs[k][j]);
        }
    }
    for j in 0..NQ {
        let k = (1..4)
            .max_by(|&a, &b| fs[a][j].total_cmp(&fs[b][j]))
            .unwrap_or(2);
        let (fa, fb, fc) = (fs[k - 1][j], fs[k][j], fs[k + 1][j]);
        if fb > fa && fb >= fc && might_beat(ts[k - 1], fa, ts[k], fb, ts[k + 1], fc, best[j]) {
            let v = maximise(
                model,
                seg,
                seg,
                ts[k],
                j,
                (ts[k - 1], fa),
                (ts[k], fb),
                (ts[k + 1], fc),
            );
            best[j] = best[j].max(v);
        }
    }
}

/// Whether the maximum through three points can reach `best`: the parabola's vertex, with a
/// wide margin for the curve not being a parabola.
fn might_beat(ta: f64, fa: f64, tb: f64, fb: f64, tc: f64, fc: f64, best: f64) -> bool {
    let (d0, d1) = (tb - ta, tc - tb);
    if d0 <= 0.0 || d1 <= 0.0 {
        return fb >= best;
    }
    let s0 = (fb - fa) / d0;
    let s1 = (fc - fb) / d1;
    let a = (s1 - s0) / (tc - ta);
    let rise = if a < 0.0 {
        let b = s0 + a * d0;
        -b * b / (4.0 * a)
    } else {
        (fb - fa).max(fb - fc)
    };
    fb + 4.0 * rise.max(0.0) >= best
}

/// max over [a, c] of quantity `j` on the dense output (`s0` up to `split`, `s1` after),
/// from a bracket a < b < c with f(b) ≥ f(a), f(c): Brent's method.
#[allow(clippy::too_many_arguments)]
fn maximise(
    model: &Model<'_>,
    s0: &Segment,
    s1: &Segment,
    split: f64,
    j: usize,
    a: (f64, f64),
    b: (f64, f64),
    c: (f64, f64),
) -> f64 {
    let f = |t: f64| -> f64 {
        let seg = if t <= split { s0 } else { s1 };
        let need = model.quantity_reads(&seg.hybrid, j);
        model.quantity(&seg.hybrid, &seg.at_some(t, &need), j)
    };
    // Brent's minimisation of −f (Numerical Recipes' `brent`, without derivatives)
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let (mut lo, mut hi) = (a.0, c.0);
    let tol = 1e-7 * (hi - lo);
    let (mut x, mut w, mut v) = (b.0, b.0, b.0);
    let (mut fx, mut fw, mut fv) = (-b.1, -b.1, -b.1);
    let mut d: f64 = 0.0;
    let mut e: f64 = 0.0;
    for _ in 0..60 {
        let xm = 0.5 * (lo + hi);
        let tol1 = tol + 1e-16 * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (hi - lo) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let etemp = e;
            e = d;
            if !(p.abs() >= (0.5 * q * etemp).abs() || p <= q * (lo - x) || p >= q * (hi - x)) {
                d = p / q;
                let u = x + d;
                if u - lo < tol2 || hi - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { lo - x } else { hi - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = -f(u);
        if fu <= fx {
            if u >= x {
                lo = x;
            } else {
                hi = x;
            }
            (v, w, x) = (w, x, u);
            (fv, fw, fx) = (fw, fx, fu);
        } else {
            if u < x {
                lo = u;
            } else {
                hi = u;
            }
            if fu <= fw || w == x {
                (v, w) = (w, u);
                (fv, fw) = (fw, fu);
            } else if fu <= fv || v == x || v == w {
                v = u;
                fv = fu;
            }
        }
    }
    (-fx).max(b.1)
}
