//! How the wreck outputs write numbers: shortest round-trip text, or the programme's
//! precision (mm, N, 0.1°) without the sign of a rounded zero; non-finite values refused.

use anyhow::Result;

/// A number as shortest round-trip text.
pub(crate) fn num(v: f64) -> String {
    format!("{v}")
}

/// `text`, a fixed-point number, without the sign of a value that rounds to zero.
fn unsigned_zero(text: String) -> String {
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => text,
    }
}

/// A length to the millimetre, as written in `schedule.csv`.
pub(crate) fn mm(v: f64) -> String {
    unsigned_zero(format!("{v:.3}"))
}

/// A force to the newton, as written in `schedule.csv`.
pub(crate) fn newton(v: f64) -> String {
    unsigned_zero(format!("{v:.0}"))
}

/// An angle to 0.1°, as written in `schedule.csv`.
pub(crate) fn deg1(v: f64) -> String {
    unsigned_zero(format!("{v:.1}"))
}

pub(crate) fn finite_or_bail(nums: &[f64], what: &str, index: usize) -> Result<()> {
    if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
        anyhow::bail!("non-finite value {v} in {what} {index}: refusing to write it");
    }
    Ok(())
}
