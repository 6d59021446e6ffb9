//! Typed errors of the physics core.
//!
//! Every variant carries the physical context a user needs: the parameter name, the offending
//! value and the accepted range, or the simulated time and depth at which the solver failed.
//!
//! [`ParamError`] is defined beside the key space it names ([`crate::params::key`]), so that the constants table, the keys and the error do not import each
//! other in a cycle; this is its public path.

use thiserror::Error;

pub use crate::params::key::ParamError;

/// Errors raised while simulating a stage.
#[derive(Debug, Error)]
pub enum StageError {
    /// An input parameter was rejected before simulating.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The ODE solver failed; the time and depth say where.
    #[error("ODE solver failed at t = {time_s:.6} s, depth {depth_m:.4} m: {message}")]
    Solver {
        /// Simulated time of the failure, s.
        time_s: f64,
        /// Depth below the seabed at the failure, m.
        depth_m: f64,
        /// The solver's own message.
        message: String,
    },
    /// The state stopped being finite (an overflow in the soil laws or an unstable closure).
    #[error("state became non-finite at t = {time_s:.6} s (depth {depth_m:.4} m)")]
    NonFinite {
        /// Simulated time, s.
        time_s: f64,
        /// Depth below the seabed, m.
        depth_m: f64,
    },
    /// Too many hybrid events: the stick/slip logic is chattering.
    #[error(
        "more than {limit} stick/slip events by t = {time_s:.6} s: the mode logic is chattering"
    )]
    Chattering {
        /// Simulated time, s.
        time_s: f64,
        /// The event budget that was exceeded.
        limit: usize,
    },
    /// The integrator could not keep its error in bounds with a step above machine precision,
    /// or ran out of steps: the stage is stiff at these constants. `scales` names the
    /// parameters behind the stage's shortest time scales, shortest first.
    #[error(
        "the stage is too stiff to integrate at t = {time_s:.6} s (depth {depth_m:.4} m): {cause}. Its shortest time scales: {}",
        TimeScale::list(scales)
    )]
    Stiff {
        /// Simulated time of the failure, s.
        time_s: f64,
        /// Depth below the seabed at the failure, m.
        depth_m: f64,
        /// What the integrator ran into, in words.
        cause: String,
        /// The stage's time scales and the parameters that set them, shortest first.
        scales: Vec<TimeScale>,
    },
}

/// One time scale of a stage, and the parameters (scenario keys and values) that set it.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeScale {
    /// What it is, e.g. `translation spring period 2π√(m/k3)`.
    pub what: &'static str,
    /// Its length, s.
    pub seconds: f64,
    /// The parameters, in scenario-key spelling, with their values.
    pub parameters: Vec<(&'static str, f64)>,
}

impl TimeScale {
    fn list(scales: &[TimeScale]) -> String {
        scales
            .iter()
            .map(|s| {
                let p: Vec<String> = s
                    .parameters
                    .iter()
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect();
                format!("{} = {:.3e} s ({})", s.what, s.seconds, p.join(", "))
            })
            .collect::<Vec<_>>()
            .join("; ")
    }
}
