//! Statistics and random draws: the one declaration of each, shared by the core, the I/O
//! layer and the tests.
//!
//! - [`unit_f64`], [`standard_normal`] (Box-Muller) and [`normal_quantile`] (Φ⁻¹), with
//!   [`Z95`]; the seeding generator is [`crate::seed`];
//! - [`Moments`] (streaming mean, sd, min, max) and [`wilson_interval`];
//! - [`ExactQuantiles`] (a stream's exact quantiles in three passes) and [`quantile`] (of a
//!   slice), both type 7;
//! - the chains' convergence diagnostics: [`integrated_time`], [`effective_sample_size`],
//!   [`split_rhat`], [`rank_normalized_split_rhat`], and the bulk and tail effective sample
//!   sizes [`bulk_ess`] and [`tail_ess`] (over [`split_chain_ess`]);
//! - [`cholesky_lower`], the factor of a covariance for correlated draws;
//! - [`mcnemar_exact_p`], McNemar's exact test of two rates on the same samples.
//!
//! It implements no equation of the paper. Hand-written because each piece is short and its
//! exact, order-fixed arithmetic is part of the reproducible outputs: a merged set of shards is
//! byte-identical to a single run, and a seed gives the samples and the chain it gave before.

mod cholesky;
mod diagnostics;
mod moments;
mod normal;
mod paired;
mod quantiles;

pub use cholesky::cholesky_lower;
pub use diagnostics::{
    bulk_ess, effective_sample_size, integrated_time, rank_normalized_split_rhat, split_chain_ess,
    split_rhat, tail_ess, WINDOW_C,
};
pub use moments::{wilson_interval, Moments};
pub use normal::{normal_quantile, standard_normal, unit_f64, Z95};
pub use paired::mcnemar_exact_p;
pub use quantiles::{quantile, ExactQuantiles, QUANTILES, QUANTILE_BINS, QUANTILE_BIN_CAP};
