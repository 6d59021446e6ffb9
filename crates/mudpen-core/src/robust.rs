//! Robust planning: the schedule that succeeds on the most sampled seabeds, not only on the
//! nominal one.
//!
//! A schedule planned on the nominal seabed threads the hull when the soil is as surveyed;
//! a small shift of a layer boundary changes which soil each steer stage deflects in, and
//! the plan misses. This module scores candidate schedules by their **open-loop success
//! rate** over N sampled seabeds and returns the best one:
//!
//! - **candidates** ([`candidates`]): the nominal optimum ([`plan`]); the nominal problem
//!   re-planned with a margin on the clearance and a tighter exit window (a plan with slack
//!   survives more seabeds); and the optimum of each of a few *other* sampled seabeds (the
//!   scenario approach: a plan that is right for a plausible seabed). All come from the
//!   planner's public entry point, so every candidate is a simulated, checked schedule;
//! - **scoring** ([`score`]): each candidate drilled blind in each scoring seabed
//!   ([`crate::ensemble::open_loop`]); a success keeps the clearance and reaches the exit
//!   window. Every candidate meets the *same* seabeds (common random numbers), so the
//!   differences between candidates are not sampling noise between seabed sets. The
//!   seabeds that generate candidates are distinct from the scoring ones, so no candidate is
//!   scored on the seabed it was planned for;
//! - **choice** ([`robust_plan`]): most successes; ties go to the nominal optimum, then to
//!   fewer stages, then to the shorter bore.
//!
//! The caller draws the seabeds (the I/O layer owns the random streams); everything here is
//! pure and deterministic: the scores are integer counts collected in order, so the answer
//! does not depend on the thread count.
//!
//! It implements no equation of the paper; the physics is [`crate::bore`] and
//! [`crate::planner`].

use rayon::prelude::*;

use crate::bore::BoreStage;
use crate::ensemble::open_loop;
use crate::error::StageError;
use crate::planner::{plan, Plan, ValidWreckSpec, WreckSpec};
use crate::stats::{wilson_interval, Z95};

/// Settings of the candidate generation.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustOptions {
    /// Extra clearance of the margin candidates, m (each gives one candidate). Default
    /// [0.2, 0.4, 0.8] m: fractions of the boundary uncertainty a shipped ensemble has.
    pub clearance_margins_m: Vec<f64>,
    /// Factor on the exit tolerance of the margin candidates (0 < f ≤ 1). Default 0.5.
    pub exit_tolerance_factor: f64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            clearance_margins_m: vec![0.2, 0.4, 0.8],
            exit_tolerance_factor: 0.5,
        }
    }
}

/// A candidate schedule and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// `nominal`, `margin +0.4 m` or `seabed 3` (the generating seabed's index).
    pub label: String,
    /// The schedule.
    pub schedule: Vec<BoreStage>,
    /// Whether the planner judged it feasible on the seabed it was planned for.
    pub feasible_as_planned: bool,
}

/// A candidate's open-loop record over the scoring seabeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Seabeds drilled without a simulation error.
    pub evaluated: usize,
    /// Successes among them.
    pub successes: usize,
    /// Seabeds whose simulation failed (counted as neither).
    pub failed: usize,
}

impl Score {
    /// The success rate (`None` without evaluated seabeds).
    pub fn rate(&self) -> Option<f64> {
        (self.evaluated > 0).then(|| self.successes as f64 / self.evaluated as f64)
    }

    /// The Wilson 95 % interval of the rate.
    pub fn ci95(&self) -> (f64, f64) {
        wilson_interval(self.successes as u64, self.evaluated as u64, Z95)
    }

    /// The score of one schedule's drills: each outcome is `Some(success)` for a seabed
    /// drilled without a simulation error, `None` for one whose simulation failed.
    ///
    /// ```
    /// use mudpen_core::robust::Score;
    /// let s = Score::of_outcomes([Some(true), Some(false), None, Some(true)]);
    /// assert_eq!((s.evaluated, s.successes, s.failed), (3, 2, 1));
    /// ```
    pub fn of_outcomes(outcomes: impl IntoIterator<Item = Option<bool>>) -> Score {
        let mut s = Score {
            evaluated: 0,
            successes: 0,
            failed: 0,
        };
        for o in outcomes {
            match o {
                Some(ok) => {
                    s.evaluated += 1;
                    s.successes += usize::from(ok);
                }
                None => s.failed += 1,
            }
        }
        s
    }
}

/// The open-loop score of `schedule` over `seabeds` (each a sampled wreck, validated once
/// when it was drawn, never again per candidate).
pub fn score(schedule: &[BoreStage], seabeds: &[ValidWreckSpec]) -> Score {
    let outcomes: Vec<Option<bool>> = seabeds
        .par_iter()
        .map(|t| open_loop(t, schedule).ok().map(|o| o.success))
        .collect();
    Score::of_outcomes(outcomes)
}

/// The candidate schedules (see the module doc): the nominal optimum first, then the margin
/// plans, then the optimum of each of `generators` (sampled seabeds, not the scoring ones).
/// A candidate equal to an earlier one is dropped; so is a plan with an empty schedule.
pub fn candidates(
    nominal: &WreckSpec,
    generators: &[ValidWreckSpec],
    opts: &RobustOptions,
) -> Result<(Plan, Vec<Candidate>), StageError> {
    let p0 = plan(nominal)?;
    let mut specs: Vec<(String, WreckSpec)> = Vec::new();
    for m in &opts.clearance_margins_m {
        specs.push((
            format!("margin +{m} m"),
            WreckSpec {
                clearance_m: nominal.clearance_m + m,
                exit_tolerance_m: nominal.exit_tolerance_m * opts.exit_tolerance_factor,
                ..nominal.clone()
            },
        ));
    }
    for (i, g) in generators.iter().enumerate() {
        specs.push((format!("seabed {i}"), g.spec().clone()));
    }
    let plans: Vec<Result<Plan, StageError>> = specs.par_iter().map(|(_, w)| plan(w)).collect();
    let mut out = vec![Candidate {
        label: "nominal".into(),
        schedule: p0.report.schedule.clone(),
        feasible_as_planned: p0.report.feasible,
    }];
    for ((label, _), p) in specs.into_iter().zip(plans) {
        let p = p?;
        let s = p.report.schedule;
        if s.is_empty() || out.iter().any(|c| c.schedule == s) {
            continue;
        }
        out.push(Candidate {
            label,
            schedule: s,
            feasible_as_planned: p.report.feasible,
        });
    }
    Ok((p0, out))
}

/// The answer of [`robust_plan`].
#[derive(Debug, Clone, PartialEq)]
pub struct RobustPlan {
    /// The nominal optimum (the planner's answer on the nominal seabed).
    pub nominal: Plan,
    /// Every candidate with its score, in generation order (the nominal optimum first).
    pub scored: Vec<(Candidate, Score)>,
    /// Index of the chosen candidate in `scored`.
    pub best: usize,
}

impl RobustPlan {
    /// The chosen candidate and its score.
    pub fn chosen(&self) -> &(Candidate, Score) {
        &self.scored[self.best]
    }
}

/// The index of the most robust of the scored candidates (the nominal optimum first, as
/// [`candidates`] gives them): most successes, then the nominal optimum, then fewer stages,
/// then the shorter drilled length (the sum of the schedule's drill lengths); the first of
/// equals. 0 for an empty list.
pub fn most_robust(scored: &[(Candidate, Score)]) -> usize {
    let drilled = |s: &[BoreStage]| -> f64 {
        s.iter()
            .map(|x| match x {
                BoreStage::Drill { length_m } => *length_m,
                BoreStage::Steer { .. } => 0.0,
            })
            .sum()
    };
    let mut best = 0;
    for (i, (c, s)) in scored.iter().enumerate().skip(1) {
        let (bc, bs) = &scored[best];
        let better = s.successes > bs.successes
            || (s.successes == bs.successes
                && best != 0
                && (c.schedule.len(), drilled(&c.schedule))
                    < (bc.schedule.len(), drilled(&bc.schedule)));
        if better {
            best = i;
        }
    }
    best
}

/// Scores the [`candidates`] over `seabeds` and picks the most robust: most successes, then
/// the nominal optimum, then fewer stages, then the shorter bore (the length on the nominal
/// seabed is not simulated again: the schedule's drilled length decides, the sum of its
/// drill lengths).
pub fn robust_plan(
    nominal: &WreckSpec,
    generators: &[ValidWreckSpec],
    seabeds: &[ValidWreckSpec],
    opts: &RobustOptions,
) -> Result<RobustPlan, StageError> {
    let (p0, cands) = candidates(nominal, generators, opts)?;
    let scored: Vec<(Candidate, Score)> = cands
        .into_iter()
        .map(|c| {
            let s = score(&c.schedule, seabeds);
            (c, s)
        })
        .collect();
    let best = most_robust(&scored);
    Ok(RobustPlan {
        nominal: p0,
        scored,
        best,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::scaled_layers;

    /// The planner tests' 22 m box hull, at the search's tolerance.
    fn wreck() -> WreckSpec {
        use crate::bore::BoreSpec;
        use crate::planner::{HullProfile, SearchOptions};
        use crate::stage::StageSpec;
        let base = StageSpec::paper_baseline();
        WreckSpec {
            bore: BoreSpec {
                constants: base.constants,
                plate: base.plate,
                layers: base.seabed.layers.clone(),
                entry_m: nalgebra::Vector3::new(0.0, 0.0, 1.0),
                entry_inc_rad: 70f64.to_radians(),
                entry_azi_rad: 0.0,
                solver: crate::stage::SolverOptions {
                    output_interval_s: Some(0.01),
                    rtol: 1e-6,
                    atol: 1e-8,
                    ..base.solver
                },
                drill_station_spacing_m: 0.5,
            },
            hull: HullProfile::boxed(30.0, 22.0, 3.0, 2.0),
            exit_m: nalgebra::Vector3::new(60.0, 0.0, 1.0),
            // the exit 1 m down: a pit, as every wreck's exit was before seabed exits
            exit_kind: crate::planner::ExitKind::Pit,
            exit_tolerance_m: 0.5,
            clearance_m: 1.5,
            min_bend_radius_m: 10.0,
            bend_window_m: 3.0,
            max_stages: 25,
            propulsion_min_n: 1500.0,
            propulsion_max_n: 3500.0,
            search: SearchOptions {
                propulsion_levels: 2,
                spacing_levels: 4,
                ..SearchOptions::default()
            },
        }
    }

    /// The nominal optimum scores 100 % on seabeds equal to the nominal one, and the robust
    /// choice never scores below the nominal optimum on the scoring seabeds (it is one of
    /// the candidates, and ties go to it).
    #[test]
    fn robust_choice_never_scores_below_the_nominal_optimum() {
        let w = wreck();
        let same = vec![ValidWreckSpec::new(w.clone()).unwrap(); 3];
        let r = robust_plan(&w, &[], &same, &RobustOptions::default()).unwrap();
        let (c0, s0) = &r.scored[0];
        assert_eq!(c0.label, "nominal");
        if c0.feasible_as_planned {
            assert_eq!(s0.successes, 3);
        }
        let stronger: Vec<ValidWreckSpec> = [0.8, 1.0, 1.25]
            .iter()
            .map(|k| {
                ValidWreckSpec::new(WreckSpec {
                    bore: crate::bore::BoreSpec {
                        layers: scaled_layers(&w.bore.layers, &[*k]),
                        ..w.bore.clone()
                    },
                    ..w.clone()
                })
                .unwrap()
            })
            .collect();
        let r = robust_plan(&w, &stronger[..1], &stronger, &RobustOptions::default()).unwrap();
        assert!(r.chosen().1.successes >= r.scored[0].1.successes);
        // the score is an integer count over the same seabeds: recomputing gives the same
        for (c, s) in &r.scored {
            assert_eq!(score(&c.schedule, &stronger), *s);
        }
    }
}
