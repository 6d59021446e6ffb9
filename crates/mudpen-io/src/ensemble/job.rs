//! A job ensemble (`kind = "job"`, `docs/job.md` § The job's success rate): one sample is one
//! site. The seabed is drawn once, and every wire of the job is drilled in the drilling order
//! with the surveyed closed loop, each judged in 3D among the bores as drilled before it.
//!
//! **Policies**, on the same drawn seabed and the same survey noise:
//! - `closed`: each wire drilled with the surveyed closed loop from the nominal seabed (with
//!   `[ensemble.closed_loop.learning]`, learning within the wire);
//! - `learn` (with learning): the same, with learning **across wires**: the seabed fitted on
//!   the wires already drilled is the next wire's nominal seabed, for its plan (planned again
//!   when the nominal plan fails on it) and for its re-plans;
//! - `oracle` (with `oracle = true`): each wire planned knowing the drawn seabed, the ceiling.
//!
//! **Re-drills.** A wire whose bore fails (any constraint, in 3D or in its wire frame) is
//! drilled again from its entry, up to `[ensemble.job] redrills` times. It is planned again
//! on the seabed fitted on the failed attempt (with learning), among the bores drilled, with
//! the failed bore as one more obstacle that the plan keeps a hole's diameter beneath
//! (`site::plan`'s module doc); the failed bore shares the launch pit, so it steers the plan
//! and is not judged for separation. A failed bore that is not drilled again stays in the
//! ground, an obstacle for the wires after it.
//!
//! **Success** of a wire: the bore as drilled meets, in its wire frame, the stage budget, the
//! propulsion and bend limits and the bit staying in the soil up to a seabed exit (the core's
//! judge, [`mudpen_core::ensemble::job_loop`]), and in 3D the clearance to the hull mesh,
//! the exit through the mudline within the tolerance, and the separation from every bore
//! drilled before it (`site::plan`'s judge). The job succeeds when every wire does.

use std::fmt;
use std::sync::Arc;

use mudpen_core::ensemble::{job_loop, JobTrace, SurveyedLoop};
use mudpen_core::learning::{composed_factors, scaled_layers};
use mudpen_core::params::BitConstants;
use mudpen_core::planner::{ValidWreckSpec, WreckSpec};
use mudpen_core::soil::Layer;
use mudpen_core::stats::standard_normal;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::job::plan::JobPlan;
use crate::job::Job;
use crate::site::plan::{
    judge_3d_among, plan_wire_with, stations_to_site, Obstacle, Obstacles, SeabedOverride, SitePlan,
};

/// The base of a job ensemble.
#[derive(Clone)]
pub struct JobBase {
    /// The job.
    pub job: Arc<Job>,
    /// The surveyed closed loop every wire is drilled with.
    pub surveyed: SurveyedLoop,
    /// Also learn within each wire, and drill the job again learning across wires.
    pub learning: bool,
    /// Also plan each wire knowing the drawn seabed.
    pub oracle: bool,
    /// How many times a failed wire is drilled again.
    pub redrills: u32,
    /// The job's bit constants (the first wire's wire-frame job's).
    pub constants: BitConstants,
    /// The job's layers below the mudline.
    pub layers: Vec<Layer>,
}

impl fmt::Debug for JobBase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("JobBase")
            .field("job", &self.job.path)
            .field("toml", &self.job.toml)
            .field("surveyed", &self.surveyed)
            .field("learning", &self.learning)
            .field("oracle", &self.oracle)
            .field("redrills", &self.redrills)
            .field("constants", &self.constants)
            .field("layers", &self.layers)
            .finish()
    }
}

impl PartialEq for JobBase {
    fn eq(&self, o: &Self) -> bool {
        self.job.path == o.job.path
            && self.job.toml == o.job.toml
            && self.surveyed == o.surveyed
            && self.learning == o.learning
            && self.oracle == o.oracle
            && self.redrills == o.redrills
            && self.constants == o.constants
            && self.layers == o.layers
    }
}

impl JobBase {
    /// The policies of a row, in column order: `closed`, then `learn` with learning, then
    /// `oracle` with the oracle.
    pub fn loops(&self) -> Vec<&'static str> {
        let mut v = vec!["closed"];
        if self.learning {
            v.push("learn");
        }
        if self.oracle {
            v.push("oracle");
        }
        v
    }
}

/// What one policy did on one sampled site.
#[derive(Debug, Clone, PartialEq)]
pub struct JobOutcome {
    /// Each wire's success, in `[[wires]]` order.
    pub success: Vec<bool>,
    /// Re-drills made (0 for the oracle).
    pub redrills: u32,
}

impl JobOutcome {
    /// Every wire threaded.
    pub fn all(&self) -> bool {
        self.success.iter().all(|&s| s)
    }
}

/// The drawn seabed of a sample.
struct Drawn<'a> {
    constants: &'a BitConstants,
    layers: &'a [Layer],
}

/// A wire-frame job with the drawn seabed, judged in its frame only on what the 3D judge does
/// not measure: no clearance required (the mesh's is judged in 3D) and any exit miss (the
/// exit through the mudline is judged in 3D).
fn truth_of(plan: &SitePlan, d: &Drawn) -> Result<ValidWreckSpec, String> {
    drawn_truth(plan, d.constants, d.layers)
}

/// [`truth_of`] for the drawn `constants` and `layers`: the wire-frame job a bore drilled from
/// `plan` meets in the drawn seabed (shared with a bore ensemble of a wire, `super::wire`).
pub(crate) fn drawn_truth(
    plan: &SitePlan,
    constants: &BitConstants,
    layers: &[Layer],
) -> Result<ValidWreckSpec, String> {
    revalidated(plan, |w| {
        w.bore.constants = *constants;
        w.bore.layers = layers.to_vec();
        w.clearance_m = 0.0;
        w.exit_tolerance_m = 1.0e3;
    })
}

/// A plan's wire-frame job changed by `edit` and validated again, under the plan's mudline
/// and layer horizons (which [`ValidWreckSpec::new`] does not carry).
fn revalidated(
    plan: &SitePlan,
    edit: impl FnOnce(&mut WreckSpec),
) -> Result<ValidWreckSpec, String> {
    let mut w: WreckSpec = plan.spec.spec().clone();
    edit(&mut w);
    ValidWreckSpec::new(w)
        .and_then(|v| v.with_mudline(plan.spec.bore().mudline().clone()))
        .and_then(|v| v.with_horizons(plan.spec.bore().horizons().clone()))
        .map_err(|e| e.to_string())
}

/// What drills a sample's wires: the job and the drawn seabed.
struct Drilling<'a> {
    base: &'a JobBase,
    drawn: &'a Drawn<'a>,
}

/// A wire drilled (and re-drilled): its success, the last bore as drilled (site frame), the
/// re-drills and the fitted layer factors (relative to the site's nominal seabed).
struct WireResult {
    success: bool,
    stations: Vec<mudpen_core::bore::BoreStation>,
    redrills: u32,
    factors: Option<Vec<f64>>,
}

impl Drilling<'_> {
    /// Drills wire `i` by the closed loop, among the bores `drilled`, from its nominal plan and
    /// the layer factors `factors` believed so far.
    fn wire<F: FnMut() -> f64>(
        &self,
        i: usize,
        nominal: &SitePlan,
        drilled: &[Obstacle],
        mut factors: Option<Vec<f64>>,
        normal: &mut F,
    ) -> Result<WireResult, String> {
        let job = &self.base.job;
        let w = &job.wires[i];
        let hole = 2.0 * w.wire.hole_radius_m;
        let mut own_failed: Vec<Obstacle> = Vec::new();
        let mut redrills = 0;
        loop {
            let believed = factors
                .as_ref()
                .map(|f| scaled_layers(&self.base.layers, f));
            let start = match (&believed, own_failed.is_empty()) {
                (None, true) => nominal.clone(),
                _ => {
                    let layers = believed.as_deref().unwrap_or(&self.base.layers);
                    let mut start = None;
                    if own_failed.is_empty() {
                        // the nominal plan, if it still holds on the believed seabed
                        let v = revalidated(nominal, |w| w.bore.layers = layers.to_vec())?;
                        let r = v
                            .replay(&nominal.report.schedule)
                            .map_err(|e| e.to_string())?;
                        if r.feasible {
                            start = Some(nominal.clone());
                        }
                    }
                    match start {
                        Some(s) => s,
                        None => {
                            let obs = Obstacles {
                                bores: drilled.iter().chain(&own_failed).cloned().collect(),
                                separation_m: job.separation_m,
                            };
                            let seabed = SeabedOverride {
                                constants: &self.base.constants,
                                layers,
                            };
                            plan_wire_with(&w.wire, &obs, Some(seabed))
                                .map_err(|e| format!("{e:#}"))?
                        }
                    }
                }
            };
            let truth = truth_of(&start, self.drawn)?;
            // the crew's seabed: the believed one, whatever the plan was made on
            let mut view = start.spec.spec().clone();
            if let Some(b) = &believed {
                view.bore.layers = b.clone();
            }
            let trace: JobTrace = job_loop(
                &truth,
                &view,
                &start.report.schedule,
                &self.base.surveyed,
                self.base.learning,
                normal,
            )
            .map_err(|e| e.to_string())?;
            let stations = stations_to_site(&trace.stations, &start.frame);
            let obs = Obstacles {
                bores: drilled.to_vec(),
                separation_m: job.separation_m,
            };
            let judge = judge_3d_among(&w.wire, &stations, &obs);
            // the fit is relative to the seabed the loop started from
            if let Some(f) = &trace.factors {
                let prior = factors
                    .clone()
                    .unwrap_or_else(|| vec![1.0; f.factors.len()]);
                factors = Some(composed_factors(
                    &self.base.layers,
                    &prior,
                    &f.factors,
                    &self.base.surveyed.learning,
                ));
            }
            let success = trace.outcome.success && judge.violations.is_empty();
            if success || redrills == self.base.redrills {
                return Ok(WireResult {
                    success,
                    stations,
                    redrills,
                    factors,
                });
            }
            redrills += 1;
            own_failed.push(Obstacle {
                name: format!("{} attempt {redrills}", w.name),
                stations,
                separation_m: Some(hole),
                judged: false,
            });
        }
    }
}

/// The whole job drilled once by the closed loop on the drawn seabed; `across` carries the
/// fitted seabed from wire to wire.
fn drill_job(
    base: &JobBase,
    plan: &JobPlan,
    drawn: &Drawn,
    across: bool,
    noise: &Xoshiro256PlusPlus,
) -> Result<JobOutcome, String> {
    let job = &base.job;
    let mut n = noise.clone();
    let mut normal = || standard_normal(&mut n);
    let d = Drilling { base, drawn };
    let mut drilled: Vec<Obstacle> = Vec::new();
    let mut success = vec![false; job.wires.len()];
    let (mut redrills, mut factors) = (0, None);
    for &i in &job.order {
        let start_factors = if across { factors.clone() } else { None };
        let r = d.wire(i, &plan.wires[i].plan, &drilled, start_factors, &mut normal)?;
        success[i] = r.success;
        redrills += r.redrills;
        drilled.push(Obstacle::bore(job.wires[i].name.clone(), r.stations));
        if across {
            factors = r.factors;
        }
    }
    Ok(JobOutcome { success, redrills })
}

/// The oracle: each wire planned knowing the drawn seabed (alone: the ceiling of any policy).
fn oracle(base: &JobBase, drawn: &Drawn) -> Result<JobOutcome, String> {
    let seabed = SeabedOverride {
        constants: drawn.constants,
        layers: drawn.layers,
    };
    let success = base
        .job
        .wires
        .iter()
        .map(|w| {
            plan_wire_with(&w.wire, &Obstacles::default(), Some(seabed))
                .map(|p| p.feasible)
                .map_err(|e| format!("{e:#}"))
        })
        .collect::<Result<_, _>>()?;
    Ok(JobOutcome {
        success,
        redrills: 0,
    })
}

/// Every policy of `base` on one sampled site (constants and layers drawn), in
/// [`JobBase::loops`] order; the loops see the same survey noise, from `noise`.
pub fn job_sample(
    base: &JobBase,
    plan: &JobPlan,
    constants: &BitConstants,
    layers: &[Layer],
    noise: &Xoshiro256PlusPlus,
) -> Result<Vec<JobOutcome>, String> {
    let drawn = Drawn { constants, layers };
    let mut out = vec![drill_job(base, plan, &drawn, false, noise)?];
    if base.learning {
        out.push(drill_job(base, plan, &drawn, true, noise)?);
    }
    if base.oracle {
        out.push(oracle(base, &drawn)?);
    }
    Ok(out)
}

/// Appends a sample's job columns to `row` ([`JobBase::loops`] × (`all`, `threaded`,
/// `redrills`, one per wire)); empty fields when the sample failed.
pub(crate) fn push_job_outcomes(row: &mut String, base: &JobBase, outcomes: Option<&[JobOutcome]>) {
    let n = base.job.wires.len();
    for (g, l) in base.loops().into_iter().enumerate() {
        let redrills = l != "oracle";
        match outcomes.and_then(|o| o.get(g)) {
            Some(o) => {
                let threaded = o.success.iter().filter(|&&s| s).count();
                row.push_str(&format!(",{},{threaded}", u8::from(o.all())));
                if redrills {
                    row.push_str(&format!(",{}", o.redrills));
                }
                for s in &o.success {
                    row.push_str(if *s { ",1" } else { ",0" });
                }
            }
            None => {
                let empty = 2 + usize::from(redrills) + n;
                row.push_str(&",".repeat(empty));
            }
        }
    }
}
