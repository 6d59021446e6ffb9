//! Realistic crossings made harder: the family on which the certificate's share of proofs is
//! measured.
//!
//! Each starts from a feasible generated crossing ([`super::generate`], with its witness)
//! whose hull starts 10-30 m after the entry (redrawn from derived seeds until one does), and
//! makes it harder in one of three ways, drawn with equal odds:
//! - the minimum bend radius raised 1.5-4×;
//! - the hull lowered by 0.5-3 m (every bottom point, its shape kept);
//! - the stage budget cut to 30-70 % of the witness's stages.
//!
//! Nothing makes it infeasible by construction: some are still feasible (the planner threads
//! them, and then they are not among the ones the certificate should prove), and the rest are
//! infeasible only in that the planner cannot thread them. The base crossing and its witness
//! are kept: the witness threads the base, which no bound may then rule out.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::{generate, Crossing, GeneratorOptions};
use crate::error::{ParamError, StageError};
use crate::planner::{HullProfile, WreckSpec};
use crate::seed::splitmix64;

/// How a feasible crossing was made harder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hardening {
    /// The minimum bend radius multiplied by this factor (1.5-4).
    BendLimit(f64),
    /// The hull lowered by this much, m (0.5-3).
    DeeperHull(f64),
    /// The stage budget cut to this many stages (30-70 % of the witness's, at least 2).
    StageBudget(usize),
}

/// A hardened crossing.
#[derive(Debug, Clone, PartialEq)]
pub struct Hardened {
    /// The seed it was generated from.
    pub seed: u64,
    /// The feasible crossing it was made from, with its witness.
    pub base: Crossing,
    /// The harder job.
    pub wreck: WreckSpec,
    /// What was made harder.
    pub hardening: Hardening,
}

/// Nearest north of the hull's start after the entry, m.
const HULL_FROM_M: f64 = 10.0;
/// Farthest north of the hull's start after the entry, m.
const HULL_TO_M: f64 = 30.0;

/// Generates the hardened crossing of `seed` (see the module doc); `opts.feasible` is
/// ignored (the base is always a feasible crossing).
pub fn generate_hardened(seed: u64, opts: &GeneratorOptions) -> Result<Hardened, StageError> {
    let base_opts = GeneratorOptions {
        feasible: true,
        ..*opts
    };
    let mut state = seed;
    for _ in 0..100 {
        let draw = splitmix64(&mut state);
        let base = match generate(draw, &base_opts) {
            Ok(c) => c,
            // a draw whose seed makes no crossing at all: draw again
            Err(StageError::Param(_)) => continue,
            Err(e) => return Err(e),
        };
        let w = &base.wreck;
        let from = w.hull.points.first().map_or(0.0, |p| p.0) - w.bore.entry_m.x;
        if !(HULL_FROM_M..=HULL_TO_M).contains(&from) {
            continue;
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(draw ^ 0x6861_7264);
        let mut wreck = w.clone();
        let hardening = match rng.random_range(0..3) {
            0 => {
                let f = rng.random_range(1.5..=4.0);
                wreck.min_bend_radius_m *= f;
                Hardening::BendLimit(f)
            }
            1 => {
                let dz = rng.random_range(0.5..=3.0);
                wreck.hull = HullProfile {
                    points: w.hull.points.iter().map(|&(n, b)| (n, b + dz)).collect(),
                };
                Hardening::DeeperHull(dz)
            }
            _ => {
                let stages = base.witness.as_ref().map_or(w.max_stages, Vec::len);
                let share = rng.random_range(0.3..=0.7);
                let n = ((stages as f64 * share).round() as usize).max(2);
                wreck.max_stages = n;
                Hardening::StageBudget(n)
            }
        };
        return Ok(Hardened {
            seed,
            base,
            wreck,
            hardening,
        });
    }
    Err(StageError::Param(ParamError::new(
        "crossing.seed",
        seed as f64,
        "a seed whose draws make a crossing with its hull 10-30 m after the entry (100 tries failed)",
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crossing::SeabedKind;

    /// Same seed, same crossing; every hull starts 10-30 m after the entry, the hardening is
    /// within its range and applied, and the base's witness threads the base.
    #[test]
    fn seeded_in_range_and_based_on_a_witness() {
        let mut kinds = [0; 3];
        for seed in 0..9 {
            let o = GeneratorOptions::v1(SeabedKind::Uniform, false);
            let h = generate_hardened(seed, &o).unwrap();
            assert_eq!(h, generate_hardened(seed, &o).unwrap());
            let from = h.wreck.hull.points[0].0 - h.wreck.bore.entry_m.x;
            assert!((HULL_FROM_M..=HULL_TO_M).contains(&from), "{from}");
            let b = &h.base.wreck;
            match h.hardening {
                Hardening::BendLimit(f) => {
                    kinds[0] += 1;
                    assert!((1.5..=4.0).contains(&f));
                    assert!((h.wreck.min_bend_radius_m - f * b.min_bend_radius_m).abs() < 1e-12);
                }
                Hardening::DeeperHull(dz) => {
                    kinds[1] += 1;
                    assert!((0.5..=3.0).contains(&dz));
                    let d = h.wreck.hull.deepest_m() - b.hull.deepest_m();
                    assert!((d - dz).abs() < 1e-12);
                }
                Hardening::StageBudget(n) => {
                    kinds[2] += 1;
                    assert_eq!(h.wreck.max_stages, n);
                    assert!(n < h.base.witness.as_ref().unwrap().len());
                }
            }
            let w = h.base.witness.as_ref().unwrap();
            let run = crate::bore::run_bore(&b.bore, w, crate::bore::Detail::Stations).unwrap();
            let r = crate::planner::BoreReport::assess(b, w.clone(), run);
            assert!(r.feasible, "seed {seed}: {}", r.reason);
        }
        assert!(kinds.iter().all(|&k| k > 0), "{kinds:?}");
    }
}
