//! The agreement rule between an engine and a tight reference (issue 27): what "the native
//! engine delivers the tolerance it was asked for" means, measured.
//!
//! The reference is the same stage integrated by diffsol's `tsit45` at rtol 1e-12, atol
//! 1e-14 ([`reference()`]). A run at tolerance `rtol` agrees with it when:
//! - the event sequences are identical (kinds, in order);
//! - the state at every event and at the end agrees within 10 × rtol relative, component by
//!   component, relative to the larger of the reference value and that component's largest
//!   magnitude over the stage (its samples, and for the rates Ṡ and q their maxima: a rate
//!   passes through zero at every stop, where it has no relative error of its own);
//! - every maximum of docs/model.md §9 agrees within 10 × rtol relative;
//! - every event time, and the end time, agrees within 10 × rtol of the stage's duration,
//!   except the rotation's creep stop (a sliding rotation whose |q| falls to q_ε with viscous
//!   or quasi-static rotation): q approaches q_ε exponentially, so its switching function
//!   crosses zero at a shallow slope and the time is ill-conditioned while the state is not.
//!   For that event the state is checked, not the time, and so for the end of a stage that
//!   ends in equilibrium at it;
//! - a restart of the rotation right after its creep stop, and the creep stop that ends it,
//!   are left out of the event sequences (the states at the other events and at the end
//!   still agree, which bounds what the restart moved): the creep stop leaves the stuck
//!   rotation's reaction at its start threshold T_cap + c_q q_ε by construction, so whether
//!   and when it restarts is decided by rounding (diffsol at rtol 1e-12 and the native
//!   engine at 1e-12 restart one family member 10 ms and 45 ms after the stop, and the native
//!   engine at 1e-8 not at all).
//!
//! [`measure`] returns the worst relative error of each kind, so that a test asserts the rule
//! and the work-precision figure of docs/performance.md plots the same numbers.

use super::run::{run_stage, StageRun};
use super::spec::{Engine, EventKind, Peaks, SolverOptions, StageEvent, StageSpec, State};
use crate::params::RotationModel;

/// The reference tolerances: rtol 1e-12, atol 1e-14.
pub const REFERENCE_RTOL: f64 = 1e-12;
/// The reference's absolute tolerance.
pub const REFERENCE_ATOL: f64 = 1e-14;
/// The rule's factor: errors within `FACTOR × rtol`.
pub const FACTOR: f64 = 10.0;

/// The worst errors of one run against the reference, each relative as the module doc says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    /// Worst state error at an event or the end.
    pub state: f64,
    /// Where it is: (event index, or the number of events for the end; state component).
    pub state_at: (usize, usize),
    /// Worst event (or end) time error, relative to the stage's duration (creep stops left out).
    pub time: f64,
    /// Worst error of a maximum.
    pub peak: f64,
    /// Which maximum: |ξ̇|, |ζ̇|, |q|, P1..P5, |M| (0..9).
    pub peak_of: usize,
    /// Right-hand-side evaluations of the run.
    pub rhs_evals: usize,
}

impl Errors {
    /// The largest of the three errors.
    pub fn worst(&self) -> f64 {
        self.state.max(self.time).max(self.peak)
    }
}

/// `spec` with the solver set to `engine` at `rtol`, atol = rtol × 1e-2, no output grid.
pub fn at(spec: &StageSpec, engine: Engine, rtol: f64, atol: f64) -> StageSpec {
    let mut s = spec.clone();
    s.solver = SolverOptions {
        rtol,
        atol,
        output_interval_s: None,
        engine,
        ..spec.solver
    };
    s
}

/// The reference run of `spec`: diffsol at [`REFERENCE_RTOL`], [`REFERENCE_ATOL`].
pub fn reference(spec: &StageSpec) -> Result<StageRun, String> {
    let mut s = at(spec, Engine::Diffsol, REFERENCE_RTOL, REFERENCE_ATOL);
    s.solver.max_steps = s.solver.max_steps.max(1_000_000);
    run_stage(&s).map_err(|e| format!("reference: {e}"))
}

fn state_array(s: &State) -> [f64; 6] {
    [s.xi_m, s.zeta_m, s.s_m, s.s_dot_m_s, s.theta_rad, s.q_rad_s]
}

fn peak_array(p: &Peaks) -> [f64; 9] {
    [
        p.v_xi_m_s,
        p.v_zeta_m_s,
        p.q_rad_s,
        p.p_n[0],
        p.p_n[1],
        p.p_n[2],
        p.p_n[3],
        p.p_n[4],
        p.pipe_torque_n_m,
    ]
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    let d = (a - b).abs();
    let s = b.abs().max(scale);
    if s > 0.0 {
        d / s
    } else {
        f64::INFINITY
    }
}

/// Whether `kind` in `spec` is the rotation's creep stop (see the module doc).
fn creep_stop(spec: &StageSpec, kind: EventKind) -> bool {
    let c = &spec.constants;
    kind == EventKind::RotationStop
        && (c.rotation_viscosity_n_m_s_rad > 0.0 || c.rotation_model == RotationModel::QuasiStatic)
}

/// The events of `run` that the rule compares: all but a rotation's restart right after its
/// creep stop, and the creep stop that ends such a restart (see the module doc).
fn compared<'r>(spec: &StageSpec, run: &'r StageRun) -> Vec<&'r StageEvent> {
    let mut out = Vec::new();
    let (mut after_creep, mut restarted) = (false, false);
    for e in &run.events {
        let rotation = matches!(
            e.kind,
            EventKind::RotationStart(_) | EventKind::RotationStop
        );
        let skip = rotation && (after_creep || restarted);
        if rotation {
            (after_creep, restarted) = (creep_stop(spec, e.kind), after_creep && !restarted);
        }
        if !skip {
            out.push(e);
        }
    }
    out
}

/// Whether `run` restarts its rotation right after a creep stop: a stage whose later course
/// (events, end reason) is decided by rounding (see the module doc).
pub fn restarts_after_creep(spec: &StageSpec, run: &StageRun) -> bool {
    compared(spec, run).len() < run.events.len()
}

/// The errors of `run` (of `spec`) against `reference`; an error names the first difference
/// in the event sequence or the end reason.
pub fn measure(spec: &StageSpec, run: &StageRun, reference: &StageRun) -> Result<Errors, String> {
    let (ev_run, ev_ref) = (compared(spec, run), compared(spec, reference));
    let kinds = |r: &[&StageEvent]| r.iter().map(|e| e.kind).collect::<Vec<_>>();
    if kinds(&ev_run) != kinds(&ev_ref) {
        return Err(format!(
            "event sequences differ:\n  run       {:?}\n  reference {:?}",
            kinds(&ev_run),
            kinds(&ev_ref)
        ));
    }
    if run.outcome.end_reason != reference.outcome.end_reason {
        return Err(format!(
            "end reasons differ: {:?} vs {:?}",
            run.outcome.end_reason, reference.outcome.end_reason
        ));
    }
    let ref_final = &reference.outcome.final_sample;
    let mut scale = [0.0f64; 6];
    let seen = reference.trajectory.iter().map(|s| &s.state);
    for st in reference.events.iter().map(|e| &e.state).chain(seen) {
        for (s, v) in scale.iter_mut().zip(state_array(st)) {
            *s = s.max(v.abs());
        }
    }
    // the rates pass through zero at their stops: their scale is their largest magnitude
    let p = &reference.outcome.peaks;
    scale[3] = scale[3].max(p.v_xi_m_s.hypot(p.v_zeta_m_s));
    scale[5] = scale[5].max(p.q_rad_s);
    let duration = ref_final.t_s.max(f64::MIN_POSITIVE);
    let mut e = Errors {
        state: 0.0,
        state_at: (0, 0),
        time: 0.0,
        peak: 0.0,
        peak_of: 0,
        rhs_evals: run.outcome.stats.rhs_evals,
    };
    // a stage that ends at its creep stop inherits the stop's ill-conditioned time
    let final_timed = reference
        .events
        .last()
        .is_none_or(|e| !(creep_stop(spec, e.kind) && e.t_s == ref_final.t_s));
    let pairs = ev_run.iter().zip(&ev_ref);
    let states = pairs
        .map(|(a, b)| (a.t_s, b.t_s, a.state, b.state, !creep_stop(spec, b.kind)))
        .chain([(
            run.outcome.final_sample.t_s,
            ref_final.t_s,
            run.outcome.final_sample.state,
            ref_final.state,
            final_timed,
        )]);
    for (k, (ta, tb, sa, sb, timed)) in states.enumerate() {
        for (i, ((x, y), s)) in state_array(&sa)
            .iter()
            .zip(state_array(&sb))
            .zip(scale)
            .enumerate()
        {
            let r = rel(*x, y, s);
            if r > e.state {
                (e.state, e.state_at) = (r, (k, i));
            }
        }
        if timed {
            e.time = e.time.max((ta - tb).abs() / duration);
        }
    }
    let peaks = peak_array(&run.outcome.peaks);
    for (j, (x, y)) in peaks
        .iter()
        .zip(peak_array(&reference.outcome.peaks))
        .enumerate()
    {
        let r = rel(*x, y, 0.0);
        if r > e.peak {
            (e.peak, e.peak_of) = (r, j);
        }
    }
    Ok(e)
}

/// Runs `spec` on `engine` at `rtol` (atol = rtol × 1e-2) and measures it against
/// `reference`.
pub fn measure_at(
    spec: &StageSpec,
    reference: &StageRun,
    engine: Engine,
    rtol: f64,
) -> Result<Errors, String> {
    let s = at(spec, engine, rtol, rtol * 1e-2);
    let run = run_stage(&s).map_err(|e| format!("{engine:?} at rtol {rtol:e}: {e}"))?;
    measure(spec, &run, reference).map_err(|m| format!("{engine:?} at rtol {rtol:e}: {m}"))
}

/// Asserts the rule for `spec` on `engine` at each of `rtols`; returns the errors.
pub fn check(
    name: &str,
    spec: &StageSpec,
    engine: Engine,
    rtols: &[f64],
) -> Result<Vec<Errors>, String> {
    let reference = reference(spec).map_err(|m| format!("{name}: {m}"))?;
    let mut out = Vec::new();
    for &rtol in rtols {
        let e = measure_at(spec, &reference, engine, rtol).map_err(|m| format!("{name}: {m}"))?;
        if e.worst() > FACTOR * rtol {
            return Err(format!(
                "{name}: {engine:?} at rtol {rtol:e} misses the rule (limit {:e}): {e:?}\n  reference maxima {:?}",
                FACTOR * rtol,
                reference.outcome.peaks
            ));
        }
        out.push(e);
    }
    Ok(out)
}
