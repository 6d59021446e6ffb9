//! The job part of a job ensemble's `summary.json`: P(all wires threaded) per policy with
//! its Wilson interval (the generic loop summaries), each wire's rate, the expected number of
//! re-drills, and the gain from learning across wires on the same samples with McNemar's
//! exact test ([`mudpen_core::stats::mcnemar_exact_p`]).

use anyhow::Result;
use mudpen_core::stats::{mcnemar_exact_p, wilson_interval, Z95};
use serde::Serialize;

use super::super::store::{Layout, Role};
use super::{Ordered, RowBlocks};

/// A success count with its rate and Wilson 95 % interval.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Rate {
    pub(crate) evaluated: u64,
    pub(crate) successes: u64,
    pub(crate) success_rate: Option<f64>,
    pub(crate) success_ci95: [f64; 2],
}

impl Rate {
    fn of(successes: u64, evaluated: u64) -> Self {
        let (lo, hi) = wilson_interval(successes, evaluated, Z95);
        Self {
            evaluated,
            successes,
            success_rate: (evaluated > 0).then(|| successes as f64 / evaluated as f64),
            success_ci95: [lo, hi],
        }
    }
}

/// Learning across wires against the closed loop without it, on the same samples.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Paired {
    /// Samples where both thread every wire.
    pub(crate) both: u64,
    /// Only without learning across wires.
    pub(crate) closed_only: u64,
    /// Only with it.
    pub(crate) learn_only: u64,
    /// Neither.
    pub(crate) neither: u64,
    /// P(all) with learning less P(all) without, on the same samples.
    pub(crate) difference: Option<f64>,
    /// McNemar's exact two-sided p-value of the difference.
    pub(crate) mcnemar_p: f64,
}

/// `summary.json`'s `job` object.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct JobSummary {
    /// Each wire's threading rate per policy, wires in `[[wires]]` order.
    pub(crate) wires: Ordered<Ordered<Rate>>,
    /// Mean re-drills per site, per drilling policy.
    pub(crate) expected_redrills: Ordered<Option<f64>>,
    /// Learning across wires against none (with learning only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) learning_across_wires: Option<Paired>,
}

#[derive(Default)]
struct Counts {
    evaluated: u64,
    /// [loop][wire] successes.
    wire: Vec<Vec<u64>>,
    redrills: Vec<u64>,
    /// (closed all, learn all): [both, closed only, learn only, neither].
    paired: [u64; 4],
}

impl Counts {
    /// No rows counted, for `wires` wires and `loops` loops.
    fn empty(wires: usize, loops: usize) -> Self {
        Counts {
            wire: vec![vec![0; wires]; loops],
            redrills: vec![0; loops],
            ..Counts::default()
        }
    }

    /// The blocks' counts added up.
    fn merged(parts: Vec<Counts>, wires: usize, loops: usize) -> Self {
        let mut total = Counts::empty(wires, loops);
        for p in parts {
            total.evaluated += p.evaluated;
            for (a, b) in total.wire.iter_mut().zip(&p.wire) {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
            }
            for (a, b) in total.redrills.iter_mut().zip(&p.redrills) {
                *a += b;
            }
            for (a, b) in total.paired.iter_mut().zip(p.paired) {
                *a += b;
            }
        }
        total
    }
}

/// The job summary from the rows of a complete job ensemble.
pub(crate) fn job_summary(blocks: &RowBlocks, layout: &Layout) -> Result<JobSummary> {
    let cols = layout.columns_with_roles();
    let loops = layout.loops();
    let find = |name: &str| cols.iter().position(|(c, _)| c == name);
    let error_col = cols.len() - 1;
    let wire_cols: Vec<Vec<usize>> = loops
        .iter()
        .map(|l| {
            layout
                .wires
                .iter()
                .filter_map(|w| find(&format!("{l}_wire_{w}")))
                .collect()
        })
        .collect();
    let redrill_cols: Vec<Option<usize>> = loops
        .iter()
        .map(|l| find(&format!("{l}_redrills")))
        .collect();
    let all_closed = find("closed_all");
    let all_learn = find("learn_all");
    debug_assert!(cols.iter().any(|(_, r)| *r == Role::Flag(0)));
    let (parts, _) = blocks.pass(
        || Counts::empty(layout.wires.len(), loops.len()),
        |c, f| {
            if !f[error_col].is_empty() {
                return;
            }
            c.evaluated += 1;
            for (g, ws) in wire_cols.iter().enumerate() {
                for (k, &i) in ws.iter().enumerate() {
                    c.wire[g][k] += u64::from(f[i] == "1");
                }
                if let Some(i) = redrill_cols[g] {
                    c.redrills[g] += f[i].parse::<u64>().unwrap_or(0);
                }
            }
            if let (Some(a), Some(b)) = (all_closed, all_learn) {
                let k = match (f[a] == "1", f[b] == "1") {
                    (true, true) => 0,
                    (true, false) => 1,
                    (false, true) => 2,
                    (false, false) => 3,
                };
                c.paired[k] += 1;
            }
        },
    )?;
    let total = Counts::merged(parts, layout.wires.len(), loops.len());
    let n = total.evaluated;
    let wires = Ordered(
        layout
            .wires
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let per = loops
                    .iter()
                    .enumerate()
                    .map(|(g, l)| (l.to_string(), Rate::of(total.wire[g][k], n)))
                    .collect();
                (w.clone(), Ordered(per))
            })
            .collect(),
    );
    let expected_redrills = Ordered(
        loops
            .iter()
            .enumerate()
            .filter(|(g, _)| redrill_cols[*g].is_some())
            .map(|(g, l)| {
                let mean = (n > 0).then(|| total.redrills[g] as f64 / n as f64);
                (l.to_string(), mean)
            })
            .collect(),
    );
    let learning_across_wires = all_learn.map(|_| {
        let [both, closed_only, learn_only, neither] = total.paired;
        Paired {
            both,
            closed_only,
            learn_only,
            neither,
            difference: (n > 0).then(|| (learn_only as f64 - closed_only as f64) / n as f64),
            mcnemar_p: mcnemar_exact_p(closed_only, learn_only),
        }
    });
    Ok(JobSummary {
        wires,
        expected_redrills,
        learning_across_wires,
    })
}
