//! The sampler's logit coordinates: z = logit(u) of the unit-cube coordinates u, the
//! log-Jacobian of the map, a unit-cube log-density in z, and a chain mapped back to u.

use mudpen_core::mcmc::Chain;

/// The logistic function u = 1/(1 + e^(−z)), the inverse of [`logit`], evaluated without
/// overflow on either side.
///
/// ```
/// use mudpen_io::posterior::{logistic, logit};
/// assert_eq!(logistic(0.0), 0.5);
/// assert!((logistic(logit(0.9)) - 0.9).abs() < 1e-15);
/// assert!(logistic(-800.0) >= 0.0 && logistic(800.0) <= 1.0);
/// ```
pub fn logistic(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// The logit z = ln(u / (1 − u)) of u in (0, 1).
pub fn logit(u: f64) -> f64 {
    (u / (1.0 - u)).ln()
}

/// ln du/dz = ln u + ln(1 − u) at u = [`logistic`]`(z)`, evaluated as
/// −(|z| + 2 ln(1 + e^(−|z|))), exact for any finite z.
pub fn logit_log_jacobian(z: f64) -> f64 {
    -(z.abs() + 2.0 * (-z.abs()).exp().ln_1p())
}

/// A log-density on the unit cube, `log_unit(u)`, as a log-density of z = logit(u):
/// log_unit(logistic(z)) + Σ ln du_i/dz_i, −∞ where `log_unit` is not finite.
pub fn in_logit_coordinates(log_unit: &dyn Fn(&[f64]) -> f64, z: &[f64]) -> f64 {
    let u: Vec<f64> = z.iter().map(|&v| logistic(v)).collect();
    let lp = log_unit(&u);
    if lp.is_finite() {
        lp + z.iter().map(|&v| logit_log_jacobian(v)).sum::<f64>()
    } else {
        f64::NEG_INFINITY
    }
}

/// Maps a chain run in logit coordinates back to unit-cube coordinates, in place: every
/// position to u = logistic(z), every log-density to the unit cube's (the log-Jacobian
/// removed).
pub fn logit_chain_to_unit(chain: &mut Chain) {
    let d = chain.dim;
    if d == 0 {
        return;
    }
    for (p, l) in chain.positions.chunks_mut(d).zip(chain.log_prob.iter_mut()) {
        *l -= p.iter().map(|&z| logit_log_jacobian(z)).sum::<f64>();
        for z in p.iter_mut() {
            *z = logistic(*z);
        }
    }
}
