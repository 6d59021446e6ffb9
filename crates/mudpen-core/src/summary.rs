//! The stage summary of MODEL.md §9, accumulated from samples and events without storing them.
//!
//! Maxima are taken over every sample the driver emits (output grid, accepted steps, events)
//! and refined by a parabola through the largest sample and its two neighbours, so that a peak
//! between samples is not under-reported. A refinement never straddles an event.

use crate::dynamics::DofMode;
use crate::stage::spec::{EventKind, Sample, StageEvent, StageObserver, StageOutcome};

/// Solver statistics as reported in `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolverCounts {
    /// Accepted steps.
    pub steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Hybrid events.
    pub events: usize,
}

/// The summary of one stage (MODEL.md §9 `summary.json`).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Summary {
    /// Final ξ, m.
    pub x_final_m: f64,
    /// Final ζ, m (down positive).
    pub z_final_m: f64,
    /// Final translation S, m.
    pub s_final_m: f64,
    /// Final deflection θ, degrees.
    pub theta_final_deg: f64,
    /// Final depth below the seabed, m.
    pub depth_final_m: f64,
    /// max |ξ̇|, m/s.
    pub v_xi_max_m_s: f64,
    /// max |ζ̇|, m/s.
    pub v_zeta_max_m_s: f64,
    /// max |q|, deg/s.
    pub q_max_deg_s: f64,
    /// P1 at t = 0, N.
    pub p1_initial_n: f64,
    /// max P1, N.
    pub p1_max_n: f64,
    /// max P2, N.
    pub p2_max_n: f64,
    /// max P3, N.
    pub p3_max_n: f64,
    /// max P4, N.
    pub p4_max_n: f64,
    /// max P5, N.
    pub p5_max_n: f64,
    /// max |M|, N·m.
    pub pipe_torque_max_n_m: f64,
    /// Last time the translation stuck, s.
    pub t_translation_stop_s: Option<f64>,
    /// First time the rotation started, s.
    pub t_rotation_start_s: Option<f64>,
    /// Last time the rotation stuck, s.
    pub t_rotation_stop_s: Option<f64>,
    /// End time, s.
    pub t_end_s: f64,
    /// `equilibrium` or `time_limit`.
    pub end_reason: String,
    /// Solver statistics.
    pub solver: SolverCounts,
}

/// Running maximum of |f| with three-point parabolic refinement.
#[derive(Debug, Clone, Copy, Default)]
struct PeakTracker {
    best: f64,
    best_t: f64,
    left: Option<(f64, f64)>,
    right: Option<(f64, f64)>,
    last: Option<(f64, f64)>,
    pending: bool,
}

impl PeakTracker {
    fn push(&mut self, t: f64, v: f64) {
        let v = v.abs();
        if let Some((lt, _)) = self.last {
            if t <= lt {
                // duplicate time (event and grid at the same t): keep the later value only
                if v > self.best {
                    self.best = v;
                    self.best_t = t;
                    self.left = None;
                    self.right = None;
                    self.pending = false;
                }
                self.last = Some((t, v));
                return;
            }
        }
        if v > self.best {
            self.best = v;
            self.best_t = t;
            self.left = self.last;
            self.right = None;
            self.pending = true;
        } else if self.pending {
            self.right = Some((t, v));
            self.pending = false;
        }
        self.last = Some((t, v));
    }

    /// Breaks the neighbour chain (an event happened: derivatives may jump).
    fn cut(&mut self) {
        self.last = None;
        if self.pending {
            self.pending = false;
        }
    }

    fn value(&self) -> f64 {
        let (Some((t0, f0)), Some((t2, f2))) = (self.left, self.right) else {
            return self.best;
        };
        let (t1, f1) = (self.best_t, self.best);
        // Parabola through three points; vertex value.
        let d0 = t1 - t0;
        let d1 = t2 - t1;
        if d0 <= 0.0 || d1 <= 0.0 {
            return self.best;
        }
        let s0 = (f1 - f0) / d0;
        let s1 = (f2 - f1) / d1;
        let a = (s1 - s0) / (t2 - t0);
        if a >= 0.0 {
            return self.best;
        }
        // f(t) = f1 + b (t − t1) + a (t − t1)², with b the slope at t1.
        let b = s0 + a * d0;
        let tv = -b / (2.0 * a);
        if tv < -d0 || tv > d1 {
            return self.best;
        }
        let fv = f1 - b * b / (4.0 * a);
        if fv.is_finite() && fv >= f1 && fv <= f1 * (1.0 + 1e-2) + 1e-300 {
            fv
        } else {
            self.best
        }
    }
}

/// Accumulates a [`Summary`] as a [`StageObserver`].
#[derive(Debug, Clone, Default)]
pub struct SummaryBuilder {
    v_xi: PeakTracker,
    v_zeta: PeakTracker,
    q: PeakTracker,
    p: [PeakTracker; 5],
    pipe: PeakTracker,
    p1_initial: Option<f64>,
    t_translation_stop: Option<f64>,
    t_rotation_start: Option<f64>,
    t_rotation_stop: Option<f64>,
}

impl StageObserver for SummaryBuilder {
    fn on_sample(&mut self, s: &Sample) {
        let t = s.t_s;
        if self.p1_initial.is_none() {
            self.p1_initial = Some(s.forces.p1_n);
        }
        self.v_xi.push(t, s.v_xi_m_s);
        self.v_zeta.push(t, s.v_zeta_m_s);
        self.q.push(t, s.state.q_rad_s);
        let f = &s.forces;
        for (tr, v) in self
            .p
            .iter_mut()
            .zip([f.p1_n, f.p2_n, f.p3_n, f.p4_n, f.p5_n])
        {
            tr.push(t, v);
        }
        self.pipe.push(t, s.pipe_torque_n_m);
    }

    fn on_event(&mut self, e: &StageEvent) {
        for tr in [
            &mut self.v_xi,
            &mut self.v_zeta,
            &mut self.q,
            &mut self.pipe,
        ]
        .into_iter()
        .chain(self.p.iter_mut())
        {
            tr.cut();
        }
        match e.kind {
            EventKind::TranslationStop => self.t_translation_stop = Some(e.t_s),
            EventKind::RotationStart(m) if m != DofMode::Stuck => {
                self.t_rotation_start.get_or_insert(e.t_s);
            }
            EventKind::RotationStop => self.t_rotation_stop = Some(e.t_s),
            _ => {}
        }
    }
}

impl SummaryBuilder {
    /// Finishes the summary with the stage outcome.
    pub fn finish(self, outcome: &StageOutcome) -> Summary {
        let f = &outcome.final_sample;
        Summary {
            x_final_m: f.state.xi_m,
            z_final_m: f.state.zeta_m,
            s_final_m: f.state.s_m,
            theta_final_deg: f.state.theta_rad.to_degrees(),
            depth_final_m: f.depth_m,
            v_xi_max_m_s: self.v_xi.value(),
            v_zeta_max_m_s: self.v_zeta.value(),
            q_max_deg_s: self.q.value().to_degrees(),
            p1_initial_n: self.p1_initial.unwrap_or(f.forces.p1_n),
            p1_max_n: self.p[0].value(),
            p2_max_n: self.p[1].value(),
            p3_max_n: self.p[2].value(),
            p4_max_n: self.p[3].value(),
            p5_max_n: self.p[4].value(),
            pipe_torque_max_n_m: self.pipe.value(),
            t_translation_stop_s: self.t_translation_stop,
            t_rotation_start_s: self.t_rotation_start,
            t_rotation_stop_s: self.t_rotation_stop,
            t_end_s: f.t_s,
            end_reason: outcome.end_reason.label().to_string(),
            solver: SolverCounts {
                steps: outcome.stats.steps,
                rhs_evals: outcome.stats.rhs_evals,
                events: outcome.stats.events,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_refinement_recovers_a_peak_between_samples() {
        let mut p = PeakTracker::default();
        // f = 1 − (t − 0.35)², sampled at 0.1 spacing: true peak 1 at t = 0.35.
        for k in 0..8 {
            let t = k as f64 * 0.1;
            p.push(t, 1.0 - (t - 0.35) * (t - 0.35));
        }
        assert!((p.value() - 1.0).abs() < 1e-12, "{}", p.value());
    }

    #[test]
    fn monotone_signal_is_not_extrapolated() {
        let mut p = PeakTracker::default();
        for k in 0..5 {
            p.push(k as f64, k as f64);
        }
        assert_eq!(p.value(), 4.0);
    }
}
