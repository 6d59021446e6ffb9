//! Posterior sets on disk (`posterior.csv`), the model and predictive bands of every record,
//! and the bands of `mudpen paper`.

use super::config::printed_unit;
use super::config::PosteriorConfig;
use super::sample::KeptSet;
use super::sample::PosteriorOutcome;
use super::MODEL_ERROR_COLUMN;
use crate::calibrate::Group;
use crate::studies::paper_cases;
use crate::studies::quantity;
use crate::studies::unit_of;
use crate::studies::PaperConstants;
use crate::studies::Record;
use crate::studies::ReferenceData;
use anyhow::Context;
use mudpen_core::stage::stage_summary;
use mudpen_core::stats::quantile;
use rayon::prelude::*;
use serde::Deserialize;
use serde::Serialize;

// ---------------------------------------------------------------------------------------------
// Posterior sets on disk (`posterior.csv`)
// ---------------------------------------------------------------------------------------------

/// Posterior constant sets as read back from a `posterior.csv`: one column per fitted
/// parameter (`mass_kg`, `group_abc.k3_n_m`), the model error σ, and bookkeeping columns.
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorSets {
    /// The parameter columns: (key, group).
    pub parameters: Vec<(String, Group)>,
    /// One row per set: the parameters' values.
    pub values: Vec<Vec<f64>>,
    /// σ per set.
    pub model_error: Vec<f64>,
}

/// Bookkeeping columns of `posterior.csv` that are not constants.
pub(super) const BOOK_COLUMNS: [&str; 3] = ["iteration", "walker", "log_posterior"];

impl PosteriorSets {
    /// The sets of an outcome.
    pub fn of(config: &PosteriorConfig, outcome: &PosteriorOutcome) -> Self {
        Self {
            parameters: config
                .calibration
                .parameters
                .iter()
                .map(|p| (p.key.clone(), p.group))
                .collect(),
            values: outcome.sets.iter().map(|s| s.values.clone()).collect(),
            model_error: outcome.sets.iter().map(|s| s.model_error).collect(),
        }
    }

    /// Parses `posterior.csv` text. Errors name the line and column.
    pub fn from_csv(text: &str) -> anyhow::Result<Self> {
        let mut r = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let header = r.headers()?.clone();
        let mut parameters = Vec::new();
        let mut cols = Vec::new();
        let mut sigma_col = None;
        for (i, h) in header.iter().enumerate() {
            if h == MODEL_ERROR_COLUMN {
                sigma_col = Some(i);
            } else if !BOOK_COLUMNS.contains(&h) {
                let (key, group) = match h.strip_prefix("group_abc.") {
                    Some(k) => (k, Group::Abc),
                    None => (h, Group::Main),
                };
                if !mudpen_core::params::NUMERIC_KEYS.contains(&key) {
                    anyhow::bail!("column {} = \"{h}\": not a numeric [bit] key", i + 1);
                }
                parameters.push((key.to_string(), group));
                cols.push(i);
            }
        }
        let sigma_col = sigma_col
            .with_context(|| format!("no \"{MODEL_ERROR_COLUMN}\" column in the header"))?;
        let mut values = Vec::new();
        let mut model_error = Vec::new();
        for (n, row) in r.records().enumerate() {
            let row = row?;
            let num = |i: usize| -> anyhow::Result<f64> {
                let cell = row.get(i).unwrap_or("");
                let v: f64 = cell.trim().parse().with_context(|| {
                    format!("row {} column {} = \"{cell}\": not a number", n + 1, i + 1)
                })?;
                if !v.is_finite() {
                    anyhow::bail!("row {} column {} = {v}: not finite", n + 1, i + 1);
                }
                Ok(v)
            };
            values.push(
                cols.iter()
                    .map(|&i| num(i))
                    .collect::<anyhow::Result<_>>()?,
            );
            model_error.push(num(sigma_col)?);
        }
        if values.is_empty() {
            anyhow::bail!("no posterior sets");
        }
        Ok(Self {
            parameters,
            values,
            model_error,
        })
    }

    /// Constant set `k` over `base`: the columns' values set on the main set or as the A/B/C
    /// group constant.
    pub fn constants(&self, base: &PaperConstants, k: usize) -> Result<PaperConstants, String> {
        let mut pc = base.clone();
        for ((key, group), &v) in self.parameters.iter().zip(&self.values[k]) {
            match group {
                Group::Main => pc.bit.set(key, v).map_err(|e| e.to_string())?,
                Group::Abc => {
                    if let Some((k0, _)) = &base.group_abc {
                        if k0 != key {
                            return Err(format!(
                                "the sets vary group_abc.{key}, the constants declare \
                                 group_abc.{k0}"
                            ));
                        }
                    }
                    pc.group_abc = Some((key.clone(), v));
                }
            }
        }
        if let Some((key, v)) = &pc.group_abc {
            let mut c = pc.bit;
            c.set(key, *v).map_err(|e| e.to_string())?;
        }
        Ok(pc)
    }
}

/// `posterior.csv` (and `chain.csv`): iteration, walker, log_posterior, the parameters, σ.
pub(super) fn sets_csv(names: &[String], rows: &[KeptSet]) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    write_sets_csv(&mut out, names, rows.iter().cloned())?;
    Ok(out)
}

/// Writes the rows of [`sets_csv`] to `out` as they come, so that a chain of any length is
/// written without holding its text (or its rows) in memory.
pub(super) fn write_sets_csv(
    out: &mut dyn std::io::Write,
    names: &[String],
    rows: impl IntoIterator<Item = KeptSet>,
) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    let mut header: Vec<&str> = BOOK_COLUMNS.to_vec();
    header.extend(names.iter().map(String::as_str));
    if !names.iter().any(|n| n == MODEL_ERROR_COLUMN) {
        header.push(MODEL_ERROR_COLUMN);
    }
    w.write_record(&header)?;
    for s in rows {
        let mut row = vec![
            s.iteration.to_string(),
            s.walker.to_string(),
            format!("{:?}", s.log_posterior),
        ];
        row.extend(s.values.iter().map(|v| format!("{v:?}")));
        row.push(format!("{:?}", s.model_error));
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Model and predictive bands
// ---------------------------------------------------------------------------------------------

/// A 90 % band: the 5th, 50th and 95th percentiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// 5th percentile.
    pub p05: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Band {
    /// The band of `values` (NaN if empty).
    pub fn of(values: &[f64]) -> Self {
        Self {
            p05: quantile(values, 0.05),
            p50: quantile(values, 0.5),
            p95: quantile(values, 0.95),
        }
    }

    /// Whether `v` lies in [p05, p95].
    pub fn contains(&self, v: f64) -> bool {
        (self.p05..=self.p95).contains(&v)
    }
}

/// The bands of one record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordBand {
    /// Study.
    pub study: String,
    /// Case label.
    pub case: String,
    /// Quantity.
    pub quantity: String,
    /// Unit.
    pub unit: String,
    /// Paper value, if any.
    pub paper: Option<f64>,
    /// The model band: the model value's band over the posterior sets (parameter
    /// uncertainty).
    pub band: Band,
    /// The predictive band of a published number: the model value plus the error model's
    /// noise (σ and, for a published number, its rounding; [`predictive_band`]).
    pub predictive: Band,
    /// The standard deviation of the same predictive distribution ([`predictive_mixture_sd`]),
    /// the scale of [`RecordBand::standardised_residual`].
    pub predictive_sd: f64,
    /// Sets whose stage failed for this case (left out of the band).
    pub failed_sets: usize,
}

/// The bands of every record of every study A-F (in [`paper_cases`] order) over the sets, each
/// over `base`: the model value's band and the predictive band of [`predictive_band`]. Every
/// set runs every case on the fast path; sets run in parallel, and the result does not depend
/// on the thread count (nothing is drawn at random).
pub fn bands(
    base: &PaperConstants,
    sets: &PosteriorSets,
    reference: &ReferenceData,
    rounding: bool,
) -> anyhow::Result<Vec<RecordBand>> {
    let template = paper_cases(base).context("building the cases")?;
    let per_set: Vec<Vec<Option<f64>>> = (0..sets.values.len())
        .into_par_iter()
        .map(|k| -> anyhow::Result<Vec<Option<f64>>> {
            let mut pc = sets
                .constants(base, k)
                .map_err(|e| anyhow::anyhow!("posterior set {}: {e}", k + 1))?;
            pc.solver.output_interval_s = None;
            let cases = paper_cases(&pc).context("building the cases")?;
            let mut out = Vec::new();
            for c in &cases {
                let s = stage_summary(&c.spec).ok();
                for q in c.quantities {
                    out.push(
                        s.as_ref()
                            .and_then(|s| quantity(s, q))
                            .filter(|v| v.is_finite()),
                    );
                }
            }
            Ok(out)
        })
        .collect::<anyhow::Result<_>>()?;
    let mut out = Vec::new();
    let mut i = 0;
    for c in &template {
        for q in c.quantities {
            let paper = reference.lookup(c.study, &c.label, q);
            let draws: Vec<(f64, f64)> = per_set
                .iter()
                .zip(&sets.model_error)
                .filter_map(|(v, &sigma)| v[i].map(|m| (m, sigma)))
                .collect();
            let vals: Vec<f64> = draws.iter().map(|&(m, _)| m).collect();
            out.push(RecordBand {
                study: c.study.into(),
                case: c.label.clone(),
                quantity: (*q).into(),
                unit: unit_of(q).into(),
                paper,
                band: Band::of(&vals),
                predictive: predictive_band(&draws, paper, rounding),
                predictive_sd: predictive_mixture_sd(&draws, paper, rounding),
                failed_sets: per_set.len() - vals.len(),
            });
            i += 1;
        }
    }
    Ok(out)
}

/// The standard deviation of a published number about the model value `model` under the error
/// model of the [module doc](super): sd = √((σ p)² + δ²/12), with σ the set's relative model
/// error, p the published number (the model value where the paper gives none) and δ the unit
/// of p's last printed digit ([`printed_unit`]) when `rounding` is on and p is published, else
/// 0 (a withheld number has no printed form, so no rounding term).
///
/// ```
/// use mudpen_io::posterior::predictive_sd;
/// // 5 % of 1412 N, and the rounding to 1 N: √(70.6² + 1/12).
/// let sd = predictive_sd(1400.0, Some(1412.0), 0.05, true);
/// assert!((sd - (70.6f64.powi(2) + 1.0 / 12.0).sqrt()).abs() < 1e-9);
/// // A withheld number: σ of the model value only.
/// assert_eq!(predictive_sd(20.0, None, 0.05, true), 1.0);
/// ```
pub fn predictive_sd(model: f64, paper: Option<f64>, sigma: f64, rounding: bool) -> f64 {
    let scale = paper.unwrap_or(model).abs();
    let d = match paper {
        Some(p) if rounding => printed_unit(p),
        _ => 0.0,
    };
    ((sigma * scale).powi(2) + d * d / 12.0).sqrt()
}

/// The 90 % predictive band of a published number over posterior draws `(model value, σ)`:
/// the 5th, 50th and 95th percentiles of the mixture, one component a draw, of
/// N(model, [`predictive_sd`]²). The percentiles are exact (bisection of the mixture's
/// distribution function to 1e-12 of the band's scale), so the band is a pure function of the
/// draws. NaN without draws.
///
/// ```
/// use mudpen_io::posterior::predictive_band;
/// // One draw, 10 % of 20: the band is 20 ± 1.645 × 2.
/// let b = predictive_band(&[(20.0, 0.1)], None, false);
/// assert!((b.p05 - (20.0 - 1.644854 * 2.0)).abs() < 1e-5);
/// assert!((b.p50 - 20.0).abs() < 1e-9);
/// ```
pub fn predictive_band(draws: &[(f64, f64)], paper: Option<f64>, rounding: bool) -> Band {
    let comps: Vec<(f64, f64)> = draws
        .iter()
        .map(|&(m, sigma)| (m, predictive_sd(m, paper, sigma, rounding)))
        .collect();
    Band {
        p05: mixture_quantile(&comps, 0.05),
        p50: mixture_quantile(&comps, 0.5),
        p95: mixture_quantile(&comps, 0.95),
    }
}

/// The standard deviation of the predictive distribution of [`predictive_band`] over the
/// draws `(model value, σ)`: by the law of total variance, the root of the draws' mean
/// [`predictive_sd`]² (the error model) plus the variance of their model values (the
/// parameter uncertainty). NaN without draws.
///
/// ```
/// use mudpen_io::posterior::{predictive_mixture_sd, predictive_sd};
/// // One draw: the error model's sd.
/// let one = predictive_mixture_sd(&[(20.0, 0.1)], None, false);
/// assert_eq!(one, predictive_sd(20.0, None, 0.1, false));
/// // Two draws 19 and 21 with no noise: the sd of ±1.
/// assert!((predictive_mixture_sd(&[(19.0, 0.0), (21.0, 0.0)], None, false) - 1.0).abs() < 1e-12);
/// ```
pub fn predictive_mixture_sd(draws: &[(f64, f64)], paper: Option<f64>, rounding: bool) -> f64 {
    if draws.is_empty() {
        return f64::NAN;
    }
    let n = draws.len() as f64;
    let mean = draws.iter().map(|&(m, _)| m).sum::<f64>() / n;
    let var = draws
        .iter()
        .map(|&(m, sigma)| predictive_sd(m, paper, sigma, rounding).powi(2) + (m - mean).powi(2))
        .sum::<f64>()
        / n;
    var.sqrt()
}

impl RecordBand {
    /// The standardised residual of the published number, r = (p − m) / s: p the paper's
    /// number, m the predictive median (`predictive.p50`) and s the predictive sd
    /// (`predictive_sd`). Positive: the paper printed more than the model predicts. `None`
    /// where the paper gives no number.
    ///
    /// ```
    /// use mudpen_io::posterior::{Band, RecordBand};
    /// let b = RecordBand {
    ///     study: "D".into(),
    ///     case: "F=2500N".into(),
    ///     quantity: "theta_final_deg".into(),
    ///     unit: "deg".into(),
    ///     paper: Some(11.0),
    ///     band: Band { p05: 9.5, p50: 10.0, p95: 10.5 },
    ///     predictive: Band { p05: 9.0, p50: 10.0, p95: 11.0 },
    ///     predictive_sd: 0.5,
    ///     failed_sets: 0,
    /// };
    /// assert_eq!(b.standardised_residual(), Some(2.0));
    /// ```
    pub fn standardised_residual(&self) -> Option<f64> {
        self.paper
            .map(|p| (p - self.predictive.p50) / self.predictive_sd)
    }
}

/// The `q`-quantile of an equal-weight mixture of normals `(mean, sd)` (sd 0: a point mass),
/// by bisection of its distribution function. NaN for no components.
fn mixture_quantile(comps: &[(f64, f64)], q: f64) -> f64 {
    if comps.is_empty() {
        return f64::NAN;
    }
    let cdf = |x: f64| -> f64 {
        let sum: f64 = comps
            .iter()
            .map(|&(m, sd)| {
                if sd > 0.0 {
                    0.5 * libm::erfc((m - x) / (sd * std::f64::consts::SQRT_2))
                } else if x >= m {
                    1.0
                } else {
                    0.0
                }
            })
            .sum();
        sum / comps.len() as f64
    };
    // Every quantile in (0, 1) lies within 10 sd of some mean.
    let mut lo = comps
        .iter()
        .map(|&(m, sd)| m - 10.0 * sd)
        .fold(f64::INFINITY, f64::min);
    let mut hi = comps
        .iter()
        .map(|&(m, sd)| m + 10.0 * sd)
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = 1e-12 * lo.abs().max(hi.abs()).max(f64::MIN_POSITIVE);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if cdf(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

// ---------------------------------------------------------------------------------------------
// Bands for `mudpen paper`
// ---------------------------------------------------------------------------------------------

/// The shipped posterior sample (`data/posterior.csv`, written by `mudpen posterior
/// data/posterior.toml`), built in so that `mudpen paper` works from any directory. It is a
/// sample over the shipped constant set's closure and fixed constants (`data/calibrated.toml`).
pub const POSTERIOR_CSV: &str = include_str!("../../../../data/posterior.csv");

/// Where the bands of `mudpen paper` come from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum BandSource {
    /// The shipped sample ([`POSTERIOR_CSV`]) when the shipped constants are used; no bands
    /// with another constants file (the sample's fixed constants would not be its own).
    #[default]
    Auto,
    /// A `posterior.csv` file, its sets applied over the constants in use.
    File(std::path::PathBuf),
    /// No bands.
    Off,
}

/// The bands of every record (same order: the model value's 90 % band and the 90 % predictive
/// band of a published number, [`bands`] with the rounding on), over the sets of `source`
/// applied to `pc`, or `None` when there is no sample to use. `shipped_constants` says whether
/// `pc` is the shipped set (for [`BandSource::Auto`]).
pub fn paper_bands(
    pc: &PaperConstants,
    source: &BandSource,
    shipped_constants: bool,
    records: &[Record],
) -> anyhow::Result<Option<Vec<RecordBand>>> {
    let sets = match source {
        BandSource::Off => return Ok(None),
        BandSource::Auto if !shipped_constants => return Ok(None),
        BandSource::Auto => PosteriorSets::from_csv(POSTERIOR_CSV)
            .context("the built-in posterior sample data/posterior.csv")?,
        BandSource::File(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading posterior sample {}", path.display()))?;
            PosteriorSets::from_csv(&text)
                .with_context(|| format!("posterior sample {}", path.display()))?
        }
    };
    let all = bands(pc, &sets, &ReferenceData::published(), true)?;
    records
        .iter()
        .map(|r| {
            let b = all
                .iter()
                .find(|b| b.study == r.study && b.case == r.case && b.quantity == r.quantity)
                .with_context(|| format!("no band for {}:{}:{}", r.study, r.case, r.quantity))?;
            if b.paper.is_some() && !(b.predictive_sd.is_finite() && b.predictive_sd > 0.0) {
                anyhow::bail!(
                    "{}:{}:{}: predictive sd {}: no standardised residual",
                    r.study,
                    r.case,
                    r.quantity,
                    b.predictive_sd
                );
            }
            if !(b.band.p05.is_finite() && b.band.p95.is_finite()) {
                anyhow::bail!(
                    "{}:{}:{}: no posterior set simulates this case",
                    r.study,
                    r.case,
                    r.quantity
                );
            }
            Ok(b.clone())
        })
        .collect::<anyhow::Result<Vec<_>>>()
        .map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// z of the 95th percentile of the standard normal.
    const Z95: f64 = 1.644_853_626_951_472_2;

    /// A record of `draws` whose paper printed `paper`, its bands computed as [`bands`] does.
    fn record(draws: &[(f64, f64)], paper: f64) -> RecordBand {
        RecordBand {
            study: "D".into(),
            case: "F=3000N".into(),
            quantity: "p1_max_n".into(),
            unit: "N".into(),
            paper: Some(paper),
            band: Band::of(&draws.iter().map(|d| d.0).collect::<Vec<_>>()),
            predictive: predictive_band(draws, Some(paper), true),
            predictive_sd: predictive_mixture_sd(draws, Some(paper), true),
            failed_sets: 0,
        }
    }

    #[test]
    fn the_standardised_residual_is_positive_where_the_paper_printed_more() {
        // 101 draws over 995..1005 N, σ = 5 %: sd² = (σ p)² + 1/12 (rounding to 1 N) + the
        // draws' variance (1.01 × 100/12 for 101 equally spaced values).
        let draws: Vec<(f64, f64)> = (0..=100).map(|k| (995.0 + 0.1 * k as f64, 0.05)).collect();
        let var_draws = draws.iter().map(|d| (d.0 - 1000.0).powi(2)).sum::<f64>() / 101.0;
        for paper in [1100.0, 900.0] {
            let b = record(&draws, paper);
            let sd = ((0.05 * paper).powi(2) + 1.0 / 12.0 + var_draws).sqrt();
            assert!(
                (b.predictive_sd - sd).abs() < 1e-9,
                "{} vs {sd}",
                b.predictive_sd
            );
            let r = b.standardised_residual().unwrap();
            // The sign: published above the predictive median is positive, below negative.
            assert_eq!(r.signum(), (paper - 1000.0f64).signum(), "{r}");
            assert!(
                ((r - (paper - b.predictive.p50) / sd) / r).abs() < 1e-9,
                "{r}"
            );
            // A near-normal mixture: the predictive band is the median ± 1.645 sd, so
            // |r| > 1.645 is the same verdict as "outside the predictive band".
            let half = 0.5 * (b.predictive.p95 - b.predictive.p05);
            assert!((half / b.predictive_sd - Z95).abs() < 0.01, "{half}");
            assert_eq!(r.abs() > Z95, !b.predictive.contains(paper));
        }
        // No paper value, no residual.
        let mut b = record(&draws, 1000.0);
        b.paper = None;
        assert_eq!(b.standardised_residual(), None);
        assert!(predictive_mixture_sd(&[], None, true).is_nan());
    }

    #[test]
    fn the_predictive_band_holds_the_model_band_and_is_wider_by_the_model_error() {
        // 101 draws of a force spread over 995..1005 N, σ = 5 %, published as 1000 (to 1 N).
        let draws: Vec<(f64, f64)> = (0..=100).map(|k| (995.0 + 0.1 * k as f64, 0.05)).collect();
        let model = Band::of(&draws.iter().map(|d| d.0).collect::<Vec<_>>());
        let pred = predictive_band(&draws, Some(1000.0), true);
        assert!(
            pred.p05 < model.p05 && model.p95 < pred.p95,
            "{pred:?} vs {model:?}"
        );
        // Half-width ≈ 1.645 √((σ p)² + δ²/12 + the draws' variance), σ p = 50 N.
        let sd = (50.0f64.powi(2) + 1.0 / 12.0 + 100.0 / 12.0).sqrt();
        let half = 0.5 * (pred.p95 - pred.p05);
        assert!(
            (half / (Z95 * sd) - 1.0).abs() < 0.005,
            "{half} vs {}",
            Z95 * sd
        );
        assert!((pred.p50 - 1000.0).abs() < 1e-6, "{pred:?}");

        // A withheld number: σ of the model value, no rounding.
        let pred = predictive_band(&[(20.0, 0.1)], None, true);
        assert!((pred.p95 - (20.0 + Z95 * 2.0)).abs() < 1e-9, "{pred:?}");
        // The rounding alone (σ = 0): δ = 0.1 for 15.6, sd = 0.1/√12.
        let pred = predictive_band(&[(15.0, 0.0)], Some(15.6), true);
        assert!((pred.p95 - (15.0 + Z95 * 0.1 / 12f64.sqrt())).abs() < 1e-9);
        // No noise at all: the band of the draws (point masses).
        let pred = predictive_band(&draws, Some(1000.0), false);
        let no_noise: Vec<(f64, f64)> = draws.iter().map(|&(m, _)| (m, 0.0)).collect();
        let pred0 = predictive_band(&no_noise, Some(1000.0), false);
        assert!(pred0.p05 >= 995.0 && pred0.p95 <= 1005.0, "{pred0:?}");
        assert!(pred.p95 - pred.p05 > 10.0 * (pred0.p95 - pred0.p05));
        assert!(predictive_band(&[], None, true).p50.is_nan());
    }
}
