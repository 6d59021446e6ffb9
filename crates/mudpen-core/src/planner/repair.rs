//! Repair before search: the cheap re-plan of a remainder in hand.
//!
//! On the job the rest of the schedule is re-checked after every stage from the new estimate
//! of the bit's pose. A small change of the estimate (the survey's noise, a seabed a little
//! stronger than planned) usually moves the predicted exit by a few decimetres, and a final
//! drill cut at the seabed on the old prediction then stops short of it or comes out early.
//! The stages in hand are still the right *kind* of schedule: only a few continuous settings
//! have to move. [`ValidWreckSpec::repair_from`] keeps the remainder's stages and re-solves:
//!
//! - the **tangent**: the length of the remainder's longest drill before its last steer (the
//!   first of equal ones; in the search's shapes it is the tangent L1 while the drops are not
//!   all drilled, and the next spacing drill between builds after);
//! - a **toolface offset** Δ added to every remaining steer the way the search's offset δ
//!   rolls them: a steer whose toolface points up (cos ≥ 0, a build) turns by +Δ and one
//!   that points down (a drop) by −Δ, so both push the bore to the same side;
//! - the **final drill**, recomputed as the search schedules it: for a seabed exit it runs to
//!   the seabed (and 1 m past it, cut where the bore comes out), for a pit to the point of
//!   its line nearest the pit.
//!
//! The two unknowns are solved for the exit with the search's own shooting (the residual of
//! [`super::search`], a Broyden iteration from a difference Jacobian), warm-started at the
//! remainder's values (the tangent as in hand, Δ = 0), on the search's loosened tolerance.
//! Without a drill before the last steer only Δ is solved (for the lateral miss), and
//! without a lateral miss only the tangent (for the in-plane one). The best shot is then
//! simulated densely at the job's own tolerance and judged by [`remainder_feasible`]'s judge
//! ([`super::assess_after`] on the whole bore: the clearance with the stations drilled, the
//! bend with the steers drilled, [`SoFar`]), the judge a full re-plan's answer gets. A repair
//! keeps the remainder's propulsions, so it cannot soften a first steer that breaks the bend
//! limit together with the steers just drilled: the judge refuses it, and the caller runs
//! the full search ([`ValidWreckSpec::plan_from`]), which can.
//!
//! Hand-written: it is the planner's own 2×2 shooting (see the planner's module doc) applied
//! to a given schedule instead of a shape.

use super::search::{exit_residual, final_drill_m, search_spec};
use super::{as_drilled, ValidWreckSpec, WreckSpec};
use crate::bore::{BitPose, BoreRun, BoreStage, BoreStation, Detail, SteerSpan};
use crate::error::StageError;

/// Broyden iterations of a repair after its difference Jacobian. Default of the search's
/// shooting (10) less two: a repair starts next to its answer.
pub const REPAIR_ITERATIONS: usize = 8;

/// A repaired remainder.
#[derive(Debug, Clone, PartialEq)]
pub struct Repair {
    /// The repaired remainder as drilled (a seabed exit's final drill cut where the bore
    /// comes out), the same stages as the remainder in hand.
    pub schedule: Vec<BoreStage>,
    /// Its dense run from the start, at the job's tolerance.
    pub run: BoreRun,
    /// Whether the judge accepts it ([`remainder_feasible`]: every constraint, on the whole
    /// bore). Only an accepted repair may replace the remainder in hand.
    pub feasible: bool,
    /// Shots simulated (on the search's tolerance), the dense judge's run not counted.
    pub shots: usize,
    /// The solved tangent length, m (`None`: the remainder has no drill before its last
    /// steer).
    pub tangent_m: Option<f64>,
    /// The solved toolface offset Δ, rad.
    pub toolface_offset_rad: f64,
}

/// The bore drilled before a remainder's start, as the crew knows it: what the judge of a
/// remainder ([`judge_remainder`]) measures the remainder together with.
///
/// Both constraints that span the whole bore need it: the clearance (a remainder that starts
/// past the hull keeps the clearance the bore already had under it) and the bend limit (a
/// remainder's first steer shares its bend window with the steers drilled just before the
/// start). `SoFar::default()` is a start at the entry: nothing drilled.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SoFar<'a> {
    /// The estimated stations drilled, entry first (may be empty), on the MD of the start.
    pub stations: &'a [BoreStation],
    /// The steers drilled, MD order (may be empty): their MD spans (the tally) and
    /// deflections (the survey), on the MD of the start.
    pub steers: &'a [SteerSpan],
}

/// The judge of a remainder: `remainder`, drilled from `start` in the planner's view `view`
/// with a budget of `stages_left`, simulated densely and measured with
/// [`super::assess_after`] on the whole bore drilled so far (`so_far`): the clearance over
/// its stations followed by the remainder's, the bend over every window that ends at a steer
/// of the remainder, drilled steers included. Returns the verdict and the remainder's own
/// dense run (from `start`; MD continues from `start.md_m`, the MD of `so_far`). An empty
/// remainder is not feasible.
pub fn judge_remainder(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: &[BoreStage],
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<(bool, BoreRun), StageError> {
    // the view's bore is validated already: only the remainder's stages are checked
    let run = view.bore().run_from(start, remainder, Detail::Stations)?;
    Ok((verdict(view, remainder, &run, stages_left, so_far), run))
}

/// [`judge_remainder`]'s verdict on `run`, the remainder's dense run.
fn verdict(
    view: &ValidWreckSpec,
    remainder: &[BoreStage],
    run: &BoreRun,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> bool {
    if remainder.is_empty() {
        return false;
    }
    let judge = WreckSpec {
        max_stages: stages_left,
        ..view.spec().clone()
    };
    if so_far.stations.is_empty() {
        return super::assess_after(&judge, remainder, run, so_far.steers).feasible();
    }
    let mut whole = run.clone();
    let mut all = so_far.stations.to_vec();
    all.extend_from_slice(&run.stations[1..]);
    whole.stations = all;
    super::assess_after(&judge, remainder, &whole, so_far.steers).feasible()
}

/// Whether `remainder` meets every constraint from `start` ([`judge_remainder`]).
pub fn remainder_feasible(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: &[BoreStage],
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<bool, StageError> {
    if remainder.is_empty() {
        return Ok(false);
    }
    Ok(judge_remainder(view, start, remainder, stages_left, so_far)?.0)
}

/// The toolface of a steer rolled by the offset `offset` the way the search's δ rolls its
/// steers: builds (toolface up, cos ≥ 0) by +offset, drops by −offset.
fn rolled(toolface_rad: f64, offset: f64) -> f64 {
    if toolface_rad.cos() >= 0.0 {
        toolface_rad + offset
    } else {
        toolface_rad - offset
    }
}

/// What a repair may change in a remainder.
struct Knobs<'a> {
    view: &'a ValidWreckSpec,
    /// The search's copy of the view (its loosened tolerance) and its bore.
    fast: (WreckSpec, crate::bore::ValidBoreSpec),
    start: BitPose,
    /// The remainder in hand.
    remainder: &'a [BoreStage],
    /// Its stages before the final drill.
    head: &'a [BoreStage],
    /// Index in `head` of the tangent drill, if any.
    tangent: Option<usize>,
}

/// A repair's shot: the schedule as scheduled and the residual of its exit.
struct Shot {
    schedule: Vec<BoreStage>,
    residual: [f64; 2],
}

impl Knobs<'_> {
    /// Simulates the head with the tangent `l` and the offset `offset`, then the final drill
    /// (stage ends, the search's tolerance). `None` when a seabed exit's bore is not rising
    /// after the last steer.
    fn shoot(&self, l: f64, offset: f64) -> Result<Option<Shot>, StageError> {
        let (w, bore) = (&self.fast.0, &self.fast.1);
        let mut schedule: Vec<BoreStage> = self
            .head
            .iter()
            .enumerate()
            .map(|(i, s)| match *s {
                BoreStage::Drill { .. } if Some(i) == self.tangent => {
                    BoreStage::Drill { length_m: l }
                }
                BoreStage::Drill { length_m } => BoreStage::Drill { length_m },
                BoreStage::Steer {
                    toolface_rad,
                    propulsion_n,
                } => BoreStage::Steer {
                    toolface_rad: rolled(toolface_rad, offset),
                    propulsion_n,
                },
            })
            .map(BoreStage::quantised)
            .collect();
        let head = bore.run_derived(&self.start, &schedule, Detail::StageEnds)?;
        if head.surfaced.is_some() {
            // it came out before the final drill: that is its exit
            let residual = exit_residual(w, &head);
            return Ok(Some(Shot { schedule, residual }));
        }
        let Some(l2) = final_drill_m(w, bore, &head.end) else {
            return Ok(None);
        };
        let last_drill = BoreStage::Drill { length_m: l2 }.quantised();
        let last = bore.run_derived(&head.end, &[last_drill], Detail::StageEnds)?;
        schedule.push(last_drill);
        Ok(Some(Shot {
            schedule,
            residual: exit_residual(w, &last),
        }))
    }
}

impl ValidWreckSpec {
    /// Repairs `remainder`, the rest of a job in hand, from `start` (an estimated pose) with
    /// at most `max_stages` stages: its stages kept, the tangent, a toolface offset and the
    /// final drill re-solved for the exit (see the module doc of [`self::repair`](super::repair)),
    /// then judged on the whole bore drilled so far (`so_far`: [`judge_remainder`]).
    ///
    /// `None` when the remainder cannot be repaired this way: it is empty, longer than
    /// `max_stages`, or does not end in a drill. A returned repair with
    /// [`Repair::feasible`] false is the best shot, which the judge refused. The result
    /// depends on its inputs alone (no threads).
    pub fn repair_from(
        &self,
        start: &BitPose,
        remainder: &[BoreStage],
        max_stages: usize,
        so_far: SoFar<'_>,
    ) -> Result<Option<Repair>, StageError> {
        let Some((BoreStage::Drill { .. }, head)) = remainder.split_last() else {
            return Ok(None);
        };
        if remainder.len() > max_stages {
            return Ok(None);
        }
        for (i, s) in remainder.iter().enumerate() {
            crate::bore::validate_stage(s, i)?;
        }
        let last_steer = head
            .iter()
            .rposition(|s| matches!(s, BoreStage::Steer { .. }));
        // the tangent: the longest drill before the last steer (the first of equal ones),
        // and if the judge refuses that repair, the last drill before the last steer
        let drills: Vec<(usize, f64)> = last_steer.map_or(Vec::new(), |ls| {
            head[..ls]
                .iter()
                .enumerate()
                .filter_map(|(i, s)| match *s {
                    BoreStage::Drill { length_m } => Some((i, length_m)),
                    BoreStage::Steer { .. } => None,
                })
                .collect()
        });
        let mut tangents: Vec<Option<usize>> = Vec::new();
        let mut longest: Option<(usize, f64)> = None;
        for &(i, len) in &drills {
            if longest.is_none_or(|(_, b)| len > b) {
                longest = Some((i, len));
            }
        }
        tangents.push(longest.map(|(i, _)| i));
        if let Some(&(i, _)) = drills.last() {
            if Some(i) != tangents[0] {
                tangents.push(Some(i));
            }
        }
        let mut first: Option<Repair> = None;
        let mut shots = 0;
        for tangent in tangents {
            let r = self.repair_with(
                start, remainder, head, last_steer, tangent, max_stages, so_far,
            )?;
            shots += r.shots;
            if r.feasible {
                return Ok(Some(Repair { shots, ..r }));
            }
            first.get_or_insert(r);
        }
        Ok(first.map(|r| Repair { shots, ..r }))
    }

    /// [`Self::repair_from`] with the tangent `tangent` (an index in `head`, the remainder
    /// but its final drill; `None`: no tangent).
    #[allow(clippy::too_many_arguments)] // the remainder, its parts and the judge's inputs
    fn repair_with(
        &self,
        start: &BitPose,
        remainder: &[BoreStage],
        head: &[BoreStage],
        last_steer: Option<usize>,
        tangent: Option<usize>,
        max_stages: usize,
        so_far: SoFar<'_>,
    ) -> Result<Repair, StageError> {
        let knobs = Knobs {
            view: self,
            fast: search_spec(self.spec(), self.bore()),
            start: *start,
            remainder,
            head,
            tangent,
        };
        let w = &knobs.fast.0;
        let l0 = tangent.map_or(0.0, |i| match head[i] {
            BoreStage::Drill { length_m } => length_m,
            BoreStage::Steer { .. } => unreachable!("the tangent is a drill"),
        });
        let scale = (w.exit_m - start.position_m).norm().max(1.0);
        let hi = (2.0 * scale).max(l0);
        let lateral = last_steer.is_some() && super::shooting::off_vertical_plane(start, &w.exit_m);
        let (use_l, use_d) = (tangent.is_some(), lateral);
        let goal = 0.2 * w.exit_tolerance_m;
        let count = std::cell::Cell::new(0usize);
        let shoot = |l: f64, d: f64| {
            count.set(count.get() + 1);
            knobs.shoot(l, d)
        };
        let Some(first) = shoot(l0, 0.0)? else {
            return self.judged(&knobs, None, count.get(), so_far, max_stages);
        };
        let (mut l, mut d, mut r) = (l0, 0.0, first.residual);
        let mut best = (l0, 0.0, first);
        if norm(&r) >= goal && (use_l || use_d) {
            let unknowns = (use_l, use_d);
            let Some(mut j) =
                difference_jacobian(&shoot, l0, &r, (scale, hi), unknowns, &mut best)?
            else {
                return self.judged(&knobs, Some(best), count.get(), so_far, max_stages);
            };
            for _ in 0..REPAIR_ITERATIONS {
                if norm(&r) < goal {
                    break;
                }
                let Some((dl, dd)) = super::shooting::newton_step(&j, &r, (use_l, use_d)) else {
                    break;
                };
                // a step whose bore never comes out is halved (at most three times)
                let step = (dl.clamp(-0.5 * scale, 0.5 * scale), dd.clamp(-0.3, 0.3));
                let next = super::shooting::halved_step((l, d), step, (0.0, hi), &shoot)?;
                let Some((nl, nd, s)) = next else {
                    break;
                };
                super::shooting::broyden_update(&mut j, (nl - l, nd - d), &r, &s.residual);
                l = nl;
                d = nd;
                r = s.residual;
                if norm(&r) < norm(&best.2.residual) {
                    best = (l, d, s);
                }
            }
        }
        self.judged(&knobs, Some(best), count.get(), so_far, max_stages)
    }

    /// The dense run and the judge's verdict of a repair's best shot (none: the remainder's
    /// bore never comes out after its last steer: the remainder as in hand, judged).
    fn judged(
        &self,
        knobs: &Knobs<'_>,
        best: Option<(f64, f64, Shot)>,
        shots: usize,
        so_far: SoFar<'_>,
        max_stages: usize,
    ) -> Result<Repair, StageError> {
        let view = knobs.view;
        let Some((l, d, shot)) = best else {
            let schedule = knobs.remainder.to_vec();
            let (feasible, run) =
                judge_remainder(view, &knobs.start, &schedule, max_stages, so_far)?;
            return Ok(Repair {
                schedule,
                run,
                feasible,
                shots,
                tangent_m: None,
                toolface_offset_rad: 0.0,
            });
        };
        let dense = view
            .bore()
            .run_derived(&knobs.start, &shot.schedule, Detail::Stations)?;
        // the schedule as drilled replays to this run, to the bit
        let schedule = as_drilled(&dense);
        let feasible = verdict(view, &schedule, &dense, max_stages, so_far);
        Ok(Repair {
            schedule,
            run: dense,
            feasible,
            shots,
            tangent_m: knobs.tangent.map(|_| l),
            toolface_offset_rad: d,
        })
    }
}

/// |r|, m: the size of an exit residual.
fn norm(r: &[f64; 2]) -> f64 {
    r[0].hypot(r[1])
}

/// The Jacobian of the exit residual `r` at (l0, 0) by differences, in the columns of the
/// unknowns in play (`unknowns`: the tangent, the toolface offset; the identity column
/// otherwise); `(scale, hi)` are the repair's length scale and the tangent's upper bound. A
/// difference shot nearer the exit than `best` replaces it. `None` when a difference step's
/// bore never comes out (the tangent's either way).
fn difference_jacobian<F>(
    shoot: &F,
    l0: f64,
    r: &[f64; 2],
    (scale, hi): (f64, f64),
    (use_l, use_d): (bool, bool),
    best: &mut (f64, f64, Shot),
) -> Result<Option<[[f64; 2]; 2]>, StageError>
where
    F: Fn(f64, f64) -> Result<Option<Shot>, StageError>,
{
    let mut j = [[1.0, 0.0], [0.0, 1.0]];
    if use_l {
        // a difference step whose bore never comes out is taken the other way
        let h = 0.05 * scale;
        let mut column = None;
        for lb in [l0 + h, l0 - h] {
            if !(0.0..=hi).contains(&lb) {
                continue;
            }
            if let Some(s) = shoot(lb, 0.0)? {
                column = Some((lb, s));
                break;
            }
        }
        let Some((lb, s)) = column else {
            return Ok(None);
        };
        j[0][0] = (s.residual[0] - r[0]) / (lb - l0);
        j[1][0] = (s.residual[1] - r[1]) / (lb - l0);
        if norm(&s.residual) < norm(&best.2.residual) {
            *best = (lb, 0.0, s);
        }
    }
    if use_d {
        let h = 0.02;
        let Some(s) = shoot(l0, h)? else {
            return Ok(None);
        };
        j[0][1] = (s.residual[0] - r[0]) / h;
        j[1][1] = (s.residual[1] - r[1]) / h;
        if norm(&s.residual) < norm(&best.2.residual) {
            *best = (l0, h, s);
        }
    }
    Ok(Some(j))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bore::{attitude_from_axes, inc_azi, tangent, toolface_direction};
    use crate::planner::tests::{seabed_wreck, wreck};
    use crate::planner::Plan;
    use crate::seed::SplitMix64;
    use crate::stats::standard_normal;
    use nalgebra::Vector3;
    use rand::Rng;
    use std::f64::consts::PI;

    /// The pose after the first `k` stages of the plan, with its axis turned by `d_inc` and
    /// `d_azi` and its position moved by `dp`: a fix that is off by that much.
    fn perturbed(
        w: &ValidWreckSpec,
        p: &Plan,
        k: usize,
        d_inc: f64,
        d_azi: f64,
        dp: [f64; 3],
    ) -> BitPose {
        let end = w
            .bore()
            .run(&p.report.schedule[..k], Detail::StageEnds)
            .unwrap()
            .end;
        let (inc, azi) = inc_azi(&end.axis());
        let t = tangent(inc + d_inc, azi + d_azi);
        BitPose {
            md_m: end.md_m,
            position_m: end.position_m + Vector3::from(dp),
            attitude: attitude_from_axes(&t, &toolface_direction(&t, PI)),
        }
    }

    /// Members of a family: (stages done, pose), at the ends of the plan's steer stages
    /// after `min_k` stages with at least `steers_left` steers still to come, cycled. `seed`
    /// fixes the draws: inclination, azimuth and position errors of the given sds.
    #[allow(clippy::too_many_arguments)]
    fn family(
        w: &ValidWreckSpec,
        p: &Plan,
        seed: u64,
        n: usize,
        (sd_inc_deg, sd_azi_deg, sd_pos_m): (f64, f64, f64),
        min_k: usize,
        steers_left: usize,
    ) -> Vec<(usize, BitPose)> {
        let mut s = SplitMix64(seed);
        let sched = &p.report.schedule;
        let steers: Vec<usize> = sched
            .iter()
            .enumerate()
            .filter(|(_, st)| matches!(st, BoreStage::Steer { .. }))
            .map(|(i, _)| i + 1)
            .filter(|&k| k >= min_k && crate::planner::search::steers(&sched[k..]) >= steers_left)
            .collect();
        assert!(!steers.is_empty());
        (0..n)
            .map(|m| {
                let k = steers[m % steers.len()];
                let di = sd_inc_deg.to_radians() * standard_normal(&mut s);
                let da = sd_azi_deg.to_radians() * standard_normal(&mut s);
                let dp = [0, 1, 2].map(|_| sd_pos_m * standard_normal(&mut s));
                (k, perturbed(w, p, k, di, da, dp))
            })
            .collect()
    }

    /// Seeded families of fixes off the planned path at the plan's steer stage ends: the
    /// remainder in hand misses the exit from most of them, and the repair must bring every
    /// one back to a remainder that the judge accepts, stage for stage the same kind, with
    /// the same propulsions.
    /// - the pit wreck: a survey tool's error per station (inclination 0.1°, azimuth 0.5°,
    ///   position 2 cm, 1 sd), at every steer end;
    /// - the seabed-exit wreck, whose V1 bit builds at its largest propulsion (a bore rising
    ///   to the seabed at a shallow angle moves its exit by metres per tenth of a degree):
    ///   half those errors, after the first drop and with two builds or more to come.
    #[test]
    fn repairs_a_seeded_family_of_perturbed_fixes() {
        for (name, spec, seed, sds, min_k, left) in [
            ("pit", wreck(), 11u64, (0.1, 0.5, 0.02), 1, 1),
            ("seabed", seabed_wreck(), 12, (0.05, 0.25, 0.01), 4, 2),
        ] {
            let w = ValidWreckSpec::new(spec).unwrap();
            let p = w.plan().unwrap();
            assert!(p.report.feasible, "{name}: {}", p.report.reason);
            let (mut failed_in_hand, mut n) = (0, 0);
            for (k, pose) in family(&w, &p, seed, 12, sds, min_k, left) {
                let rest = &p.report.schedule[k..];
                let left = w.max_stages - k;
                if !remainder_feasible(&w, &pose, rest, left, SoFar::default()).unwrap() {
                    failed_in_hand += 1;
                }
                let r = w
                    .repair_from(&pose, rest, left, SoFar::default())
                    .unwrap()
                    .expect("a remainder ending in a drill is repairable");
                assert!(
                    r.feasible,
                    "{name}, member {n} (after {k} stages): repair refused"
                );
                // the judge, independently: the repaired remainder replayed from the fix
                assert!(
                    remainder_feasible(&w, &pose, &r.schedule, left, SoFar::default()).unwrap()
                );
                assert_eq!(r.schedule.len(), rest.len(), "{name}: the same stages");
                for (a, b) in r.schedule.iter().zip(rest) {
                    match (a, b) {
                        (
                            BoreStage::Steer {
                                propulsion_n: fa, ..
                            },
                            BoreStage::Steer {
                                propulsion_n: fb, ..
                            },
                        ) => assert_eq!(fa, fb),
                        (BoreStage::Drill { .. }, BoreStage::Drill { .. }) => {}
                        _ => panic!("{name}: a stage changed kind"),
                    }
                }
                // the dense run is the replay of the schedule, to the bit
                let replay = w
                    .bore()
                    .run_from(&pose, &r.schedule, Detail::Stations)
                    .unwrap();
                assert_eq!(replay, r.run);
                assert!(r.shots >= 1 && r.shots <= 3 + REPAIR_ITERATIONS * 4);
                n += 1;
            }
            assert!(
                failed_in_hand >= 6,
                "{name}: only {failed_in_hand} of 12 remainders in hand failed: the family tests little"
            );
        }
    }

    /// Where a repair cannot help it must say so, and the caller searches:
    /// - a bit that dives 0.5–1° steeper than planned after the first drop (the V1 bit of the
    ///   seabed-exit wreck builds at its largest propulsion already, so the same builds
    ///   cannot bring it back up to the exit: the bore comes out metres late);
    /// - fixes under the hull raised 0.5–1 m past the clearance margin there (the clearance
    ///   is lost whatever follows);
    /// - fixes 1–3 m to the side with only the final drill left (nothing to steer with).
    ///
    /// The judge refuses every answer, and the refusal is the judge's verdict, not the
    /// repair's claim.
    #[test]
    fn defers_to_the_search_when_the_stages_cannot_absorb_the_error() {
        let mut members = 0;
        let mut s = SplitMix64(21);
        let mut u = || s.random::<f64>();
        let ws = ValidWreckSpec::new(seabed_wreck()).unwrap();
        let ps = ws.plan().unwrap();
        for _ in 0..4 {
            let k = 2;
            let d_inc = -(0.5 + 0.5 * u()).to_radians();
            let pose = perturbed(&ws, &ps, k, d_inc, 0.0, [0.0; 3]);
            let left = ws.max_stages - k;
            let r = ws.repair_from(&pose, &ps.report.schedule[k..], left, SoFar::default());
            let r = r.unwrap().unwrap();
            assert!(!r.feasible, "{:.2}° steeper: repaired?", d_inc.to_degrees());
            assert!(!remainder_feasible(&ws, &pose, &r.schedule, left, SoFar::default()).unwrap());
            members += 1;
        }
        let w = ValidWreckSpec::new(wreck()).unwrap();
        let p = w.plan().unwrap();
        let sched = &p.report.schedule;
        let (north_from, north_to) = w.hull.extent();
        let under: Vec<usize> = (1..sched.len() - 1)
            .filter(|&k| {
                let x = w
                    .bore()
                    .run(&sched[..k], Detail::StageEnds)
                    .unwrap()
                    .end
                    .position_m
                    .x;
                x > north_from + 1.0 && x < north_to - 1.0
            })
            .collect();
        assert!(!under.is_empty());
        for m in 0..4 {
            let k = under[m % under.len()];
            // the local margin there, plus 0.5-1 m
            let at = w
                .bore()
                .run(&sched[..k], Detail::StageEnds)
                .unwrap()
                .end
                .position_m;
            let margin = at.z - w.hull.bottom_at(at.x).unwrap() - w.clearance_m;
            let up = margin + 0.5 + 0.5 * u();
            let pose = perturbed(&w, &p, k, 0.0, 0.0, [0.0, 0.0, -up]);
            let left = w.max_stages - k;
            let r = w
                .repair_from(&pose, &sched[k..], left, SoFar::default())
                .unwrap()
                .unwrap();
            assert!(
                !r.feasible,
                "raised by {up:.2} m after {k} stages: repaired?"
            );
            assert!(!remainder_feasible(&w, &pose, &r.schedule, left, SoFar::default()).unwrap());
            members += 1;
        }
        // only the final drill left, off to the side
        let k = sched.len() - 1;
        for m in 0..4 {
            let side = (1.0 + 0.5 * m as f64) * if m % 2 == 0 { 1.0 } else { -1.0 };
            let pose = perturbed(&w, &p, k, 0.0, 0.0, [0.0, side, 0.0]);
            let r = w
                .repair_from(&pose, &sched[k..], 1, SoFar::default())
                .unwrap()
                .unwrap();
            assert!(
                !r.feasible,
                "{side} m to the side with one drill left: repaired?"
            );
            assert!(r.tangent_m.is_none() && r.toolface_offset_rad == 0.0);
            members += 1;
        }
        assert_eq!(members, 12);
        // not repairable at all: empty, too long for the budget, or not ending in a drill
        let start = w.bore().entry_pose();
        assert!(w
            .repair_from(&start, &[], 5, SoFar::default())
            .unwrap()
            .is_none());
        assert!(w
            .repair_from(&start, sched, 1, SoFar::default())
            .unwrap()
            .is_none());
        let steer = [BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 2000.0,
        }];
        assert!(w
            .repair_from(&start, &steer, 5, SoFar::default())
            .unwrap()
            .is_none());
    }

    /// The remainder as planned, from the planned pose: the judge accepts it as it is, and
    /// a repair of it keeps its stages with a toolface offset of at most a degree.
    #[test]
    fn an_exact_fix_repairs_to_about_the_plan() {
        let w = ValidWreckSpec::new(seabed_wreck()).unwrap();
        let p = w.plan().unwrap();
        let k = 3;
        let pose = perturbed(&w, &p, k, 0.0, 0.0, [0.0; 3]);
        let left = w.max_stages - k;
        let rest = &p.report.schedule[k..];
        assert!(remainder_feasible(&w, &pose, rest, left, SoFar::default()).unwrap());
        let r = w
            .repair_from(&pose, rest, left, SoFar::default())
            .unwrap()
            .unwrap();
        assert!(r.feasible);
        assert!(r.toolface_offset_rad.abs() <= 1f64.to_radians());
        assert_eq!(r.schedule.len(), rest.len());
    }
}
