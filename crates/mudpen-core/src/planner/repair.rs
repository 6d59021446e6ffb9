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
//! ([`super::assess`] on the whole bore), the judge a full re-plan's answer gets. A repair
//! that the judge refuses is no answer: the caller runs the full search
//! ([`ValidWreckSpec::plan_from`]).
//!
//! Hand-written: it is the planner's own 2×2 shooting (see the planner's module doc) applied
//! to a given schedule instead of a shape.

use nalgebra::Vector3;

use super::search::{exit_residual, final_drill_m, search_spec};
use super::{as_drilled, ValidWreckSpec, WreckSpec};
use crate::bore::{BitPose, BoreRun, BoreStage, BoreStation, Detail};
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

/// The judge of a remainder: `remainder`, drilled from `start` in the planner's view `view`
/// with a budget of `stages_left`, simulated densely and measured with
/// [`super::assess`] on the whole bore: `so_far` (the estimated stations drilled, entry
/// first; may be empty) followed by the remainder's. A remainder that starts past the hull
/// thus keeps the clearance the bore already had under it. Returns the verdict and the
/// remainder's own dense run (from `start`). An empty remainder is not feasible.
pub fn judge_remainder(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: &[BoreStage],
    stages_left: usize,
    so_far: &[BoreStation],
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
    so_far: &[BoreStation],
) -> bool {
    if remainder.is_empty() {
        return false;
    }
    let judge = WreckSpec {
        max_stages: stages_left,
        ..view.spec().clone()
    };
    if so_far.is_empty() {
        return super::assess(&judge, remainder, run).feasible();
    }
    let mut whole = run.clone();
    let mut all = so_far.to_vec();
    all.extend_from_slice(&run.stations[1..]);
    whole.stations = all;
    super::assess(&judge, remainder, &whole).feasible()
}

/// Whether `remainder` meets every constraint from `start` ([`judge_remainder`]).
pub fn remainder_feasible(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: &[BoreStage],
    stages_left: usize,
    so_far: &[BoreStation],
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
            .collect();
        let head = bore.run_derived(&self.start, &schedule, Detail::StageEnds)?;
        if head.surfaced.is_some() {
            // it came out before the final drill: that is its exit
            let residual = exit_residual(w, &head);
            return Ok(Some(Shot { schedule, residual }));
        }
        let Some(l2) = final_drill_m(w, &head.end) else {
            return Ok(None);
        };
        let last = bore.run_derived(
            &head.end,
            &[BoreStage::Drill { length_m: l2 }],
            Detail::StageEnds,
        )?;
        schedule.push(BoreStage::Drill { length_m: l2 });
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
    /// then judged on the whole bore (`so_far`, the estimated stations drilled, entry first;
    /// may be empty).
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
        so_far: &[BoreStation],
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
        // the longest drill before the last steer, the first of equal ones
        let tangent = last_steer.and_then(|ls| {
            let mut best: Option<(usize, f64)> = None;
            for (i, s) in head[..ls].iter().enumerate() {
                if let BoreStage::Drill { length_m } = *s {
                    if best.is_none_or(|(_, b)| length_m > b) {
                        best = Some((i, length_m));
                    }
                }
            }
            best.map(|(i, _)| i)
        });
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
        // lateral: does the target lie off the start's vertical plane? (the search's test)
        let axis = start.axis();
        let side = axis.cross(&Vector3::new(0.0, 0.0, 1.0));
        let lateral = last_steer.is_some()
            && side.norm() > 1e-9
            && ((w.exit_m - start.position_m).dot(&side.normalize())).abs() > 1e-6;
        let (use_l, use_d) = (tangent.is_some(), lateral);
        let norm = |r: &[f64; 2]| r[0].hypot(r[1]);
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
            // the Jacobian by differences (the columns of the unknowns in play)
            let mut j = [[1.0, 0.0], [0.0, 1.0]];
            if use_l {
                let h = 0.05 * scale;
                let lb = if l0 + h <= hi { l0 + h } else { l0 - h };
                match shoot(lb, 0.0)? {
                    Some(s) => {
                        j[0][0] = (s.residual[0] - r[0]) / (lb - l0);
                        j[1][0] = (s.residual[1] - r[1]) / (lb - l0);
                        if norm(&s.residual) < norm(&best.2.residual) {
                            best = (lb, 0.0, s);
                        }
                    }
                    None => {
                        return self.judged(&knobs, Some(best), count.get(), so_far, max_stages)
                    }
                }
            }
            if use_d {
                let h = 0.02;
                match shoot(l0, h)? {
                    Some(s) => {
                        j[0][1] = (s.residual[0] - r[0]) / h;
                        j[1][1] = (s.residual[1] - r[1]) / h;
                        if norm(&s.residual) < norm(&best.2.residual) {
                            best = (l0, h, s);
                        }
                    }
                    None => {
                        return self.judged(&knobs, Some(best), count.get(), so_far, max_stages)
                    }
                }
            }
            for _ in 0..REPAIR_ITERATIONS {
                if norm(&r) < goal {
                    break;
                }
                // Newton's step on the unknowns in play: both (2×2), or the tangent on the
                // in-plane residual, or the offset on the lateral one
                let (dl, dd) = match (use_l, use_d) {
                    (true, true) => {
                        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
                        if det.abs() < 1e-12 {
                            break;
                        }
                        (
                            -(j[1][1] * r[0] - j[0][1] * r[1]) / det,
                            -(-j[1][0] * r[0] + j[0][0] * r[1]) / det,
                        )
                    }
                    (true, false) => {
                        if j[0][0].abs() < 1e-12 {
                            break;
                        }
                        (-r[0] / j[0][0], 0.0)
                    }
                    _ => {
                        if j[1][1].abs() < 1e-12 {
                            break;
                        }
                        (0.0, -r[1] / j[1][1])
                    }
                };
                let mut dl = dl.clamp(-0.5 * scale, 0.5 * scale);
                let mut dd = dd.clamp(-0.3, 0.3);
                // a step whose bore never comes out is halved (at most three times)
                let mut next = None;
                for _ in 0..4 {
                    let (nl, nd) = ((l + dl).clamp(0.0, hi), (d + dd).clamp(-1.2, 1.2));
                    if (nl - l).abs() < 1e-9 && (nd - d).abs() < 1e-9 {
                        break;
                    }
                    if let Some(s) = shoot(nl, nd)? {
                        next = Some((nl, nd, s));
                        break;
                    }
                    dl *= 0.5;
                    dd *= 0.5;
                }
                let Some((nl, nd, s)) = next else {
                    break;
                };
                let (sl, sd) = (nl - l, nd - d);
                let dr = [s.residual[0] - r[0], s.residual[1] - r[1]];
                let nn = sl * sl + sd * sd;
                for (i, row) in j.iter_mut().enumerate() {
                    let jd = row[0] * sl + row[1] * sd;
                    row[0] += (dr[i] - jd) * sl / nn;
                    row[1] += (dr[i] - jd) * sd / nn;
                }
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
        so_far: &[BoreStation],
        max_stages: usize,
    ) -> Result<Option<Repair>, StageError> {
        let view = knobs.view;
        let Some((l, d, shot)) = best else {
            let schedule = knobs.remainder.to_vec();
            let (feasible, run) =
                judge_remainder(view, &knobs.start, &schedule, max_stages, so_far)?;
            return Ok(Some(Repair {
                schedule,
                run,
                feasible,
                shots,
                tangent_m: None,
                toolface_offset_rad: 0.0,
            }));
        };
        let dense = view
            .bore()
            .run_derived(&knobs.start, &shot.schedule, Detail::Stations)?;
        // the schedule as drilled replays to this run, to the bit
        let schedule = as_drilled(&dense);
        let feasible = verdict(view, &schedule, &dense, max_stages, so_far);
        Ok(Some(Repair {
            schedule,
            run: dense,
            feasible,
            shots,
            tangent_m: knobs.tangent.map(|_| l),
            toolface_offset_rad: d,
        }))
    }
}
