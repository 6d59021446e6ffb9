//! The stage summary of docs/model.md §9, accumulated from samples and events without storing them.
//!
//! The summary holds typed values: angles in radians, the end reason as an [`EndReason`], and
//! `Option`s for times that may never happen. The JSON shape of `summary.json` (degrees, the
//! `end_reason` strings) is the I/O layer's job.
//!
//! Maxima are found by the simulator on the integrator's dense output, including the partial
//! step that ends at an event (see [`crate::stage::Peaks`]), and are never extrapolated; the
//! builder takes the larger of those and of the samples it sees.

use super::spec::{EndReason, EventKind, Sample, StageEvent, StageObserver, StageOutcome};
use crate::dynamics::DofMode;

/// Solver statistics of a stage summary (reported in `summary.json`).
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

/// The summary of one stage (docs/model.md §9), in typed values: SI units with angles in
/// radians, and an [`EndReason`]. [`Summary::theta_final_deg`] and [`Summary::q_max_deg_s`]
/// give the two angles in the degrees that `summary.json` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Final ξ, m.
    pub x_final_m: f64,
    /// Final ζ, m (down positive).
    pub z_final_m: f64,
    /// Final translation S, m.
    pub s_final_m: f64,
    /// Final deflection θ, rad.
    pub theta_final_rad: f64,
    /// Final depth below the seabed, m.
    pub depth_final_m: f64,
    /// max |ξ̇|, m/s.
    pub v_xi_max_m_s: f64,
    /// max |ζ̇|, m/s.
    pub v_zeta_max_m_s: f64,
    /// max |q|, rad/s.
    pub q_max_rad_s: f64,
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
    /// Why the stage ended.
    pub end_reason: EndReason,
    /// Solver statistics.
    pub solver: SolverCounts,
}

impl Summary {
    /// Final deflection θ, degrees.
    pub fn theta_final_deg(&self) -> f64 {
        self.theta_final_rad.to_degrees()
    }

    /// max |q|, deg/s.
    pub fn q_max_deg_s(&self) -> f64 {
        self.q_max_rad_s.to_degrees()
    }
}

/// Running maximum of |f| over the samples.
#[derive(Debug, Clone, Copy, Default)]
struct PeakTracker {
    best: f64,
}

impl PeakTracker {
    fn push(&mut self, _t: f64, v: f64) {
        let v = v.abs();
        if v > self.best {
            self.best = v;
        }
    }

    /// The larger of the samples' maximum and the maximum found on the dense output.
    fn value(&self, on_dense_output: f64) -> f64 {
        self.best.max(on_dense_output)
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
        let pk = &outcome.peaks;
        Summary {
            x_final_m: f.state.xi_m,
            z_final_m: f.state.zeta_m,
            s_final_m: f.state.s_m,
            theta_final_rad: f.state.theta_rad,
            depth_final_m: f.depth_m,
            v_xi_max_m_s: self.v_xi.value(pk.v_xi_m_s),
            v_zeta_max_m_s: self.v_zeta.value(pk.v_zeta_m_s),
            q_max_rad_s: self.q.value(pk.q_rad_s),
            p1_initial_n: self.p1_initial.unwrap_or(f.forces.p1_n),
            p1_max_n: self.p[0].value(pk.p_n[0]),
            p2_max_n: self.p[1].value(pk.p_n[1]),
            p3_max_n: self.p[2].value(pk.p_n[2]),
            p4_max_n: self.p[3].value(pk.p_n[3]),
            p5_max_n: self.p[4].value(pk.p_n[4]),
            pipe_torque_max_n_m: self.pipe.value(pk.pipe_torque_n_m),
            t_translation_stop_s: self.t_translation_stop,
            t_rotation_start_s: self.t_rotation_start,
            t_rotation_stop_s: self.t_rotation_stop,
            t_end_s: f.t_s,
            end_reason: outcome.end_reason,
            solver: SolverCounts {
                steps: outcome.stats.steps,
                rhs_evals: outcome.stats.rhs_evals,
                events: outcome.stats.events,
            },
        }
    }
}
