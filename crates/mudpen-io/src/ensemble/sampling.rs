//! Sampling: the random draws of one sample and its row of `samples.csv` ([`PreparedEnsemble`]).

use super::robust;
use super::scenario::load_ensemble;
use super::scenario::Base;
use super::scenario::Distribution;
use super::scenario::EnsembleScenario;
use super::scenario::JobLoop;
use super::scenario::Truncation;
use super::scenario::Vary;
use super::store::Layout;
use super::FORMAT;
use super::MAX_TRIES;
use super::STAGE_OUTCOMES;
use anyhow::Context;
use anyhow::Result;
use mudpen_core::bore::BoreStage;
use mudpen_core::ensemble::closed_loop;
use mudpen_core::ensemble::job_loop;
use mudpen_core::ensemble::open_loop;
use mudpen_core::ensemble::oracle;
use mudpen_core::ensemble::sample_seed;
use mudpen_core::ensemble::BoreOutcome;
use mudpen_core::ensemble::ClosedLoop;
use mudpen_core::ensemble::Replan;
use mudpen_core::params::key::Units;
use mudpen_core::params::BitConstants;
use mudpen_core::planner::ValidWreckSpec;
use mudpen_core::soil::Layer;
use mudpen_core::stage::stage_summary;
use mudpen_core::stage::StageSpec;
use mudpen_core::stats::standard_normal;
use mudpen_core::stats::unit_f64;
use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::path::Path;

impl Distribution {
    /// One draw.
    pub(crate) fn draw(&self, rng: &mut Xoshiro256PlusPlus) -> f64 {
        match *self {
            Distribution::Normal { mean, sd } => mean + sd * standard_normal(rng),
            Distribution::LogNormal { median, sigma } => {
                median * (sigma * standard_normal(rng)).exp()
            }
            Distribution::Uniform { min, max } => {
                (min + (max - min) * unit_f64(rng.next_u64())).clamp(min, max)
            }
        }
    }
}

impl Vary {
    /// Draws the input and applies it to `constants`/`layers`. Returns the value and, if the
    /// target refused it, why.
    pub(crate) fn sample(
        &self,
        rng: &mut Xoshiro256PlusPlus,
        constants: &mut BitConstants,
        layers: &mut [Layer],
    ) -> (f64, Option<String>) {
        let (lo, hi) = self.bounds;
        let tries = match self.truncate {
            Truncation::Resample => MAX_TRIES,
            Truncation::Clamp => 0,
        };
        for _ in 0..tries {
            let x = self.distribution.draw(rng);
            if x >= lo && x <= hi && self.target.apply(constants, layers, x, Units::Key).is_ok() {
                return (x, None);
            }
        }
        let x = self.distribution.draw(rng).clamp(lo, hi);
        match self.target.apply(constants, layers, x, Units::Key) {
            Ok(()) => (x, None),
            Err(e) => (x, Some(e.to_string())),
        }
    }
}

/// A prepared ensemble: the validated scenario with its nominal schedule planned, ready to
/// compute rows.
#[derive(Debug, Clone)]
pub struct PreparedEnsemble {
    /// The scenario.
    pub scenario: EnsembleScenario,
    /// Bore: the nominal schedule (from the file or planned); empty for a stage.
    pub schedule: Vec<BoreStage>,
    /// What `ensemble.json` records about the setup (copied into `summary.json`).
    pub context: serde_json::Value,
    /// Job: every wire planned on the nominal seabed.
    pub job_plan: Option<std::sync::Arc<crate::job::JobPlan>>,
    /// A bore ensemble of a wire: the wire planned under its site on the nominal seabed (or
    /// the schedule file replayed there).
    pub wire_plan: Option<std::sync::Arc<crate::site::SitePlan>>,
    pub(crate) layout: Layout,
    pub(crate) fingerprint: String,
}

impl PreparedEnsemble {
    /// Loads an ensemble file and plans the nominal schedule of a bore without one.
    pub fn load(path: &Path) -> Result<Self> {
        let sc = crate::app::load_as(path, crate::app::InputKind::Ensemble, load_ensemble)?;
        Self::prepare(sc).with_context(|| format!("preparing {}", path.display()))
    }

    /// Plans the nominal schedule of a bore without one (on the nominal soil, with
    /// [`ValidWreckSpec::plan`](mudpen_core::planner::ValidWreckSpec::plan)) and records the
    /// setup.
    pub fn prepare(scenario: EnsembleScenario) -> Result<Self> {
        let mut context = serde_json::Map::new();
        let mut schedule = Vec::new();
        if let Base::Bore {
            wreck,
            schedule: given,
            closed_loop: cl,
            job,
            robust,
        } = &scenario.base
        {
            let (source, (s, o)) =
                nominal_schedule(wreck, given.as_deref(), *robust, &scenario, &mut context)?;
            context.insert(
                "nominal".into(),
                serde_json::json!({
                    "source": source,
                    "stages": s.len(),
                    "success": o.success,
                    "clearance_min_m": o.clearance_min_m,
                    "exit_error_m": o.exit_error_m,
                    "bore_length_m": o.bore_length_m,
                }),
            );
            context.insert(
                "constraints".into(),
                serde_json::json!({
                    "clearance_m": wreck.clearance_m,
                    "exit_tolerance_m": wreck.exit_tolerance_m,
                    "max_stages": wreck.max_stages,
                }),
            );
            if let Some(c) = cl {
                context.insert("closed_loop".into(), closed_loop_json(c));
            }
            if let Some(j) = job {
                context.insert("survey_tool".into(), survey_tool_json(j));
            }
            schedule = s;
        }
        let vary: Vec<serde_json::Value> = scenario.vary.iter().map(vary_json).collect();
        context.insert("vary".into(), vary.into());
        let mut wire_plan = None;
        if let Base::Wire(b) = &scenario.base {
            let plan = match b.robust {
                None => super::wire::nominal_plan(b)?,
                Some((n, seed, g)) => {
                    let settings = robust::RobustSettings {
                        generators: g,
                        ..robust::RobustSettings::new(n, seed)
                    };
                    let r = super::robust_wire::plan_robust_wire(&b.wire, &scenario, &settings)?;
                    let json = robust::robust_json_of(&r.scored, r.best, &settings, r.skipped);
                    context.insert("robust".into(), json);
                    crate::site::plan::replay_wire(&b.wire, &r.scored[r.best].0.schedule)
                        .context("replaying the robust plan")?
                }
            };
            context.insert("nominal".into(), super::wire::nominal_json(b, &plan));
            context.insert(
                "constraints".into(),
                serde_json::json!({
                    "clearance_m": b.wire.toml.constraints.clearance_m,
                    "exit_tolerance_m": b.wire.toml.exit.tolerance_m,
                    "max_stages": b.wire.toml.constraints.max_stages,
                }),
            );
            if let Some(j) = &b.surveyed {
                context.insert("survey_tool".into(), survey_tool_json(j));
            }
            schedule = plan.report.schedule.clone();
            wire_plan = Some(std::sync::Arc::new(plan));
        }
        let mut job_plan = None;
        if let Base::Job(b) = &scenario.base {
            let plan =
                crate::job::plan_job(&b.job).context("planning the job on the nominal seabed")?;
            context.insert("nominal".into(), job_context(b, &plan));
            job_plan = Some(std::sync::Arc::new(plan));
        }
        let layout = layout_of(&scenario);
        // what a row depends on, besides (seed, index); a job's site also by its hull mesh
        let site = site_digest(&scenario.base);
        let fingerprint = fnv1a(
            format!(
                "{FORMAT}\n{:?}\n{:?}\n{:?}\n{:?}{site}",
                scenario.base,
                scenario.vary,
                schedule,
                layout.columns()
            )
            .as_bytes(),
        );
        Ok(Self {
            job_plan,
            wire_plan,
            scenario,
            schedule,
            context: serde_json::Value::Object(context),
            layout,
            fingerprint: format!("{fingerprint:016x}"),
        })
    }

    /// The columns of `samples.csv`.
    pub fn columns(&self) -> Vec<String> {
        self.layout.columns()
    }

    /// The row of sample `index` under `seed` (without the newline). It depends on
    /// (scenario, seed, index) alone.
    pub fn row(&self, seed: u64, index: u64) -> String {
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(seed, index));
        let mut noise = rng.clone();
        noise.jump();
        let (mut constants, mut layers) = self.scenario.base.inputs();
        let mut row = index.to_string();
        let mut error: Option<String> = None;
        for v in &self.scenario.vary {
            let (x, e) = v.sample(&mut rng, &mut constants, &mut layers);
            push_num(&mut row, x);
            if error.is_none() {
                error = e;
            }
        }
        match &self.scenario.base {
            Base::Stage(base) => {
                let summary = unless_failed(&mut error, || stage_sample(base, constants, layers));
                push_stage_outcomes(&mut row, summary.as_ref());
            }
            Base::Job(b) => {
                let plan = self
                    .job_plan
                    .as_ref()
                    .expect("a prepared job ensemble has its plan");
                let outcomes = unless_failed(&mut error, || {
                    super::job::job_sample(b, plan, &constants, &layers, &noise)
                });
                super::job::push_job_outcomes(&mut row, b, outcomes.as_deref());
            }
            Base::Wire(b) => {
                let plan = self
                    .wire_plan
                    .as_ref()
                    .expect("a prepared wire ensemble has its plan");
                let outcomes = unless_failed(&mut error, || {
                    super::wire::wire_sample(b, plan, &constants, &layers, &noise)
                })
                .unwrap_or([None; 4]);
                push_loop_groups(
                    &mut row,
                    &self.layout,
                    outcomes.map(|o| o.map(LoopColumns::of_wire)),
                );
            }
            Base::Bore {
                wreck,
                closed_loop: cl,
                job,
                ..
            } => {
                let mut truth = wreck.spec().clone();
                truth.bore.constants = constants;
                truth.bore.layers = layers;
                let outcomes = unless_failed(&mut error, || {
                    // the drawn seabed is validated once; every loop below runs on it
                    ValidWreckSpec::new(truth)
                        .map_err(mudpen_core::error::StageError::from)
                        .and_then(|truth| {
                            self.bore_loops(&truth, wreck, cl.as_ref(), job.as_ref(), noise)
                        })
                        .map_err(|e| e.to_string())
                })
                .unwrap_or([None, None, None, None]);
                push_loop_groups(
                    &mut row,
                    &self.layout,
                    outcomes.map(|o| o.as_ref().map(LoopColumns::of_bore)),
                );
            }
        }
        row.push(',');
        if let Some(e) = error {
            row.push_str(&sanitize(&e));
        }
        row
    }

    /// A bore sample's loops on the drawn seabed `truth`: the open loop, then the closed loop
    /// (noisy fixes) or the surveyed loop with and without learning (the same survey noise)
    /// and the oracle, as configured; in the order of the row's groups.
    fn bore_loops(
        &self,
        truth: &ValidWreckSpec,
        wreck: &ValidWreckSpec,
        cl: Option<&ClosedLoop>,
        job: Option<&JobLoop>,
        mut noise: Xoshiro256PlusPlus,
    ) -> Result<[Option<BoreOutcome>; 4], mudpen_core::error::StageError> {
        let o = open_loop(truth, &self.schedule)?;
        let mut out = [Some(o), None, None, None];
        match (cl, job) {
            (_, Some(j)) => {
                // the loops with and without learning see the same noise
                let fresh = noise.clone();
                let mut n = fresh.clone();
                out[1] = Some(
                    job_loop(
                        truth,
                        wreck,
                        &self.schedule,
                        &j.surveyed,
                        false,
                        &mut || standard_normal(&mut n),
                    )?
                    .outcome,
                );
                if j.learning {
                    let mut n = fresh.clone();
                    out[2] = Some(
                        job_loop(truth, wreck, &self.schedule, &j.surveyed, true, &mut || {
                            standard_normal(&mut n)
                        })?
                        .outcome,
                    );
                }
                if j.oracle {
                    out[3] = Some(oracle(truth, &wreck.search)?);
                }
            }
            (Some(cl), None) => {
                out[1] = Some(closed_loop(truth, wreck, &self.schedule, cl, &mut || {
                    standard_normal(&mut noise)
                })?);
            }
            (None, None) => {}
        }
        Ok(out)
    }
}

/// `run`'s value, unless the sample has already failed (`error` is set: then `run` is not
/// called); a failure of `run` becomes the sample's `error`.
fn unless_failed<T>(
    error: &mut Option<String>,
    run: impl FnOnce() -> Result<T, String>,
) -> Option<T> {
    if error.is_some() {
        return None;
    }
    match run() {
        Ok(v) => Some(v),
        Err(e) => {
            *error = Some(e);
            None
        }
    }
}

/// A stage sample's summary on the drawn constants and layers (the base's geology changes
/// kept), or the error's text.
fn stage_sample(
    base: &StageSpec,
    constants: BitConstants,
    layers: Vec<Layer>,
) -> Result<mudpen_core::stage::summary::Summary, String> {
    let spec = StageSpec {
        constants,
        seabed: mudpen_core::soil::Seabed {
            layers,
            changes: base.seabed.changes.clone(),
        },
        ..base.clone()
    };
    stage_summary(&spec).map_err(|e| e.to_string())
}

/// A stage sample's outcome columns (empty when it failed) and its end reason.
fn push_stage_outcomes(row: &mut String, summary: Option<&mudpen_core::stage::summary::Summary>) {
    for q in STAGE_OUTCOMES {
        row.push(',');
        if let Some(x) = summary.and_then(|s| q.of(s)) {
            push_bare(row, x);
        }
    }
    row.push(',');
    if let Some(s) = summary {
        row.push_str(s.end_reason.label());
    }
}

/// One loop's outcome columns of a bore or wire row: success, least clearance, exit miss,
/// bore length, and the stage, re-plan, repair and search counts; a measure that is `None`
/// is an empty field.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LoopColumns {
    success: bool,
    clearance_min_m: Option<f64>,
    exit_error_m: Option<f64>,
    bore_length_m: f64,
    stages: usize,
    replans: usize,
    repairs: usize,
}

impl LoopColumns {
    /// A wreck bore's loop: the least clearance is empty when the bore never passed under
    /// the hull.
    fn of_bore(o: &BoreOutcome) -> Self {
        Self {
            success: o.success,
            clearance_min_m: o.clearance_min_m,
            exit_error_m: Some(o.exit_error_m),
            bore_length_m: o.bore_length_m,
            stages: o.stages,
            replans: o.replans,
            repairs: o.repairs,
        }
    }

    /// A wire's loop judged in 3D: the exit miss is empty when the bore does not come out
    /// beyond the footprint.
    fn of_wire(o: super::wire::WireOutcome) -> Self {
        Self {
            success: o.success,
            clearance_min_m: Some(o.clearance_min_m),
            exit_error_m: o.exit_error_m,
            bore_length_m: o.bore_length_m,
            stages: o.stages,
            replans: o.replans,
            repairs: o.repairs,
        }
    }

    /// Appends the eight columns, each after a comma.
    fn push(&self, row: &mut String) {
        row.push_str(if self.success { ",1" } else { ",0" });
        for x in [self.clearance_min_m, self.exit_error_m] {
            row.push(',');
            if let Some(x) = x {
                push_bare(row, x);
            }
        }
        push_num(row, self.bore_length_m);
        row.push_str(&format!(
            ",{},{},{},{}",
            self.stages,
            self.replans,
            self.repairs,
            self.replans - self.repairs
        ));
    }
}

/// The loop groups of a bore or wire row, in the layout's order (open loop, then the closed
/// loop, learning and the oracle where the layout has them); a loop without an outcome (the
/// sample failed) is eight empty fields.
fn push_loop_groups(row: &mut String, layout: &Layout, outcomes: [Option<LoopColumns>; 4]) {
    let on = [true, layout.closed_loop, layout.learning, layout.oracle];
    for (o, _) in outcomes.iter().zip(on).filter(|(_, on)| *on) {
        match o {
            Some(o) => o.push(row),
            None => row.push_str(",,,,,,,,"),
        }
    }
}

pub(crate) fn push_num(row: &mut String, x: f64) {
    row.push(',');
    push_bare(row, x);
}

pub(crate) fn push_bare(row: &mut String, x: f64) {
    use std::fmt::Write as _;
    let _ = write!(row, "{x}");
}

/// An error message as one CSV field: no separators, quotes or line breaks.
pub(crate) fn sanitize(message: &str) -> String {
    let s: String = message
        .chars()
        .map(|c| match c {
            ',' => ';',
            '"' => '\'',
            '\n' | '\r' => ' ',
            c => c,
        })
        .collect();
    if s.is_empty() {
        "error".into()
    } else {
        s
    }
}

/// 64-bit FNV-1a.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

// ---------------------------------------------------------------------------------------------

/// What `ensemble.json` records of a job's nominal plan: each wire's verdict and measures.
fn job_context(b: &super::job::JobBase, plan: &crate::job::JobPlan) -> serde_json::Value {
    let wires: Vec<serde_json::Value> = plan
        .wires
        .iter()
        .map(|p| {
            let w = &b.job.wires[p.index];
            serde_json::json!({
                "name": w.name,
                "drilled": p.drilled + 1,
                "feasible": p.plan.feasible,
                "stages": p.plan.report.schedule.len(),
                "clearance_min_m": p.plan.judge.clearance_m,
                "exit_error_m": p.plan.judge.exit_error_m,
            })
        })
        .collect();
    serde_json::json!({
        "source": "every wire planned on the nominal seabed (mudpen job)",
        "feasible": plan.feasible,
        "separation_m": b.job.separation_m,
        "redrills": b.redrills,
        "wires": wires,
    })
}

/// A bore ensemble's nominal schedule: the schedule file's, else planned on the nominal soil,
/// else the robust plan (whose summary goes in `context`); its source and open-loop outcome.
fn nominal_schedule(
    wreck: &ValidWreckSpec,
    given: Option<&[BoreStage]>,
    robust: Option<(u64, u64, u64)>,
    scenario: &EnsembleScenario,
    context: &mut serde_json::Map<String, serde_json::Value>,
) -> Result<(&'static str, (Vec<BoreStage>, BoreOutcome))> {
    Ok(match given {
        Some(s) => {
            let o = open_loop(wreck, s).context("replaying the nominal schedule")?;
            ("schedule file", (s.to_vec(), o))
        }
        None => match robust {
            None => {
                let p = wreck.plan().context("planning on the nominal soil")?;
                let o =
                    open_loop(wreck, &p.report.schedule).context("replaying the nominal plan")?;
                ("planned on the nominal soil", (p.report.schedule, o))
            }
            Some((n, seed, g)) => {
                let settings = robust::RobustSettings {
                    generators: g,
                    ..robust::RobustSettings::new(n, seed)
                };
                let (r, skipped) = robust::plan_robust(wreck, scenario, &settings)?;
                context.insert("robust".into(), robust::robust_json(&r, &settings, skipped));
                let s = r.chosen().0.schedule.clone();
                let o = open_loop(wreck, &s).context("replaying the robust plan")?;
                ("robust plan over the ensemble's distributions", (s, o))
            }
        },
    })
}

/// The closed loop's settings, for the summary's context.
fn closed_loop_json(c: &ClosedLoop) -> serde_json::Value {
    serde_json::json!({
        "position_sd_m": c.noise.position_sd_m,
        "inclination_sd_deg": c.noise.inclination_sd_rad.to_degrees(),
        "azimuth_sd_deg": c.noise.azimuth_sd_rad.to_degrees(),
        "replan": match c.replan {
            Replan::AfterSteer => "after every steer stage".to_owned(),
            Replan::EveryStages(k) => format!("after every {k} stage(s)"),
        },
        "search": {
            "propulsion_levels": c.search.propulsion_levels,
            "spacing_levels": c.search.spacing_levels,
            "spacing_growth": c.search.spacing_growth,
            "max_drops": c.search.max_drops,
            "clearance_step_m": c.search.clearance_step_m,
        },
    })
}

/// The surveyed closed loop's tool, re-plan rule, learning, oracle and margins, for the
/// summary's context.
fn survey_tool_json(j: &JobLoop) -> serde_json::Value {
    let t = &j.surveyed.tool;
    let l = &j.surveyed.learning;
    serde_json::json!({
        "inclination_sd_deg": t.inclination_sd_rad.to_degrees(),
        "azimuth_sd_deg": t.azimuth_sd_rad.to_degrees(),
        "md_sd_m": t.md_sd_m,
        "station_interval_m": t.station_interval_m,
        "replan": if j.surveyed.replan_only_when_infeasible {
            "after every stage, when the remainder fails from the estimate"
        } else {
            "after every stage"
        },
        "learning": j.learning.then(|| serde_json::json!({
            "prior_ln_sd": l.prior_ln_sd,
            "deflection_sd_deg": l.deflection_sd_rad.to_degrees(),
            "advance_sd_m": l.advance_sd_m,
            "boundary_sd_m": l.boundary_sd_m,
        })),
        "oracle": j.oracle,
        "repair": j.surveyed.repair,
        "margins": {
            "exit_tolerance_share": j.surveyed.margins.exit_tolerance_share,
            "bend_curvature_share": j.surveyed.margins.bend_curvature_share,
            "search_budget_candidates": (!j.surveyed.margins.is_none())
                .then_some(mudpen_core::ensemble::MARGIN_SEARCH_BUDGET),
        },
    })
}

/// An uncertain input's declaration, for the summary's context.
fn vary_json(v: &Vary) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    m.insert("target".into(), v.target.short_path().into());
    match v.distribution {
        Distribution::Normal { mean, sd } => {
            m.insert("distribution".into(), "normal".into());
            m.insert("mean".into(), mean.into());
            m.insert("sd".into(), sd.into());
        }
        Distribution::LogNormal { median, sigma } => {
            m.insert("distribution".into(), "lognormal".into());
            m.insert("median".into(), median.into());
            m.insert("sigma".into(), sigma.into());
        }
        Distribution::Uniform { .. } => {
            m.insert("distribution".into(), "uniform".into());
        }
    }
    let (lo, hi) = v.bounds;
    m.insert("min".into(), lo.is_finite().then_some(lo).into());
    m.insert("max".into(), hi.is_finite().then_some(hi).into());
    m.insert(
        "truncate".into(),
        match v.truncate {
            Truncation::Resample => "resample",
            Truncation::Clamp => "clamp",
        }
        .into(),
    );
    serde_json::Value::Object(m)
}

/// The columns a scenario's rows have.
fn layout_of(scenario: &EnsembleScenario) -> Layout {
    let job = match &scenario.base {
        Base::Bore { job, .. } => *job,
        Base::Wire(w) => w.surveyed,
        Base::Job(b) => Some(JobLoop {
            surveyed: b.surveyed,
            learning: b.learning,
            oracle: b.oracle,
        }),
        Base::Stage(_) => None,
    };
    Layout {
        kind: scenario.base.kind().to_owned(),
        inputs: scenario
            .vary
            .iter()
            .map(|v| v.target.short_path())
            .collect(),
        closed_loop: match &scenario.base {
            Base::Bore { closed_loop, .. } => closed_loop.is_some(),
            Base::Wire(w) => w.surveyed.is_some(),
            _ => false,
        },
        learning: job.is_some_and(|j| j.learning),
        oracle: job.is_some_and(|j| j.oracle),
        wires: match &scenario.base {
            Base::Job(b) => b.job.wires.iter().map(|w| w.name.clone()).collect(),
            _ => Vec::new(),
        },
    }
}

/// The site's hull mesh (of a job, or of a wire) as a digest line of the fingerprint (empty
/// for other bases).
fn site_digest(base: &Base) -> String {
    let site = match base {
        Base::Job(b) => Some(&b.job.site),
        Base::Wire(w) => Some(&w.wire.site),
        _ => None,
    };
    match site {
        Some(site) => {
            let v = site.hull.mesh().vertices();
            let bytes: Vec<u8> = v
                .iter()
                .flat_map(|p| [p.x, p.y, p.z])
                .flat_map(f64::to_le_bytes)
                .collect();
            format!("\n{:016x}", fnv1a(&bytes))
        }
        _ => String::new(),
    }
}
