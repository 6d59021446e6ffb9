//! The native engine: Tsitouras' 5(4) pair on `[f64; 6]` (`solver.engine = "native"`, the
//! default), with its own error weights and controller.
//!
//! - the tableau, the dense-output polynomials and the FSAL last stage are diffsol's
//!   `tsit45` (checked bit for bit in the tests), each sum in diffsol's order;
//! - the initial step of Hairer, Nørsett and Wanner (I, §II.4), with two right-hand-side
//!   evaluations;
//! - the error norm ([`weighted_norm`]): the mean square of `err / (m rtol + atol)`, m the
//!   largest magnitude of the component over the stage so far and at the step's end,
//!   accepted below 1;
//! - the controller ([`step_factor`]): `h ← h · clamp(0.9 · norm^(−0.1), 0.2, 10)` (the
//!   exponent −1/(2·5) on a squared norm), the power from a short log₂/exp₂ approximation;
//!   at most 40 rejections per step, a step no smaller than machine epsilon;
//! - the stop-time handling (the last step shortened to land on it);
//! - root finding: the SUNDIALS modified secant (Illinois) method on the dense output, with
//!   diffsol's tolerances, returning the crossing root of largest relative jump.
//!
//! The engines do not take the same steps: what the native engine must meet is the agreement
//! rule of [`super::agreement`] (the tolerance it was asked for, against a tight reference).
//! Hand-written because diffsol's generic stepper spends about 0.3 µs per step on its
//! dynamic vectors before the model runs (docs/performance.md).
//!
//! Loops index several arrays in step, so they are written with indices.
#![allow(clippy::needless_range_loop)]

use super::dense::{dense_at, Basis, Segment, BETA, S};
use super::model::{Hybrid, NROOTS};
use super::spec::{SolverOptions, NSTATES};
use super::stepper::{Stepper, StepperError, StopReason, System, MAX_STEP_GROWTH, MIN_STEP_SHRINK};
use crate::dynamics::DofMode;

const N: usize = NSTATES;
/// The order diffsol's tableau declares (the controller uses order + 1).
const ORDER: usize = 4;
/// diffsol's default limit of rejections of one step.
const MAX_REJECTIONS: usize = 40;

/// Nodes c.
const C: [f64; S] = [0.0, 0.161, 0.327, 0.9, 0.9800255409045097, 1.0, 1.0];
/// Weights b of the 5th-order solution (also the last row of a: first same as last).
const B: [f64; S] = [
    0.09646076681806523,
    0.01,
    0.4798896504144996,
    1.379008574103742,
    -3.290069515436081,
    2.324710524099774,
    0.0,
];
/// Error weights d = b − b̂.
const D: [f64; S] = [
    -0.001_780_011_052_225_777,
    -0.0008164344596567469,
    0.007880878010261995,
    -0.1447110071732629,
    0.5823571654525552,
    -0.45808210592918697,
    0.015151515151515152,
];

/// The coupling coefficients a[i][j], j < i, with a[i][0] = c[i] − Σ a[i][1..i] summed as
/// diffsol sums it, and the last row equal to b.
const A: [[f64; S]; S] = {
    let mut a = [[0.0; S]; S];
    a[2][1] = 0.335_480_655_492_357;
    a[3][1] = -6.359448489975075;
    a[4][1] = -11.74888356406283;
    a[5][1] = -12.92096931784711;
    a[3][2] = 4.362295432869581;
    a[4][2] = 7.495539342889836;
    a[5][2] = 8.159367898576159;
    a[4][3] = -0.09249506636175525;
    a[5][3] = -0.071_584_973_281_401;
    a[5][4] = -0.02826905039406838;
    let mut i = 1;
    while i < S {
        let mut sum = 0.0;
        let mut j = 1;
        while j < i {
            sum += a[i][j];
            j += 1;
        }
        a[i][0] = C[i] - sum;
        i += 1;
    }
    let mut j = 0;
    while j < S - 1 {
        a[S - 1][j] = B[j];
        j += 1;
    }
    a
};

/// The first state component that evolves in the reduced phase: θ (the translation's ξ, ζ, S
/// and Ṡ are at rest).
pub(crate) const ROTATION: usize = 4;

/// [`combine_from`] with `M` terms known at compile time (a stage of the step).
#[inline(always)]
fn combine_m<const LO: usize, const M: usize>(
    y: &[f64; N],
    k: &[[f64; N]; S],
    w: &[f64; S],
) -> [f64; N] {
    let mut out = *y;
    for i in LO..N {
        let mut acc = k[0][i] * w[0] + y[i];
        for j in 1..M {
            acc += k[j][i] * w[j];
        }
        out[i] = acc;
    }
    out
}

/// Σ_j w_j k_j over all stages, in diffsol's order (no initial term).
#[inline(always)]
fn combine0(k: &[[f64; N]; S], w: &[f64; S]) -> [f64; N] {
    combine0_from::<0>(k, w)
}

/// [`combine0`] on components `LO..`, zero below.
#[inline(always)]
fn combine0_from<const LO: usize>(k: &[[f64; N]; S], w: &[f64; S]) -> [f64; N] {
    let mut out = [0.0; N];
    for i in LO..N {
        let mut acc = k[0][i] * w[0];
        for j in 1..S {
            acc += k[j][i] * w[j];
        }
        out[i] = acc;
    }
    out
}

/// The squared norm of the initial step's estimates: the mean of (x / (|y| rtol + atol))².
#[inline(always)]
fn squared_norm(x: &[f64; N], y: &[f64; N], rtol: f64, atol: f64) -> f64 {
    squared_norm_from::<0>(x, y, rtol, atol)
}

/// [`squared_norm`] of an `x` that is zero below `LO`: the zero terms are skipped, which
/// leaves the sum bit for bit the same (adding +0 to a sum that starts at +0 changes nothing).
#[inline(always)]
fn squared_norm_from<const LO: usize>(x: &[f64; N], y: &[f64; N], rtol: f64, atol: f64) -> f64 {
    let mut norm = 0.0;
    for i in LO..N {
        let term = x[i] / (y[i].abs() * rtol + atol);
        norm += term * term;
    }
    norm / N as f64
}

/// The error norm a step is accepted by (below 1): the mean square of
/// `err_i / (m_i rtol + atol)`, where m_i is the size of the solution's component i, the
/// largest |y_i| of the stage so far (`ymax`, the accepted steps) and of the step's end
/// `y1`.
///
/// Why not |y_i| at the step's start, as diffsol does: the rates Ṡ and q pass through zero
/// at every stop, and a weight that falls with them asks for an absolute error of atol there
/// where the agreement rule (`stage::agreement`) measures a rate against its largest
/// magnitude; on the V1 stage that cost four rejected steps and smaller steps towards both
/// stops. Components below `LO` are zero in `err` (the reduced phase) and skipped.
#[inline(always)]
fn weighted_norm<const LO: usize>(
    err: &[f64; N],
    ymax: &[f64; N],
    y1: &[f64; N],
    rtol: f64,
    atol: f64,
) -> f64 {
    let mut norm = 0.0;
    for i in LO..N {
        let term = err[i] / (ymax[i].max(y1[i].abs()) * rtol + atol);
        norm += term * term;
    }
    norm / N as f64
}

/// The next step's factor from a squared error norm: the integral controller
/// 0.9 · norm^(−1/10) (the exponent −1/(order + 1) of the RMS norm, order 4 for the
/// embedded pair), clamped to [[`MIN_STEP_SHRINK`], [`MAX_STEP_GROWTH`]]; a NaN norm gives
/// the smallest factor. The power is [`exp2_approx`] of [`log2_approx`], within 1e-5 of
/// `powf`: the controller needs a smooth, monotone factor, not a correctly rounded one.
#[inline(always)]
fn step_factor(error_norm: f64) -> f64 {
    if error_norm.is_nan() {
        return MIN_STEP_SHRINK;
    }
    let exponent = -0.5 / (ORDER + 1) as f64;
    let factor = 0.9 * exp2_approx(exponent * log2_approx(error_norm));
    factor.clamp(MIN_STEP_SHRINK, MAX_STEP_GROWTH)
}

/// log₂ x for a positive, finite `x`, to about 1e-5 absolute (a subnormal or zero `x`
/// counts as 2^−1023, +∞ as 2^1024): the exponent's bits plus
/// the series 2/ln 2 · (t + t³/3 + t⁵/5 + t⁷/7), t = (m − 1)/(m + 1), of the mantissa m in
/// [√½, √2). The step-size controller needs a smooth, monotone power, not a correctly
/// rounded one; this costs a fraction of `powf`.
#[inline(always)]
fn log2_approx(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let series = t * (1.0 + t2 * (1.0 / 3.0 + t2 * (1.0 / 5.0 + t2 * (1.0 / 7.0))));
    e as f64 + 2.0 * std::f64::consts::LOG2_E * series
}

/// 2^y for |y| ≤ 64, to about 1e-7 relative: 2^round(y) in the exponent's bits times a
/// degree-6 Taylor polynomial of e^(f ln 2), |f| ≤ ½.
#[inline(always)]
fn exp2_approx(y: f64) -> f64 {
    let y = y.clamp(-64.0, 64.0);
    let n = y.round();
    let f = (y - n) * std::f64::consts::LN_2;
    let p = 1.0
        + f * (1.0
            + f * (0.5
                + f * (1.0 / 6.0 + f * (1.0 / 24.0 + f * (1.0 / 120.0 + f * (1.0 / 720.0))))));
    p * f64::from_bits(((n as i64 + 1023) as u64) << 52)
}

/// diffsol's scan of two root vectors: (a zero at g1, the largest |g1 / (g1 − g0)| over
/// sign changes, its index or −1).
#[inline]
fn root_finding(g0: &[f64; NROOTS], g1: &[f64; NROOTS]) -> (bool, f64, i32) {
    let mut found = false;
    let mut frac = 0.0;
    let mut idx = -1;
    for i in 0..NROOTS {
        if g1[i] == 0.0 {
            found = true;
        }
        if g0[i] * g1[i] < 0.0 {
            let q = (g1[i] / (g1[i] - g0[i])).abs();
            if q > frac {
                frac = q;
                idx = i as i32;
            }
        }
    }
    (found, frac, idx)
}

/// The native Tsitouras 5(4) stepper.
#[derive(Debug, Clone)]
pub(crate) struct Tsit5 {
    rtol: f64,
    atol: f64,
    max_steps: usize,
    /// Current time and state, its derivative (the FSAL stage), and the next step size.
    t: f64,
    y: [f64; N],
    dy: [f64; N],
    h: f64,
    /// The start and end of the last accepted step (for the dense output).
    t_old: f64,
    t_end: f64,
    y_old: [f64; N],
    /// h·k_i of the last accepted step.
    diff: [[f64; N]; S],
    /// The state was overwritten since the last step: the dense output is gone and the root
    /// functions' lower bracket must be re-evaluated.
    mutated: bool,
    tstop: Option<f64>,
    /// Root functions at the lower end of the search, and its time.
    g0: [f64; NROOTS],
    t_g0: f64,
    steps: usize,
    rejections: usize,
    /// Take the reduced phase: while the translation is at rest only θ and q are stepped.
    pub(crate) reduce: bool,
    /// Accepted steps taken in the reduced phase.
    pub(crate) reduced_steps: usize,
    /// The largest |y_i| of the stage's accepted steps so far, per component: the error
    /// weights' size of the solution (see [`weighted_norm`]).
    ymax: [f64; N],
}

/// One accepted step attempt: the step size and the next step's factor (the new state, its
/// derivative and the stage increments are in the stepper already).
type Accepted = (f64, f64);

impl Tsit5 {
    /// A stepper for these settings; [`Stepper::init`] sets it up at t = 0.
    pub(crate) fn new(opts: &SolverOptions) -> Self {
        Self {
            rtol: opts.rtol,
            atol: opts.atol,
            max_steps: opts.max_steps,
            t: 0.0,
            y: [0.0; N],
            dy: [0.0; N],
            h: opts.initial_step_s,
            t_old: 0.0,
            t_end: 0.0,
            y_old: [0.0; N],
            diff: [[0.0; N]; S],
            mutated: false,
            tstop: None,
            g0: [0.0; NROOTS],
            t_g0: 0.0,
            steps: 0,
            rejections: 0,
            reduce: true,
            reduced_steps: 0,
            ymax: [0.0; N],
        }
    }

    /// The translation is at rest for the whole of the next step: it is stuck (a mode changes
    /// only at an event, between steps), Ṡ = 0, and ξ, ζ, S and Ṡ have zero derivative. Then
    /// every stage of the step has ξ̇ = ζ̇ = Ṡ = S̈ = 0 exactly (Ṡ stays 0, and a stuck
    /// translation has S̈ = 0), so their increments are zero and only θ and q change.
    #[inline]
    fn translation_at_rest(&self, sys: &System<'_>) -> bool {
        sys.hybrid.get().modes.translation == DofMode::Stuck
            && self.y[3] == 0.0
            && self.dy[..ROTATION].iter().all(|d| *d == 0.0)
    }

    /// Attempts the step from the current state until one is accepted, on components `LO..`
    /// (0: the full state; [`ROTATION`]: the reduced phase, whose right-hand side fills θ̇ and
    /// q̇ only). The accepted step's state, derivative and increments are written in place,
    /// with its start as the dense output's; the time is the caller's to advance.
    #[inline(always)]
    fn attempt<const LO: usize>(&mut self, sys: &System<'_>) -> Result<Accepted, StepperError> {
        let (rtol, atol) = (self.rtol, self.atol);
        let y = self.y;
        let mut h = self.h;
        let mut k = [[0.0; N]; S];
        let mut nattempts = 0;
        loop {
            for i in LO..N {
                k[0][i] = h * self.dy[i];
            }
            let mut y_stage: [f64; N];
            let mut dy_stage = [0.0; N];
            // The stages one by one, each with its own number of terms as a constant (the same
            // sums in the same order as a loop over s, without the loop's bookkeeping).
            macro_rules! stage {
                ($s:literal) => {
                    y_stage = combine_m::<LO, $s>(&y, &k, &A[$s]);
                    // the last stage is the step's end (first same as last): its evaluation
                    // is memoised for the root functions and the summary sample there
                    match (LO == 0, $s == S - 1) {
                        (true, false) => sys.rhs(&y_stage, &mut dy_stage),
                        (true, true) => sys.rhs_last(&y_stage, &mut dy_stage),
                        (false, false) => sys.rhs_rotation(&y_stage, &mut dy_stage),
                        (false, true) => sys.rhs_rotation_last(&y_stage, &mut dy_stage),
                    }
                    for i in LO..N {
                        k[$s][i] = h * dy_stage[i];
                    }
                };
            }
            stage!(1);
            stage!(2);
            stage!(3);
            stage!(4);
            stage!(5);
            stage!(6);
            const _: () = assert!(S == 7, "one stage! per stage after the first");
            let err = combine0_from::<LO>(&k, &D);
            let error_norm = weighted_norm::<LO>(&err, &self.ymax, &y_stage, rtol, atol);
            let factor = step_factor(error_norm);
            if error_norm < 1.0 {
                // accepted: the step's start becomes the dense output's, written in place
                for i in LO..N {
                    self.ymax[i] = self.ymax[i].max(y_stage[i].abs());
                }
                self.y_old = y;
                self.y = y_stage;
                self.dy = dy_stage;
                self.diff = k;
                return Ok((h, factor));
            }
            h *= factor;
            nattempts += 1;
            self.rejections += 1;
            if nattempts >= MAX_REJECTIONS {
                return Err(StepperError::TooManyRejections {
                    time_s: self.t,
                    rejections: nattempts,
                });
            }
            if h.abs() < f64::EPSILON {
                return Err(StepperError::StepTooSmall { time_s: self.t });
            }
        }
    }

    /// diffsol's `handle_tstop`: lands on the stop time, or shortens the next step to it.
    fn handle_tstop(&mut self, tstop: f64) -> Result<bool, StepperError> {
        let troundoff = 100.0 * f64::EPSILON * (self.t.abs() + self.h.abs());
        if (self.t - tstop).abs() <= troundoff {
            self.t = tstop;
            if !self.mutated {
                self.t_end = tstop;
            }
            return Ok(true);
        } else if (self.h > 0.0 && tstop < self.t - troundoff)
            || (self.h < 0.0 && tstop > self.t + troundoff)
        {
            return Err(StepperError::Other(format!(
                "ODE solver error: Stop time = {} is less than current state time = {}",
                tstop, self.t
            )));
        }
        if (self.h > 0.0 && self.t + self.h > tstop + troundoff)
            || (self.h < 0.0 && self.t + self.h < tstop - troundoff)
        {
            let factor = (tstop - self.t) / self.h;
            self.h *= factor;
        }
        Ok(false)
    }

    /// The dense output on the last step, without the bounds check.
    #[inline]
    fn dense(&self, t: f64) -> [f64; N] {
        let dt = self.t - self.t_old;
        let theta = if dt == 0.0 {
            1.0
        } else {
            (t - self.t_old) / dt
        };
        dense_at(&self.y_old, &self.diff, theta)
    }

    /// The derivative of the dense output at `t`.
    fn dense_dy(&self, t: f64) -> [f64; N] {
        let dt = self.t - self.t_old;
        if dt == 0.0 {
            return self.dy;
        }
        let theta = (t - self.t_old) / dt;
        let scale = 1.0 / dt;
        let mut w = [0.0; S];
        for (wi, row) in w.iter_mut().zip(&BETA) {
            let mut theta_pow = 1.0;
            let mut acc = 0.0;
            for (k, r) in row.iter().enumerate() {
                let coeff = k as f64 + 1.0;
                acc += *r * coeff * theta_pow;
                theta_pow *= theta;
            }
            *wi = scale * acc;
        }
        combine0(&self.diff, &w)
    }

    fn check_bounds(&self, t: f64) -> Result<(), StepperError> {
        if self.mutated {
            if t == self.t {
                return Ok(());
            }
            return Err(StepperError::Other(
                "ODE solver error: Interpolation time is not within the current step. Step size is zero after calling state_mut()".into(),
            ));
        }
        let forward = self.h > 0.0;
        if (forward && t > self.t) || (!forward && t < self.t) {
            return Err(StepperError::Other(
                "ODE solver error: Interpolation time is not within the current step. Step size is zero after calling state_mut()".into(),
            ));
        }
        if (forward && t < self.t_old) || (!forward && t > self.t_old) {
            return Err(StepperError::Other(
                "ODE solver error: Interpolation time is not within the current step. Step size is zero after calling state_mut()".into(),
            ));
        }
        Ok(())
    }

    /// diffsol's `check_root` over the step just accepted.
    fn check_root(&mut self, sys: &System<'_>) -> Option<(f64, usize)> {
        let t = self.t;
        let mut g1 = [0.0; NROOTS];
        sys.roots(&self.y, &mut g1);
        let (rootfnd, _, imax) = root_finding(&self.g0, &g1);
        if imax < 0 {
            self.g0 = g1;
            self.t_g0 = t;
            if rootfnd {
                let mut idx = 0;
                let mut min = self.g0[0].abs();
                for (i, g) in self.g0.iter().enumerate().skip(1) {
                    if g.abs() < min {
                        min = g.abs();
                        idx = i;
                    }
                }
                return Some((t, idx));
            }
            return None;
        }
        let mut imax = imax as usize;
        // Every root is evaluated while the crossing is located, as diffsol evaluates them,
        // also those that end the step with the sign they began it with: one may cross and
        // cross back inside the step (the depth against a layer top, when the translation
        // stops just past it and the step runs on beyond the stop), and the search finds that
        // crossing when it is the earlier one.
        let g_end = g1;
        let mut alpha = 1.0;
        let mut sign_change = [false, true];
        let mut i = 0usize;
        let mut t1 = t;
        let mut t0 = self.t_g0;
        let mut g0 = self.g0;
        let mut gmid: [f64; NROOTS];
        let tol = 100.0 * f64::EPSILON * (t1.abs() + (t1 - t0).abs());
        while (t1 - t0).abs() > tol {
            let g1_val = g1[imax];
            let g0_val = g0[imax];
            let mut t_mid = t1 - (t1 - t0) * g1_val / (g1_val - alpha * g0_val);
            if (t_mid - t0).abs() < 0.5 * tol {
                let fracint = (t1 - t0).abs() / tol;
                let fracsub = if fracint > 5.0 { 0.1 } else { 0.5 / fracint };
                t_mid = t0 + fracsub * (t1 - t0);
            }
            if (t1 - t_mid).abs() < 0.5 * tol {
                let fracint = (t1 - t0).abs() / tol;
                let fracsub = if fracint > 5.0 { 0.1 } else { 0.5 / fracint };
                t_mid = t1 - fracsub * (t1 - t0);
            }
            let ymid = self.dense(t_mid);
            gmid = g_end;
            sys.roots(&ymid, &mut gmid);
            let (rootfnd, _, imax_i) = root_finding(&g0, &gmid);
            let lower = imax_i >= 0;
            if lower {
                t1 = t_mid;
                imax = imax_i as usize;
                std::mem::swap(&mut g1, &mut gmid);
            } else if rootfnd {
                // the lower bracket for the next step is the step's end
                self.g0 = g_end;
                self.t_g0 = t;
                return Some((t_mid, imax));
            } else {
                t0 = t_mid;
                std::mem::swap(&mut g0, &mut gmid);
            }
            sign_change[i % 2] = lower;
            if i >= 2 {
                alpha = if sign_change[0] != sign_change[1] {
                    1.0
                } else if sign_change[0] {
                    0.5 * alpha
                } else {
                    2.0 * alpha
                };
            }
            i += 1;
        }
        self.g0 = g_end;
        self.t_g0 = t;
        Some((t1, imax))
    }
}

impl Stepper for Tsit5 {
    fn init(&mut self, sys: &System<'_>) -> Result<(), StepperError> {
        let (rtol, atol) = (self.rtol, self.atol);
        self.t = 0.0;
        self.y = [0.0; N];
        let y0 = self.y;
        let mut f0 = [0.0; N];
        sys.rhs(&y0, &mut f0);
        self.dy = f0;
        // the initial step (Hairer, Nørsett and Wanner I, §II.4), as diffsol computes it
        let negative = self.h < 0.0;
        let d0 = squared_norm(&y0, &y0, rtol, atol).sqrt();
        let d1 = squared_norm(&f0, &y0, rtol, atol).sqrt();
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * (d0 / d1)
        };
        let hs = if negative { -h0 } else { h0 };
        let y1: [f64; N] = std::array::from_fn(|i| f0[i] * hs + y0[i]);
        let mut f1 = [0.0; N];
        sys.rhs(&y1, &mut f1);
        let df: [f64; N] = std::array::from_fn(|i| f1[i] - f0[i]);
        let d2 = squared_norm(&df, &y0, rtol, atol).sqrt() / h0.abs();
        let mut max_d = d2;
        if max_d < d1 {
            max_d = d1;
        }
        let h1 = if max_d < 1e-15 {
            let h1 = h0 * 1e-3;
            if h1 < 1e-6 {
                1e-6
            } else {
                h1
            }
        } else {
            (0.01 / max_d).powf(1.0 / (1.0 + ORDER as f64))
        };
        let mut h = 100.0 * h0;
        if h > h1 {
            h = h1;
        }
        self.h = if negative { -h } else { h };
        self.t_old = 0.0;
        self.t_end = 0.0;
        self.y_old = y0;
        self.diff = [[0.0; N]; S];
        self.mutated = false;
        self.tstop = None;
        sys.roots(&y0, &mut self.g0);
        self.t_g0 = 0.0;
        self.steps = 0;
        self.rejections = 0;
        self.ymax = y0.map(f64::abs);
        Ok(())
    }

    fn step(&mut self, sys: &System<'_>) -> Result<StopReason, StepperError> {
        if self.steps >= self.max_steps {
            return Err(StepperError::TooManySteps {
                time_s: self.t,
                steps: self.steps,
            });
        }
        if self.mutated {
            sys.roots(&self.y, &mut self.g0);
            self.t_g0 = self.t;
            if let Some(tstop) = self.tstop {
                self.set_stop_time(tstop)?;
            }
            self.mutated = false;
        }
        let (h, factor) = if self.reduce && self.translation_at_rest(sys) {
            self.reduced_steps += 1;
            self.attempt::<ROTATION>(sys)?
        } else {
            self.attempt::<0>(sys)?
        };
        // accept
        self.t_old = self.t;
        self.t += h;
        self.t_end = self.t;
        self.h = h * factor;
        self.steps += 1;
        if let Some(root) = self.check_root(sys) {
            return Ok(StopReason::Root(root.0, root.1));
        }
        if let Some(tstop) = self.tstop {
            if self.handle_tstop(tstop)? {
                self.tstop = None;
                return Ok(StopReason::StopTime);
            }
        }
        Ok(StopReason::Step)
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> [f64; N] {
        self.y
    }

    fn interpolate(&mut self, t: f64) -> Result<[f64; N], StepperError> {
        self.check_bounds(t)?;
        if self.mutated {
            return Ok(self.y);
        }
        Ok(self.dense(t))
    }

    fn state_mut_back(&mut self, t: f64) -> Result<(), StepperError> {
        self.check_bounds(t)?;
        if !self.mutated {
            let y = self.dense(t);
            let dy = self.dense_dy(t);
            self.y = y;
            self.dy = dy;
        }
        self.t = t;
        self.mutated = true;
        Ok(())
    }

    fn set_state(&mut self, y: &[f64; N], dy: &[f64; N]) {
        self.y = *y;
        self.dy = *dy;
        self.mutated = true;
    }

    fn set_stop_time(&mut self, t: f64) -> Result<(), StepperError> {
        self.tstop = Some(t);
        if self.handle_tstop(t)? {
            self.tstop = None;
            return Err(StepperError::Other(
                "ODE solver error: Stop time is at the current state time".into(),
            ));
        }
        Ok(())
    }

    fn h(&self) -> f64 {
        self.h
    }

    fn segment(
        &mut self,
        _t0: f64,
        _y0: &[f64; N],
        hybrid: Hybrid,
    ) -> Result<Segment, StepperError> {
        Ok(Segment {
            t0: self.t_old,
            t1: self.t_end,
            y0: self.y_old,
            data: self.diff,
            basis: Basis::Tsit5,
            hybrid,
        })
    }

    fn segment_into(
        &mut self,
        _t0: f64,
        _y0: &[f64; N],
        hybrid: Hybrid,
        out: &mut Segment,
    ) -> Result<(), StepperError> {
        out.t0 = self.t_old;
        out.t1 = self.t_end;
        out.y0 = self.y_old;
        out.data = self.diff;
        out.basis = Basis::Tsit5;
        out.hybrid = hybrid;
        Ok(())
    }

    fn steps(&self) -> usize {
        self.steps
    }

    fn rejections(&self) -> usize {
        self.rejections
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tableau and the dense output are diffsol's, bit for bit.
    /// The controller's power: within 2e-5 relative of `powf` over the norms a step meets
    /// (a seeded family of 2000 logarithmically spread norms), monotone, and at the edges
    /// (zero, subnormal, +∞, NaN) a clamped factor.
    #[test]
    fn the_controller_power_is_close_to_powf() {
        let mut state = 27u64;
        let mut norms = Vec::new();
        for _ in 0..2000 {
            let u = crate::stats::unit_f64(crate::seed::splitmix64(&mut state));
            norms.push(10f64.powf(-30.0 + 40.0 * u));
        }
        norms.sort_by(f64::total_cmp);
        let mut last = f64::INFINITY;
        for x in norms {
            let approx = exp2_approx(-0.1 * log2_approx(x));
            let exact = x.powf(-0.1);
            assert!(
                (approx / exact - 1.0).abs() < 2e-5,
                "{x}: {approx} vs {exact}"
            );
            assert!(approx <= last, "monotone at {x}");
            last = approx;
        }
        assert_eq!(step_factor(0.0), MAX_STEP_GROWTH);
        assert_eq!(step_factor(1e-310), MAX_STEP_GROWTH);
        assert_eq!(step_factor(f64::INFINITY), MIN_STEP_SHRINK);
        assert_eq!(step_factor(f64::NAN), MIN_STEP_SHRINK);
        assert!((step_factor(1.0) - 0.9).abs() < 1e-6);
    }

    #[test]
    fn tableau_is_diffsols() {
        let t = diffsol::Tableau::<f64>::tsit45();
        assert_eq!(t.s(), S);
        assert_eq!(t.order(), ORDER);
        for i in 0..S {
            assert_eq!(t.c()[i].to_bits(), C[i].to_bits(), "c[{i}]");
            assert_eq!(t.b()[i].to_bits(), B[i].to_bits(), "b[{i}]");
            assert_eq!(t.d()[i].to_bits(), D[i].to_bits(), "d[{i}]");
            for j in 0..S {
                assert_eq!(t.a(i, j).to_bits(), A[i][j].to_bits(), "a[{i}][{j}]");
            }
            let beta_t = t.beta_t().expect("tsit45 has dense output");
            for k in 0..4 {
                assert_eq!(
                    beta_t.as_col_slice(i)[k].to_bits(),
                    BETA[i][k].to_bits(),
                    "beta[{i}][{k}]"
                );
            }
        }
    }
}
