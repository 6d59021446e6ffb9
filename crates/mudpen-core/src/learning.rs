//! Learning the seabed as the job goes: per-layer soil strength factors fitted to the observed
//! outcomes of the steer stages drilled so far.
//!
//! Each steer stage pushes the bit through the soil of the layer it starts in, and what it
//! does there shows how strong that soil is: a stronger soil stops the translation sooner and
//! deflects the bit differently. The crew observes two things per steer stage:
//! - its **advance** (the MD gained), from the pipe tally;
//! - its **deflection** (the angle the bit axis turned), from the surveys before and after.
//!
//! The model of the soil is a **strength factor** k_l per layer l: the layer's cohesion C
//! and unit weight γ are both multiplied by k_l, so its passive stress
//! σ(H) = γ H K_p + 2 C √K_p (Eqs. 11-13, `docs/model.md` §3) scales by k_l exactly, and its
//! friction angle (hence K_p) is kept. [`scaled_layers`] applies the factors.
//!
//! [`fit`] is a maximum a posteriori fit in u_l = ln k_l with a normal prior
//! N(0, σ_prior²) (the planner's nominal seabed is the prior median) and normal observation
//! errors: for each observed stage i in layer l, the residuals
//! (θ_obs,i − θ_i(u))/σ_θ and (s_obs,i − s_i(u))/σ_s, where θ_i(u) and s_i(u) are the stage
//! re-simulated ([`crate::bore::run_bore_from`], stage ends only) from the stage's observed
//! start pose with the scaled seabed. Gauss–Newton in u with a central-difference derivative,
//! layer by layer (each stage informs the layer it starts in), a few sweeps. The
//! uncertainty is the Laplace approximation, sd(u_l) = (Σ J² + 1/σ_prior²)^(−1/2).
//!
//! **Boundaries.** The depth of each layer boundary below the first is uncertain too (a site
//! investigation interpolates it between its logs), and a steer that starts a few centimetres
//! from it may be drilled in the other layer: its deflection is then that layer's, several
//! times or a fraction of what the layer it was predicted in gives, and fitting it to that
//! layer's factor drove the factor to the end of its range. [`fit`] therefore also learns
//! each boundary's depth d_b, with a normal prior N(z_b, σ_b²) around the nominal depth z_b
//! ([`LearningOptions::boundary_sd_m`]). The residuals change only when the boundary passes
//! through the depths a stage's G spans, so the fit is a search over those places, not a
//! derivative: the candidates are the nominal depth and, for every observed stage within
//! 3 σ_b of it, a depth just above and just below the stage's span (within the layers above
//! and below, at least [`MIN_LEARNT_THICKNESS_M`] thick); the one with the least sum of
//! squared residuals plus prior term, the factors held, is taken. Each sweep first places
//! the boundaries, then fits the factors, each stage informing the layer it starts in under
//! the placed boundaries.
//!
//! It implements no equation of the paper beyond the scaling of the Rankine stresses.
//! Hand-written: a one-parameter-per-layer Gauss–Newton is a dozen lines, and a general
//! least-squares crate (argmin) would need the same residual closure and a cost function
//! around it for no gain in robustness here.

use crate::bore::{run_bore_from, BitPose, BoreSpec, BoreStage, Detail};
use crate::error::{ParamError, StageError};
use crate::soil::{layer_index, Layer, Soil};

/// One observed steer stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The (estimated) pose the stage started from.
    pub start: BitPose,
    /// The stage (a steer: drill stages carry no information about the soil).
    pub stage: BoreStage,
    /// Observed deflection of the bit axis, rad.
    pub deflection_rad: f64,
    /// Observed advance (MD gained), m.
    pub advance_m: f64,
}

/// Settings of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearningOptions {
    /// Standard deviation of ln k in the prior, around the nominal seabed (k = 1). Default
    /// 0.3: the spread of a site investigation's strengths (about ±35 %).
    pub prior_ln_sd: f64,
    /// Standard deviation of an observed deflection, rad. Default 0.15°: the difference of
    /// two MWD-grade inclinations (√2 · 0.1°).
    pub deflection_sd_rad: f64,
    /// Standard deviation of an observed advance, m. Default 0.01 m: a pipe tally read to
    /// the centimetre.
    pub advance_sd_m: f64,
    /// Gauss–Newton sweeps over the layers. Default 2: layers couple only through stages
    /// that cross a boundary.
    pub sweeps: usize,
    /// Bounds of k. Default [0.25, 4], narrowed per layer by [`factor_range`].
    pub factor_bounds: (f64, f64),
    /// Standard deviation of each layer boundary's depth below the first, in the prior, m.
    /// Default 0.3 m: a boundary picked from borehole or CPT logs tens of metres apart and
    /// interpolated between them. The candidate depths span ±3 of these around the nominal.
    pub boundary_sd_m: f64,
}

/// The thinnest layer a learnt boundary leaves above or below it, m: 0.05 m, a tenth of the
/// plate's length, so that the learnt layers stay in their order.
pub const MIN_LEARNT_THICKNESS_M: f64 = 0.05;

impl Default for LearningOptions {
    fn default() -> Self {
        Self {
            prior_ln_sd: 0.3,
            deflection_sd_rad: 0.15f64.to_radians(),
            advance_sd_m: 0.01,
            sweeps: 2,
            factor_bounds: (0.25, 4.0),
            boundary_sd_m: 0.3,
        }
    }
}

impl LearningOptions {
    /// Checks the ranges; names use the keys `prior_ln_sd`, `deflection_sd_deg`,
    /// `advance_sd_m`, `boundary_sd_m` under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for (k, v) in [
            ("prior_ln_sd", self.prior_ln_sd),
            ("deflection_sd_deg", self.deflection_sd_rad.to_degrees()),
            ("advance_sd_m", self.advance_sd_m),
            ("boundary_sd_m", self.boundary_sd_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite standard deviation > 0",
                ));
            }
        }
        Ok(())
    }
}

/// Fitted strength factors, one per layer, with their uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct SoilFactors {
    /// k_l, the factor on layer l's cohesion and unit weight.
    pub factors: Vec<f64>,
    /// Standard deviation of ln k_l (the prior's for a layer without observations).
    pub ln_sd: Vec<f64>,
    /// Observations that informed each layer.
    pub observations: Vec<usize>,
    /// The learnt top depth of each layer, m (the first is the seabed's, 0; empty: the
    /// nominal tops).
    pub top_depths_m: Vec<f64>,
}

impl SoilFactors {
    /// The nominal seabed: every k = 1, with the prior's uncertainty, the nominal tops.
    pub fn nominal(layers: usize, opts: &LearningOptions) -> Self {
        Self {
            factors: vec![1.0; layers],
            ln_sd: vec![opts.prior_ln_sd; layers],
            observations: vec![0; layers],
            top_depths_m: Vec::new(),
        }
    }

    /// The learnt seabed: `nominal` scaled by the factors ([`scaled_layers`]), each layer's
    /// top at its learnt depth.
    pub fn layers(&self, nominal: &[Layer]) -> Vec<Layer> {
        with_tops(scaled_layers(nominal, &self.factors), &self.top_depths_m)
    }
}

/// `layers` with layer l's top at `tops[l]` (layers beyond `tops` keep theirs).
fn with_tops(mut layers: Vec<Layer>, tops: &[f64]) -> Vec<Layer> {
    for (l, t) in layers.iter_mut().zip(tops) {
        l.top_depth_m = *t;
    }
    layers
}

/// The range of layer `layer`'s factor: [`LearningOptions::factor_bounds`], narrowed so that
/// the scaled soil is still a valid soil (its unit weight within
/// [`crate::soil::Soil::UNIT_WEIGHT_N_M3`], its cohesion within
/// [`crate::soil::Soil::COHESION_PA`]). A clay of 19 kN/m³ can therefore be learnt at most
/// 30/19 ≈ 1.58 times as strong: beyond that its stress would need a unit weight no soil has,
/// and the planner would refuse the learnt seabed.
pub fn factor_range(layer: &Layer, opts: &LearningOptions) -> (f64, f64) {
    let (mut lo, mut hi) = opts.factor_bounds;
    let g = layer.soil.unit_weight_n_m3;
    let c = layer.soil.cohesion_pa;
    if g > 0.0 {
        lo = lo.max(least_factor(Soil::UNIT_WEIGHT_N_M3.min, g));
        hi = hi.min(greatest_factor(Soil::UNIT_WEIGHT_N_M3.max, g));
    }
    if c > 0.0 {
        hi = hi.min(greatest_factor(Soil::COHESION_PA.max, c));
    }
    (lo, hi.max(lo))
}

/// The greatest k (to a few ulps) whose product k·`v` is at most `max`, as
/// [`scaled_layers`] computes it: `max / v` rounded can give a product one ulp above `max`
/// (30 000 / 16 832 · 16 832 = 30 000.000000000004), which the soil's range refuses.
fn greatest_factor(max: f64, v: f64) -> f64 {
    let mut k = max / v;
    while k * v > max {
        k -= k * f64::EPSILON;
    }
    k
}

/// The least k (to a few ulps) whose product k·`v` is at least `min` ([`greatest_factor`]'s
/// mirror).
fn least_factor(min: f64, v: f64) -> f64 {
    let mut k = min / v;
    while k * v < min {
        k += k * f64::EPSILON;
    }
    k
}

/// The factors on `layers` of a fit `fit` made on `layers` scaled by `prior` (the seabed a
/// later wire starts from, learnt on the wires before it): the products, each kept within
/// its layer's [`factor_range`] under `opts`. Both factors are within range for the soil they
/// scale, but g·(a·b) rounds apart from (g·a)·b, which the fit checked, and can land one ulp
/// outside the soil's range. Factors beyond `layers` are the products.
pub fn composed_factors(
    layers: &[Layer],
    prior: &[f64],
    fit: &[f64],
    opts: &LearningOptions,
) -> Vec<f64> {
    prior
        .iter()
        .zip(fit)
        .enumerate()
        .map(|(l, (a, b))| match layers.get(l) {
            Some(layer) => {
                let (lo, hi) = factor_range(layer, opts);
                (a * b).clamp(lo, hi)
            }
            None => a * b,
        })
        .collect()
}

/// `layers` with layer l's cohesion and unit weight multiplied by `factors[l]` (layers
/// beyond `factors` are kept).
pub fn scaled_layers(layers: &[Layer], factors: &[f64]) -> Vec<Layer> {
    layers
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let k = factors.get(i).copied().unwrap_or(1.0);
            let mut out = *l;
            out.soil.cohesion_pa *= k;
            out.soil.unit_weight_n_m3 *= k;
            out
        })
        .collect()
}

/// The predicted (deflection, advance) of an observed stage with `factors` and the layer
/// tops `tops`, and the depth span of G over the stage (its start and end depths, m).
fn predict(
    spec: &BoreSpec,
    o: &Observation,
    factors: &[f64],
    tops: &[f64],
) -> Result<Prediction, StageError> {
    let s = BoreSpec {
        layers: with_tops(scaled_layers(&spec.layers, factors), tops),
        ..spec.clone()
    };
    let run = run_bore_from(&s, &o.start, &[o.stage], Detail::StageEnds)?;
    let (z0, z1) = (o.start.position_m.z, run.end.position_m.z);
    Ok(Prediction {
        deflection_rad: run.stages[0].deflection_rad,
        advance_m: run.end.md_m - o.start.md_m,
        span_m: (z0.min(z1), z0.max(z1)),
    })
}

/// A stage predicted by [`predict`].
#[derive(Debug, Clone, Copy)]
struct Prediction {
    deflection_rad: f64,
    advance_m: f64,
    /// The shallowest and the deepest depth of G at the stage's ends, m.
    span_m: (f64, f64),
}

impl Prediction {
    /// The squared normalised residuals of `o` against this prediction.
    fn chi2(&self, o: &Observation, opts: &LearningOptions) -> f64 {
        let rt = (o.deflection_rad - self.deflection_rad) / opts.deflection_sd_rad;
        let rs = (o.advance_m - self.advance_m) / opts.advance_sd_m;
        rt * rt + rs * rs
    }
}

/// How far outside a stage's depth span a candidate boundary is placed, m: a centimetre, so
/// that the stage is wholly on one side of it.
const SPAN_CLEARANCE_M: f64 = 0.01;

/// Places boundary `b` (the top of layer b ≥ 1) among its candidates (see the module doc),
/// the factors and the other tops held: returns the learnt depth.
fn place_boundary(
    spec: &BoreSpec,
    steers: &[&Observation],
    opts: &LearningOptions,
    factors: &[f64],
    tops: &[f64],
    b: usize,
) -> Result<f64, StageError> {
    let z_nom = spec.layers[b].top_depth_m;
    let reach = 3.0 * opts.boundary_sd_m;
    let above = tops[b - 1] + MIN_LEARNT_THICKNESS_M;
    let below = tops
        .get(b + 1)
        .map_or(f64::INFINITY, |t| t - MIN_LEARNT_THICKNESS_M);
    let (lo, hi) = ((z_nom - reach).max(above), (z_nom + reach).min(below));
    if lo > hi {
        return Ok(tops[b]);
    }
    // the stages whose span (as now predicted) comes within reach: only they can change
    let mut near = Vec::new();
    for o in steers {
        let p = predict(spec, o, factors, tops)?;
        let (a, z) = p.span_m;
        if z + SPAN_CLEARANCE_M >= lo && a - SPAN_CLEARANCE_M <= hi {
            near.push((*o, p.span_m));
        }
    }
    if near.is_empty() {
        return Ok(tops[b]);
    }
    let mut candidates = vec![z_nom.clamp(lo, hi), tops[b].clamp(lo, hi)];
    for (_, (a, z)) in &near {
        for c in [a - SPAN_CLEARANCE_M, z + SPAN_CLEARANCE_M] {
            if (lo..=hi).contains(&c) {
                candidates.push(c);
            }
        }
    }
    let inv_prior = 1.0 / (opts.boundary_sd_m * opts.boundary_sd_m);
    let mut best = (f64::INFINITY, tops[b]);
    let mut trial = tops.to_vec();
    for c in candidates {
        trial[b] = c;
        let mut cost = (c - z_nom) * (c - z_nom) * inv_prior;
        for (o, _) in &near {
            cost += predict(spec, o, factors, &trial)?.chi2(o, opts);
        }
        // ties (no stage between two candidates) go to the one nearer the nominal
        if cost < best.0 - 1e-9
            || (cost <= best.0 + 1e-9 && (c - z_nom).abs() < (best.1 - z_nom).abs())
        {
            best = (cost, c);
        }
    }
    Ok(best.1)
}

/// Fits the per-layer strength factors of `spec`'s seabed (the planner's nominal one) to
/// `observations` (see the module doc). Drill stages among them are ignored.
///
/// ```
/// use mudpen_core::learning::{fit, LearningOptions};
/// use mudpen_core::stage::StageSpec;
/// # use mudpen_core::bore::BoreSpec;
/// # let base = StageSpec::paper_baseline();
/// # let spec = BoreSpec { constants: base.constants, plate: base.plate, layers: base.seabed.layers.clone(),
/// #     entry_m: nalgebra::Vector3::new(0.0, 0.0, 1.0), entry_inc_rad: 1.2, entry_azi_rad: 0.0,
/// #     solver: base.solver, drill_station_spacing_m: 0.5 };
/// let k = fit(&spec, &[], &LearningOptions::default()).unwrap();
/// assert_eq!(k.factors, vec![1.0]); // nothing observed: the prior
/// ```
pub fn fit(
    spec: &BoreSpec,
    observations: &[Observation],
    opts: &LearningOptions,
) -> Result<SoilFactors, StageError> {
    let start = SoilFactors::nominal(spec.layers.len(), opts);
    fit_from(spec, observations, opts, &start)
}

/// [`fit`] started from the factors `start` (e.g. the previous fit, as the job goes on:
/// one more observation moves the optimum little, so Gauss–Newton then converges in one or
/// two iterations). The prior stays centred on the nominal seabed.
pub fn fit_from(
    spec: &BoreSpec,
    observations: &[Observation],
    opts: &LearningOptions,
    start: &SoilFactors,
) -> Result<SoilFactors, StageError> {
    opts.validate("learning")?;
    let n = spec.layers.len();
    let mut out = SoilFactors::nominal(n, opts);
    let ranges: Vec<(f64, f64)> = spec.layers.iter().map(|l| factor_range(l, opts)).collect();
    for (i, k) in start.factors.iter().enumerate().take(n) {
        out.factors[i] = k.clamp(ranges[i].0, ranges[i].1);
    }
    let steers: Vec<&Observation> = observations
        .iter()
        .filter(|o| matches!(o.stage, BoreStage::Steer { .. }))
        .collect();
    let mut tops: Vec<f64> = spec.layers.iter().map(|l| l.top_depth_m).collect();
    if start.top_depths_m.len() == n {
        tops.clone_from(&start.top_depths_m);
    }
    let inv_prior = 1.0 / (opts.prior_ln_sd * opts.prior_ln_sd);
    let h = 1e-3;
    for _ in 0..opts.sweeps.max(1) {
        for b in 1..n {
            tops[b] = place_boundary(spec, &steers, opts, &out.factors, &tops, b)?;
        }
        let mut by_layer: Vec<Vec<&Observation>> = vec![Vec::new(); n];
        let placed = with_tops(spec.layers.clone(), &tops);
        for o in &steers {
            by_layer[layer_index(&placed, o.start.position_m.z.max(0.0))].push(o);
        }
        for (l, layer_obs) in by_layer.iter().enumerate() {
            out.observations[l] = layer_obs.len();
            if layer_obs.is_empty() {
                // no stage in it (any more, under the placed boundaries): the prior
                out.factors[l] = 1.0f64.clamp(ranges[l].0, ranges[l].1);
                out.ln_sd[l] = opts.prior_ln_sd;
                continue;
            }
            let (lo, hi) = (ranges[l].0.ln(), ranges[l].1.ln());
            let mut u = out.factors[l].ln();
            let mut info = inv_prior;
            for _ in 0..6 {
                // normal equations of the residuals and the prior in u
                let (mut jtj, mut jtr) = (inv_prior, -u * inv_prior);
                let mut f = out.factors.clone();
                for o in layer_obs {
                    f[l] = u.exp();
                    let p0 = predict(spec, o, &f, &tops)?;
                    let (th0, s0) = (p0.deflection_rad, p0.advance_m);
                    // a forward difference (a backward one at the upper end of the range,
                    // where the scaled soil would not be a valid soil): the Gauss-Newton
                    // step needs the slope to a few per cent, and it saves a third of the
                    // simulations
                    let d = if u + h > hi { -h } else { h };
                    f[l] = (u + d).exp();
                    let pp = predict(spec, o, &f, &tops)?;
                    let (thp, sp) = (pp.deflection_rad, pp.advance_m);
                    let jt = (thp - th0) / d / opts.deflection_sd_rad;
                    let js = (sp - s0) / d / opts.advance_sd_m;
                    let rt = (o.deflection_rad - th0) / opts.deflection_sd_rad;
                    let rs = (o.advance_m - s0) / opts.advance_sd_m;
                    jtj += jt * jt + js * js;
                    jtr += jt * rt + js * rs;
                }
                info = jtj;
                let step = (jtr / jtj).clamp(-0.5, 0.5);
                let next = (u + step).clamp(lo, hi);
                let done = (next - u).abs() < 1e-6;
                u = next;
                if done {
                    break;
                }
            }
            out.factors[l] = u.exp();
            out.ln_sd[l] = 1.0 / info.sqrt();
        }
    }
    if n > 1 {
        out.top_depths_m = tops;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bore::entry_pose;
    use crate::seed::SplitMix64;
    use crate::stage::StageSpec;
    use crate::stats::standard_normal;
    use nalgebra::Vector3;

    fn spec() -> BoreSpec {
        let base = StageSpec::paper_baseline();
        BoreSpec {
            constants: base.constants,
            plate: base.plate,
            layers: base.seabed.layers.clone(),
            entry_m: Vector3::new(0.0, 0.0, 1.0),
            entry_inc_rad: 70f64.to_radians(),
            entry_azi_rad: 0.0,
            solver: crate::stage::SolverOptions {
                rtol: 1e-6,
                atol: 1e-8,
                ..base.solver
            },
            drill_station_spacing_m: 0.5,
        }
    }

    /// Synthetic stages in a seabed `k` times as strong as the nominal one: steer down and
    /// up at several propulsions, with drills between, observed exactly or with noise.
    fn observe(truth: &BoreSpec, noise: Option<(&LearningOptions, u64)>) -> Vec<Observation> {
        let mut s = SplitMix64(noise.map_or(0, |n| n.1));
        let mut normal = move || standard_normal(&mut s);
        let mut pose = entry_pose(truth);
        let mut out = Vec::new();
        for (i, f) in [2000.0, 3000.0, 2500.0, 3500.0].iter().enumerate() {
            let stage = BoreStage::Steer {
                toolface_rad: if i % 2 == 0 {
                    std::f64::consts::PI
                } else {
                    0.0
                },
                propulsion_n: *f,
            };
            let run = run_bore_from(truth, &pose, &[stage], Detail::StageEnds).unwrap();
            let (mut th, mut adv) = (run.stages[0].deflection_rad, run.end.md_m - pose.md_m);
            if let Some((o, _)) = noise {
                th += o.deflection_sd_rad * normal();
                adv += o.advance_sd_m * normal();
            }
            out.push(Observation {
                start: pose,
                stage,
                deflection_rad: th,
                advance_m: adv,
            });
            let drill = run_bore_from(
                truth,
                &run.end,
                &[BoreStage::Drill { length_m: 1.0 }],
                Detail::StageEnds,
            )
            .unwrap();
            pose = drill.end;
        }
        out
    }

    /// From exact observations the fit recovers the factor of a seabed made 1.4 times (and
    /// 0.7 times) as strong, to well within its own uncertainty; with noisy observations it
    /// lands within 3 of its standard deviations, over seeded noise draws.
    #[test]
    fn recovers_a_known_soil_factor() {
        let nominal = spec();
        let opts = LearningOptions::default();
        for k_true in [1.4, 0.7] {
            let truth = BoreSpec {
                layers: scaled_layers(&nominal.layers, &[k_true]),
                ..nominal.clone()
            };
            let exact = fit(&nominal, &observe(&truth, None), &opts).unwrap();
            let k = exact.factors[0];
            assert!(
                (k.ln() - k_true.ln()).abs() < 0.2 * exact.ln_sd[0],
                "k = {k} (sd of ln k {}), true {k_true}",
                exact.ln_sd[0]
            );
            assert!(
                exact.ln_sd[0] < 0.5 * opts.prior_ln_sd,
                "the stages inform the layer"
            );
            assert_eq!(exact.observations[0], 4);
            for seed in 1..=8u64 {
                let obs = observe(&truth, Some((&opts, seed)));
                let f = fit(&nominal, &obs, &opts).unwrap();
                let z = (f.factors[0].ln() - k_true.ln()) / f.ln_sd[0];
                assert!(z.abs() < 3.0, "seed {seed}: k = {}, z = {z}", f.factors[0]);
            }
        }
    }

    /// Regression: a seabed stronger than any valid scaling of the nominal one (here its
    /// cohesion tripled, about k = 2.2 in stress) once drove the fit to a factor whose
    /// scaled unit weight exceeded 30 kN/m³, and the learnt seabed was refused
    /// (`seabed.layers[0].soil.unit_weight_n_m3 = 30878.8 is not allowed`), failing the
    /// whole ensemble sample. The fit now stays within the layer's [`factor_range`], and
    /// the learnt layers validate.
    #[test]
    fn the_learnt_seabed_stays_a_valid_seabed() {
        let nominal = spec();
        let opts = LearningOptions::default();
        let mut layers = nominal.layers.clone();
        layers[0].soil.cohesion_pa *= 3.0;
        let truth = BoreSpec {
            layers,
            ..nominal.clone()
        };
        let (lo, hi) = factor_range(&nominal.layers[0], &opts);
        assert!(lo >= opts.factor_bounds.0 && hi < opts.factor_bounds.1);
        let g = nominal.layers[0].soil.unit_weight_n_m3;
        assert!((hi - Soil::UNIT_WEIGHT_N_M3.max / g).abs() < 1e-12);
        let f = fit(&nominal, &observe(&truth, None), &opts).unwrap();
        assert!(
            f.factors[0] <= hi && f.factors[0] > 1.0,
            "k = {}",
            f.factors[0]
        );
        let learnt = scaled_layers(&nominal.layers, &f.factors);
        crate::soil::validate_layers(&learnt, "seabed").unwrap();
        // a soil already at the edge cannot be learnt stronger, and the fit still runs
        let mut edge = nominal.clone();
        edge.layers[0].soil.unit_weight_n_m3 = Soil::UNIT_WEIGHT_N_M3.max;
        let f = fit(&edge, &observe(&truth, None), &opts).unwrap();
        assert!(f.factors[0] <= 1.0, "k = {}", f.factors[0]);
    }

    /// Regression (200 sites of the job-barge example's ensemble, site 24): a learnt factor
    /// at the top of its range scaled a unit weight to 30 000.000000000004 N/m³, one ulp
    /// above the soil's range (the range's end, 30 000 / g, rounded up), and the learnt
    /// seabed was refused, failing the sample. Over unit weights and cohesions on a fine
    /// grid (many of whose quotients round up or down), the scaled soil at either end of
    /// the range is valid.
    #[test]
    fn the_ends_of_the_factor_range_scale_to_valid_soils() {
        let opts = LearningOptions {
            factor_bounds: (1e-3, 1e3),
            ..LearningOptions::default()
        };
        let mut layer = spec().layers[0];
        let mut checked = 0;
        for g in (1_000..30_000).step_by(7) {
            for c in [0.0, 1_234.5, 17_089.0, 2_378.0e3] {
                layer.soil.unit_weight_n_m3 = g as f64;
                layer.soil.cohesion_pa = c;
                let (lo, hi) = factor_range(&layer, &opts);
                assert!(lo <= hi, "g {g}, c {c}: [{lo}, {hi}]");
                for k in [lo, hi] {
                    let scaled = scaled_layers(&[layer], &[k]);
                    crate::soil::validate_layers(&scaled, "seabed")
                        .unwrap_or_else(|e| panic!("g {g}, c {c}, k {k}: {e}"));
                }
                // and the ends are the range's, to a few ulps
                let hi_exact = (Soil::UNIT_WEIGHT_N_M3.max / g as f64).min(if c > 0.0 {
                    Soil::COHESION_PA.max / c
                } else {
                    f64::INFINITY
                });
                assert!(
                    (hi - hi_exact.min(1e3)).abs() <= 1e-14 * hi_exact,
                    "{hi} {hi_exact}"
                );
                checked += 1;
            }
        }
        assert!(checked > 10_000);
    }

    /// Regression (200 sites of the job-barge example's ensemble, site 24, with learning
    /// across wires): the factor carried to the next wire is the product of the prior's and
    /// the fit's, each within its range for the soil it scaled, but 19 000 · (a · b) rounded
    /// to 30 000.000000000004 N/m³ and the learnt seabed was refused. Over seeded priors at
    /// and near the top of the range, the composed factors scale to valid soils, and they
    /// are the plain products wherever those are.
    #[test]
    fn composed_factors_scale_to_valid_soils() {
        let opts = LearningOptions::default();
        use rand::Rng;
        let mut rng = SplitMix64(7);
        let mut layer = spec().layers[0];
        let mut clamped = 0;
        for i in 0..20_000 {
            layer.soil.unit_weight_n_m3 = 15_000.0 + (i % 97) as f64 * 101.0;
            let (lo, hi) = factor_range(&layer, &opts);
            let a = lo + (hi - lo) * rng.random::<f64>();
            let mut prior_scaled = layer;
            prior_scaled.soil.unit_weight_n_m3 *= a;
            prior_scaled.soil.cohesion_pa *= a;
            let (_, hi_b) = factor_range(&prior_scaled, &opts);
            // the fit at the top of its range, or just below it
            let b = if i % 2 == 0 {
                hi_b
            } else {
                hi_b * (1.0 - 1e-15)
            };
            let k = composed_factors(&[layer], &[a], &[b], &opts)[0];
            let scaled = scaled_layers(&[layer], &[k]);
            crate::soil::validate_layers(&scaled, "seabed")
                .unwrap_or_else(|e| panic!("g {}, a {a}, b {b}: {e}", layer.soil.unit_weight_n_m3));
            if k != a * b {
                clamped += 1;
                assert!(
                    (k - a * b).abs() <= 4.0 * f64::EPSILON * k,
                    "{k} against {}",
                    a * b
                );
            }
        }
        assert!(
            clamped > 0,
            "no product needed keeping in range: the test tests nothing"
        );
    }

    /// Regression (the layered field family, `crate::field`): a steer that started a few
    /// centimetres above the nominal top of a stiff clay, under a soft sand, was drilled in
    /// the clay (the true boundary 0.2 m shallower). The fit assigned it to the sand and
    /// drove the sand's factor to the end of its range (1.58, ln sd 0.05) to explain a
    /// deflection of 3° where the nominal sand gives 8.6°; every later steer in the sand then
    /// bent more than the re-plans predicted, and the bore broke the bend limit. The fit now
    /// places the boundary too. Over true boundaries 0.12-0.25 m above the nominal (a steer
    /// between them in every case), true clay factors on both sides of 1 and seeded noise,
    /// every steer is on the same side of the learnt boundary as of the true one, the sand's
    /// factor stays within e^±0.2 of its true 1, and each factor is within 3 of its standard
    /// deviations of the truth.
    #[test]
    fn a_steer_across_an_uncertain_boundary_informs_the_layer_it_was_drilled_in() {
        let base = spec();
        let soil = |name: &str| Soil::preset(name).unwrap();
        let z_nom = 1.9;
        let nominal = BoreSpec {
            layers: vec![
                Layer {
                    top_depth_m: 0.0,
                    soil: soil("soft"),
                },
                Layer {
                    top_depth_m: z_nom,
                    soil: soil("middle"),
                },
            ],
            ..base
        };
        let opts = LearningOptions::default();
        for (case, (dz, k_clay)) in [(-0.25, 1.2), (-0.12, 0.8), (-0.18, 0.8), (-0.25, 0.8)]
            .into_iter()
            .enumerate()
        {
            let mut layers = scaled_layers(&nominal.layers, &[1.0, k_clay]);
            layers[1].top_depth_m = z_nom + dz;
            let truth = BoreSpec {
                layers,
                ..nominal.clone()
            };
            for seed in [0, 1 + case as u64, 9 + case as u64] {
                let noise = (seed > 0).then_some((&opts, seed));
                let obs = observe(&truth, noise);
                // the case's premise: a steer between the nominal and the true boundary
                assert!(
                    obs.iter().any(|o| {
                        let z = o.start.position_m.z;
                        layer_index(&nominal.layers, z) != layer_index(&truth.layers, z)
                    }),
                    "boundary {} m: no steer between it and the nominal",
                    z_nom + dz
                );
                let f = fit(&nominal, &obs, &opts).unwrap();
                let learnt = f.layers(&nominal.layers);
                for o in &obs {
                    let z = o.start.position_m.z;
                    assert_eq!(
                        layer_index(&learnt, z),
                        layer_index(&truth.layers, z),
                        "boundary {} m, seed {seed}: the steer at {z:.3} m, learnt top {:.3} m",
                        z_nom + dz,
                        learnt[1].top_depth_m
                    );
                }
                // the soft layer is not made to look stronger (the bug: ln k = 0.46)
                assert!(
                    f.factors[0].ln().abs() < 0.2,
                    "boundary {} m, seed {seed}: soft k = {}",
                    z_nom + dz,
                    f.factors[0]
                );
                for (l, k_true) in [(0, 1.0), (1, k_clay)] {
                    let z = (f.factors[l].ln() - f64::ln(k_true)) / f.ln_sd[l];
                    assert!(
                        z.abs() < 3.0,
                        "boundary {} m, seed {seed}: layer {l} k = {} (sd of ln k {}), true {k_true}",
                        z_nom + dz,
                        f.factors[l],
                        f.ln_sd[l]
                    );
                }
                assert!(f.observations[0] > 0 && f.observations[1] > 0, "{f:?}");
            }
        }
    }

    #[test]
    fn scaling_multiplies_the_passive_stress() {
        let l = spec().layers;
        let s = scaled_layers(&l, &[1.7]);
        let (a, b) = (
            l[0].soil.passive_stress_pa(2.0),
            s[0].soil.passive_stress_pa(2.0),
        );
        assert!((b / a - 1.7).abs() < 1e-12);
        assert_eq!(s[0].soil.friction_angle_rad, l[0].soil.friction_angle_rad);
    }
}
