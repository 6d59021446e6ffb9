//! The density the walkers sample: the log-posterior in the sampler's coordinates (unit, or
//! logit, with the `sampler.linear` parameters scaled linearly over their bounds), each change
//! of variables' log-Jacobian added, and the maps between those coordinates and the unit cube.

use mudpen_core::mcmc::Chain;

use super::config::Coordinates;
use super::coordinates::{
    in_logit_coordinates, logistic, logit, logit_chain_to_unit, logit_log_jacobian,
};
use super::likelihood::Posterior;

impl Posterior<'_> {
    /// The log-density the walkers sample, at the config's sampler coordinates `x`: the
    /// log-posterior at u = x (unit coordinates), or at u = logistic(x) plus the log-Jacobian
    /// Σ ln(u (1 − u)) (logit coordinates), so that the density of x is the posterior's.
    pub fn log_density(&self, x: &[f64]) -> f64 {
        self.log_density_above(x, f64::NEG_INFINITY)
    }

    /// [`Self::log_density`], or −∞ as soon as it is proven below `floor`.
    pub fn log_density_above(&self, x: &[f64], floor: f64) -> f64 {
        if !self.config.linear.contains(&true) {
            return match self.config.coordinates {
                Coordinates::Unit => self.log_posterior_above(x, floor),
                Coordinates::Logit => {
                    let jacobian: f64 = x.iter().map(|&v| logit_log_jacobian(v)).sum();
                    in_logit_coordinates(&|u| self.log_posterior_above(u, floor - jacobian), x)
                }
            };
        }
        // Sampler coordinates → the linear-or-log coordinates s (logistic, or as they are) →
        // the unit cube u, each step's log-Jacobian added.
        let (s, logit_jacobian): (Vec<f64>, f64) = match self.config.coordinates {
            Coordinates::Unit => (x.to_vec(), 0.0),
            Coordinates::Logit => (
                x.iter().map(|&v| logistic(v)).collect(),
                x.iter().map(|&v| logit_log_jacobian(v)).sum(),
            ),
        };
        if s.iter().any(|v| !(0.0..=1.0).contains(v)) {
            return f64::NEG_INFINITY;
        }
        let (u, linear_jacobian) = self.linear_to_unit(&s);
        let jacobian = logit_jacobian + linear_jacobian;
        let lp = self.log_posterior_above(&u, floor - jacobian);
        if lp.is_finite() && jacobian.is_finite() {
            lp + jacobian
        } else {
            f64::NEG_INFINITY
        }
    }

    /// The unit-cube point of coordinates `s` in [0, 1]^d, in which every `sampler.linear`
    /// parameter is its value scaled linearly over its bounds (the others are their unit
    /// coordinates already), and ln |du/ds| of the map: for such a parameter,
    /// x = min + s (max − min), u = ln(x/min)/ln(max/min), ln du/ds = ln((max − min)/(x ln(max/min))).
    pub(super) fn linear_to_unit(&self, s: &[f64]) -> (Vec<f64>, f64) {
        let mut jacobian = 0.0;
        let mut u = s.to_vec();
        for ((p, lin), (ui, &si)) in self
            .config
            .calibration
            .parameters
            .iter()
            .zip(&self.config.linear)
            .zip(u.iter_mut().zip(s))
        {
            if *lin {
                let span = p.max - p.min;
                let log_ratio = (p.max / p.min).ln();
                let x = p.min + si * span;
                *ui = ((x / p.min).ln() / log_ratio).clamp(0.0, 1.0);
                jacobian += (span / (x * log_ratio)).ln();
            }
        }
        (u, jacobian)
    }

    /// The inverse of [`Self::linear_to_unit`]: the coordinates s of a unit-cube point.
    pub(super) fn unit_to_linear(&self, mut u: Vec<f64>) -> Vec<f64> {
        for ((p, lin), ui) in self
            .config
            .calibration
            .parameters
            .iter()
            .zip(&self.config.linear)
            .zip(u.iter_mut())
        {
            if *lin {
                let x = p.min * (*ui * (p.max / p.min).ln()).exp();
                *ui = ((x - p.min) / (p.max - p.min)).clamp(0.0, 1.0);
            }
        }
        u
    }

    /// Sampler coordinates of a unit-cube point (inside the open cube).
    pub(super) fn to_sampler(&self, u: Vec<f64>) -> Vec<f64> {
        let s = if self.config.linear.contains(&true) {
            self.unit_to_linear(u)
        } else {
            u
        };
        match self.config.coordinates {
            Coordinates::Unit => s,
            Coordinates::Logit => s.into_iter().map(logit).collect(),
        }
    }

    /// Maps a chain run in the sampler's coordinates to unit-cube coordinates, in place: every
    /// position to u, every log-density to the unit cube's (the log-Jacobians removed).
    pub(super) fn chain_to_unit(&self, chain: &mut Chain) {
        if self.config.coordinates == Coordinates::Logit {
            logit_chain_to_unit(chain);
        }
        let d = chain.dim;
        if d == 0 || !self.config.linear.contains(&true) {
            return;
        }
        for (p, l) in chain.positions.chunks_mut(d).zip(chain.log_prob.iter_mut()) {
            let (u, jacobian) = self.linear_to_unit(p);
            *l -= jacobian;
            p.copy_from_slice(&u);
        }
    }
}
