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
}

impl Default for LearningOptions {
    fn default() -> Self {
        Self {
            prior_ln_sd: 0.3,
            deflection_sd_rad: 0.15f64.to_radians(),
            advance_sd_m: 0.01,
            sweeps: 2,
            factor_bounds: (0.25, 4.0),
        }
    }
}

impl LearningOptions {
    /// Checks the ranges; names use the keys `prior_ln_sd`, `deflection_sd_deg`,
    /// `advance_sd_m` under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for (k, v) in [
            ("prior_ln_sd", self.prior_ln_sd),
            ("deflection_sd_deg", self.deflection_sd_rad.to_degrees()),
            ("advance_sd_m", self.advance_sd_m),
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
}

impl SoilFactors {
    /// The nominal seabed: every k = 1, with the prior's uncertainty.
    pub fn nominal(layers: usize, opts: &LearningOptions) -> Self {
        Self {
            factors: vec![1.0; layers],
            ln_sd: vec![opts.prior_ln_sd; layers],
            observations: vec![0; layers],
        }
    }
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
        lo = lo.max(Soil::UNIT_WEIGHT_N_M3.min / g);
        hi = hi.min(Soil::UNIT_WEIGHT_N_M3.max / g);
    }
    if c > 0.0 {
        hi = hi.min(Soil::COHESION_PA.max / c);
    }
    (lo, hi.max(lo))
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

/// The predicted (deflection, advance) of an observed stage with `factors`.
fn predict(spec: &BoreSpec, o: &Observation, factors: &[f64]) -> Result<(f64, f64), StageError> {
    let s = BoreSpec {
        layers: scaled_layers(&spec.layers, factors),
        ..spec.clone()
    };
    let run = run_bore_from(&s, &o.start, &[o.stage], Detail::StageEnds)?;
    Ok((run.stages[0].deflection_rad, run.end.md_m - o.start.md_m))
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
    let mut by_layer: Vec<Vec<&Observation>> = vec![Vec::new(); n];
    for o in observations {
        if matches!(o.stage, BoreStage::Steer { .. }) {
            let l = layer_index(&spec.layers, o.start.position_m.z.max(0.0));
            by_layer[l].push(o);
        }
    }
    let inv_prior = 1.0 / (opts.prior_ln_sd * opts.prior_ln_sd);
    let h = 1e-3;
    for _ in 0..opts.sweeps.max(1) {
        for (l, layer_obs) in by_layer.iter().enumerate() {
            if layer_obs.is_empty() {
                continue;
            }
            out.observations[l] = layer_obs.len();
            let (lo, hi) = (ranges[l].0.ln(), ranges[l].1.ln());
            let mut u = out.factors[l].ln();
            let mut info = inv_prior;
            for _ in 0..6 {
                // normal equations of the residuals and the prior in u
                let (mut jtj, mut jtr) = (inv_prior, -u * inv_prior);
                let mut f = out.factors.clone();
                for o in layer_obs {
                    f[l] = u.exp();
                    let (th0, s0) = predict(spec, o, &f)?;
                    // a forward difference (a backward one at the upper end of the range,
                    // where the scaled soil would not be a valid soil): the Gauss-Newton
                    // step needs the slope to a few per cent, and it saves a third of the
                    // simulations
                    let d = if u + h > hi { -h } else { h };
                    f[l] = (u + d).exp();
                    let (thp, sp) = predict(spec, o, &f)?;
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
