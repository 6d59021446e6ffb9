//! Criterion benchmark of the ODE crate's own cost per step, to separate it from the model's.
//!
//! The same diffsol 0.19 `tsit45` set-up as the stage simulator (6 states, 4 root functions,
//! rtol 1e-6, atol 1e-8, step growth ≤ 10, shrink ≥ 0.2) on a right-hand side that costs almost
//! nothing: three undamped oscillators, y₂ₖ' = y₂ₖ₊₁, y₂ₖ₊₁' = −ω² y₂ₖ, integrated over a time
//! chosen so that the solver takes about as many steps as the baseline stage (26). The root
//! functions are constants (they never cross), so the root finder checks every step but never
//! locates. What the benchmark measures is therefore diffsol's per-step work: stage
//! accumulation, error norm, step control, dense-output bookkeeping and root checks.
//!
//! - `diffsol_null/tsit45_roots`: with the 4 root functions, as the stage simulator runs;
//! - `diffsol_null/tsit45_no_roots`: without them;
//! - `diffsol_null/tsit45_roots_one_step`: the same set-up stopped after its first step (to
//!   10 µs of simulated time): problem and solver construction plus one step.
//!
//! Steps and RHS evaluations per run are printed once at start-up. The cost per step is
//! (median of `tsit45_roots` − median of `tsit45_roots_one_step`) / (steps − 1).

use criterion::{criterion_group, criterion_main, Criterion};
use diffsol::{NalgebraMat, OdeBuilder, OdeSolverConfig, OdeSolverMethod, OdeSolverStopReason};
use std::cell::Cell;
use std::hint::black_box;

type M = NalgebraMat<f64>;

const OMEGA: f64 = 2.0 * std::f64::consts::PI;
const T_END: f64 = 0.75;
/// A stop time inside the first step (h0 = 1e-4 s).
const T_ONE_STEP: f64 = 1e-5;

fn rhs(y: &[f64], dy: &mut [f64]) {
    for k in 0..3 {
        dy[2 * k] = y[2 * k + 1];
        dy[2 * k + 1] = -OMEGA * OMEGA * y[2 * k];
    }
}

/// Steps `solver` to `t_end`; returns (steps, y0 at the end).
fn drive<'a, Eqn, S>(mut solver: S, t_end: f64) -> (usize, f64)
where
    Eqn: diffsol::OdeEquations<V = diffsol::NalgebraVec<f64>, T = f64> + 'a,
    S: OdeSolverMethod<'a, Eqn>,
{
    let config = solver.config_mut().as_base_mut();
    *config.maximum_timestep_growth = 10.0;
    *config.minimum_timestep_shrink = 0.2;
    solver.set_stop_time(t_end).expect("stop time");
    loop {
        match solver.step().expect("step") {
            OdeSolverStopReason::TstopReached => break,
            OdeSolverStopReason::InternalTimestep => {}
            OdeSolverStopReason::RootFound(..) => unreachable!("constant roots"),
        }
    }
    let st = solver.get_statistics();
    let y0 = diffsol::Vector::get_index(solver.state().y, 0);
    (st.number_of_steps, y0)
}

/// Integrates the null problem to `t_end`, with or without the 4 constant root functions.
fn run(with_roots: bool, t_end: f64) -> (usize, usize, f64) {
    let count = Cell::new(0usize);
    let builder = OdeBuilder::<M>::new()
        .t0(0.0)
        .h0(1e-4)
        .rtol(1e-6)
        .atol([1e-8; 6])
        .rhs(|y: &[f64], _p: &[f64], _t: f64, dy: &mut [f64]| {
            count.set(count.get() + 1);
            rhs(y, dy)
        })
        .init(
            |_p: &[f64], _t: f64, y: &mut [f64]| {
                y.copy_from_slice(&[1.0, 0.0, 0.5, 0.0, 0.25, 0.0])
            },
            6,
        );
    let (steps, y0) = if with_roots {
        let problem = builder
            .root(
                |_y: &[f64], _p: &[f64], _t: f64, g: &mut [f64]| g.fill(1.0),
                4,
            )
            .build()
            .expect("problem builds");
        drive(problem.tsit45().expect("solver builds"), t_end)
    } else {
        let problem = builder.build().expect("problem builds");
        drive(problem.tsit45().expect("solver builds"), t_end)
    };
    (steps, count.get(), y0)
}

fn null(c: &mut Criterion) {
    for (with_roots, t_end) in [(true, T_END), (false, T_END), (true, T_ONE_STEP)] {
        let (steps, rhs, y0) = run(with_roots, t_end);
        eprintln!(
            "diffsol null problem to t = {t_end} s (roots: {with_roots}): {steps} steps, \
             {rhs} RHS evaluations, y0(T) = {y0:.6} (exact {:.6})",
            (OMEGA * t_end).cos()
        );
    }
    let mut g = c.benchmark_group("diffsol_null");
    g.bench_function("tsit45_roots", |b| b.iter(|| run(black_box(true), T_END)));
    g.bench_function("tsit45_no_roots", |b| {
        b.iter(|| run(black_box(false), T_END))
    });
    g.bench_function("tsit45_roots_one_step", |b| {
        b.iter(|| run(black_box(true), T_ONE_STEP))
    });
    g.finish();
}

criterion_group!(benches, null);
criterion_main!(benches);
