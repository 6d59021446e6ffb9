//! The dense output of an accepted step: the Tsitouras 5(4) dense-output polynomials and the
//! [`Segment`] every step leaves, which the summary's maxima and the event search evaluate.
//!
//! Each sum is written in diffsol 0.19's order of floating-point operations, so a native
//! step's dense output is diffsol's bit for bit (see the native engine, `tsit5`).
#![allow(clippy::needless_range_loop)]

use super::model::Hybrid;
use super::spec::NSTATES;

const N: usize = NSTATES;
/// Stages of the Tsitouras 5(4) pair.
pub(crate) const S: usize = 7;

/// Dense output: stage i's weight is Σ_k BETA[i][k] θ^(k+1).
pub(crate) const BETA: [[f64; 4]; S] = [
    [1.0, -2.76370619727483, 2.91325546182191, -1.05308849772902],
    [0.0, 0.1317, -0.2234, 0.1017],
    [0.0, 3.93029623689475, -5.9410338721315, 2.49062728565125],
    [0.0, -12.4110771669337, 30.3381886302823, -16.5481028892449],
    [0.0, 37.509313416511, -88.1789048947664, 47.3795219628193],
    [0.0, -27.8965262891973, 65.0918946747937, -34.8706578614966],
    [0.0, 1.5, -4.0, 2.5],
];

/// The dense-output weights at θ.
#[inline]
pub(crate) fn weights(theta: f64) -> [f64; S] {
    let mut w = [0.0; S];
    for (wi, row) in w.iter_mut().zip(&BETA) {
        let mut theta_pow = theta;
        let mut acc = 0.0;
        for r in row {
            acc += *r * theta_pow;
            theta_pow *= theta;
        }
        *wi = acc;
    }
    w
}

/// y + Σ_{j<m} w_j k_j in diffsol's order: (k_0 w_0 + y) + k_1 w_1 + …
#[inline(always)]
fn combine(y: &[f64; N], k: &[[f64; N]; S], w: &[f64], m: usize) -> [f64; N] {
    combine_from::<0>(y, k, w, m)
}

/// [`combine`] on components `LO..`; the others are y's (their k are zero in the reduced
/// phase, so this is what the full sum gives, up to the sign of a zero).
#[inline(always)]
fn combine_from<const LO: usize>(y: &[f64; N], k: &[[f64; N]; S], w: &[f64], m: usize) -> [f64; N] {
    let mut out = *y;
    for i in LO..N {
        let mut acc = k[0][i] * w[0] + y[i];
        for j in 1..m {
            acc += k[j][i] * w[j];
        }
        out[i] = acc;
    }
    out
}

/// The dense output of a step from `y0` with increments `diff` (h·k_i), at θ in [0, 1].
#[inline]
pub(crate) fn dense_at(y0: &[f64; N], diff: &[[f64; N]; S], theta: f64) -> [f64; N] {
    combine(y0, diff, &weights(theta), S)
}

/// [`dense_at`] on the components `need` names; the others are y0's. (Each component is
/// its own sum, so a computed one is bit for bit [`dense_at`]'s.)
#[inline]
pub(crate) fn dense_at_some(
    y0: &[f64; N],
    diff: &[[f64; N]; S],
    theta: f64,
    need: &[bool; N],
) -> [f64; N] {
    let w = weights(theta);
    let mut out = *y0;
    for i in 0..N {
        if need[i] {
            let mut acc = diff[0][i] * w[0] + y0[i];
            for j in 1..S {
                acc += diff[j][i] * w[j];
            }
            out[i] = acc;
        }
    }
    out
}

/// How a [`Segment`]'s data evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Basis {
    /// `data` are the step's h·k_i; the weights are the Tsitouras dense-output polynomials.
    Tsit5,
    /// `data[0..4]` are y(θ) − y0 at θ = 1/4, 1/2, 3/4, 1: the same quartic, by Lagrange.
    Nodes,
}

/// The dense output of one accepted step, with the hybrid state it was integrated in.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Segment {
    pub(crate) t0: f64,
    pub(crate) t1: f64,
    pub(crate) y0: [f64; N],
    pub(crate) data: [[f64; N]; 7],
    pub(crate) basis: Basis,
    pub(crate) hybrid: Hybrid,
}

impl Segment {
    /// [`Self::at`] on the components `need` names (the others are not valid): what a
    /// search for one quantity's maximum reads.
    pub(crate) fn at_some(&self, t: f64, need: &[bool; N]) -> [f64; N] {
        match self.basis {
            Basis::Tsit5 => {
                let dt = self.t1 - self.t0;
                let theta = if dt == 0.0 { 1.0 } else { (t - self.t0) / dt };
                dense_at_some(&self.y0, &self.data, theta, need)
            }
            Basis::Nodes => self.at(t),
        }
    }

    /// The state at `t` in [t0, t1].
    pub(crate) fn at(&self, t: f64) -> [f64; N] {
        let dt = self.t1 - self.t0;
        let theta = if dt == 0.0 { 1.0 } else { (t - self.t0) / dt };
        match self.basis {
            Basis::Tsit5 => dense_at(&self.y0, &self.data, theta),
            Basis::Nodes => {
                let nodes = [0.0, 0.25, 0.5, 0.75, 1.0];
                let mut out = self.y0;
                for k in 1..5 {
                    let mut l = 1.0;
                    for (m, &tm) in nodes.iter().enumerate() {
                        if m != k {
                            l *= (theta - tm) / (nodes[k] - tm);
                        }
                    }
                    for (o, d) in out.iter_mut().zip(&self.data[k - 1]) {
                        *o += l * d;
                    }
                }
                out
            }
        }
    }
}
