//! The schedule search of the planner (see the module doc of [`super`]).

use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::Mutex;

use rayon::prelude::*;

use super::bound::{bounds_under, Bounds, CapacityRow};
use super::{as_drilled, assess_after, Assessment, BoreReport, ExitKind, Plan, WreckSpec};
use crate::bore::{
    high_side, BitPose, BoreRun, BoreStage, BoreStation, Detail, StageRecord, SteerSpan,
    ValidBoreSpec,
};
use crate::error::StageError;
use crate::programme::{quantise_length_m, quantise_length_up_m, quantise_toolface_rad};

mod shapes;
mod table;
#[cfg(test)]
mod tests;

use super::shooting::{broyden_update, halved_step, newton_step, off_vertical_plane};
use shapes::{Limits, Shape};
use table::grid;
pub use table::ResponseTable;

/// Steps of the descent's bracketed solve ([`Ctx::descent_m`]).
const DESCENT_STEPS: usize = 24;
/// How close to its hold depth the descent puts the bit, m.
const DESCENT_TOLERANCE_M: f64 = 0.01;
/// How many shapes are simulated as they are when no shot of any shape came out, for the
/// best attempt an infeasible verdict reports.
const OPEN_ATTEMPTS: usize = 8;
/// Relative tolerance of the search's shots (looser than a scenario's default 1e-8: stage ends
/// move by < 1e-5 m). Every kept schedule is judged again at the scenario's own tolerance.
const SEARCH_RTOL: f64 = 1e-6;
/// The propulsion grid of the chosen steers, N (the issue allows a grid of at most 50 N).
pub const PROPULSION_GRID_N: f64 = 10.0;
/// Depth step of the response table, m.
const DEPTH_CELL_M: f64 = 0.25;
/// How far the final drill of a seabed exit is scheduled past the seabed, m; the bore is cut
/// where it comes out, and the plan's schedule gives the cut length.
const SEABED_OVERSHOOT_M: f64 = 1.0;
/// Share of the bend budget a steer aims at: the deflection of a chosen propulsion is
/// interpolated, so it aims a little below its share and is corrected if it still overshoots.
const AIM: f64 = 0.97;
/// How much further than the bend window past the last drilled steer's end a lead drill
/// takes the first steer, m: a window's gap must be exceeded, not met, and a centimetre
/// keeps the drill a stage of the job (the job loops drop drills shorter than a millimetre).
const LEAD_MARGIN_M: f64 = 0.01;

/// The search's context.
struct Ctx {
    /// The judge's wreck at the search's tolerance.
    fast: WreckSpec,
    /// Its bore, validated.
    fast_bore: ValidBoreSpec,
    table: ResponseTable,
    start: BitPose,
    kmax: f64,
    /// The steers drilled before the start whose end lies within a bend window of it (MD
    /// order; empty from the entry): the only ones a steer of the remainder can share a
    /// window with.
    drilled: Vec<SteerSpan>,
    /// The MD after the start that clears their window, m (0 when `drilled` is empty): a
    /// steer starting further on shares no window with them.
    clear_m: f64,
    /// The steers simulated so far, by the bits of their start pose, toolface and propulsion:
    /// the shots of one shape, and shapes alike, share their first steers.
    steers: Mutex<HashMap<SteerKey, BoreRun>>,
}

/// The bits of a steer's start pose (MD, position, attitude), toolface and propulsion.
type SteerKey = [u64; 15];

/// The memo key of a steer at toolface `tf` and propulsion `f` from `pose`.
fn steer_key(pose: &BitPose, tf: f64, f: f64) -> SteerKey {
    let mut k = [0u64; 15];
    k[0] = pose.md_m.to_bits();
    for i in 0..3 {
        k[1 + i] = pose.position_m[i].to_bits();
    }
    for (i, x) in pose.attitude.matrix().iter().enumerate() {
        k[4 + i] = x.to_bits();
    }
    k[13] = tf.to_bits();
    k[14] = f.to_bits();
    k
}

/// A simulated shot.
#[derive(Debug, Clone)]
struct Shot {
    schedule: Vec<BoreStage>,
    run: BoreRun,
    residual: [f64; 2],
}

/// A shot being built: the pose reached, the schedule and its simulated run so far.
struct Building {
    pose: BitPose,
    schedule: Vec<BoreStage>,
    run: BoreRun,
}

impl Building {
    fn into_shot(self, residual: [f64; 2]) -> Shot {
        Shot {
            schedule: self.schedule,
            run: self.run,
            residual,
        }
    }
}

/// A shape's deflection budget per steer, rad, and the cap just below it that a steer aims
/// under.
#[derive(Clone, Copy)]
struct SteerBudget {
    budget: f64,
    cap: f64,
}

impl Ctx {
    /// The search's context for `judge` (its bore `judge_bore`, validated) from `start`, after
    /// the steers `drilled` (MD order).
    fn new(
        judge: &WreckSpec,
        judge_bore: &ValidBoreSpec,
        start: &BitPose,
        drilled: &[SteerSpan],
    ) -> Self {
        let (fast, fast_bore) = search_spec(judge, judge_bore);
        // only the drilled steers that a steer from the start on can share a window with
        let drilled: Vec<SteerSpan> = drilled
            .iter()
            .copied()
            .filter(|s| start.md_m - s.md_end_m <= judge.bend_window_m)
            .collect();
        // up to the millimetre: the lead must clear the window, rounding included
        let clear_m = drilled.last().map_or(0.0, |s| {
            quantise_length_up_m(
                (s.md_end_m + judge.bend_window_m - start.md_m).max(0.0) + LEAD_MARGIN_M,
            )
        });
        Ctx {
            table: ResponseTable::new(&fast, &fast_bore),
            fast,
            fast_bore,
            start: *start,
            kmax: 1.0 / judge.min_bend_radius_m,
            drilled,
            clear_m,
            steers: Mutex::new(HashMap::new()),
        }
    }

    /// Appends `stage` to the shot being built; returns false once the bore has surfaced.
    fn push(
        &self,
        pose: &mut BitPose,
        stage: BoreStage,
        schedule: &mut Vec<BoreStage>,
        run: &mut BoreRun,
    ) -> Result<bool, StageError> {
        let stage = stage.quantised();
        let one = self
            .fast_bore
            .run_derived(pose, &[stage], Detail::StageEnds)?;
        self.append(pose, stage, one, schedule, run);
        Ok(run.surfaced.is_none())
    }

    fn append(
        &self,
        pose: &mut BitPose,
        stage: BoreStage,
        one: BoreRun,
        schedule: &mut Vec<BoreStage>,
        run: &mut BoreRun,
    ) {
        let index = run.stages.len();
        for mut rec in one.stages {
            rec.index = index;
            run.stages.push(rec);
        }
        for mut st in one.stations.into_iter().skip(1) {
            st.stage = index;
            run.stations.push(st);
        }
        if let Some(mut s) = one.surfaced {
            s.stage = index;
            run.surfaced = Some(s);
        }
        run.end = one.end;
        *pose = one.end;
        schedule.push(stage);
    }

    /// The aim and the cap of a steer starting at MD `md_m` after the stages of `run` (the
    /// shot so far), from the shape's `target` and `cap`: both at most what the steer's bend
    /// window has left when steers drilled before the start are within reach (kmax × window
    /// less every steer, drilled or in `run`, whose end lies within a window of `md_m`:
    /// [`crate::bore::bend_curvature_after`]'s runs that end at this steer). Unchanged
    /// otherwise: the shape's spacing keeps its own steers within their shares.
    fn limited(&self, md_m: f64, run: &BoreRun, target: f64, cap: f64) -> (f64, f64) {
        if self.drilled.is_empty() {
            return (target, cap);
        }
        let window = self.fast.bend_window_m;
        let used: f64 = self
            .drilled
            .iter()
            .copied()
            .chain(run.stages.iter().filter_map(SteerSpan::of))
            .filter(|s| md_m - s.md_end_m <= window)
            .map(|s| s.deflection_rad.abs())
            .sum();
        let left = self.kmax * window - used;
        (target.min(AIM * left), cap.min(left * (1.0 - 1e-6)))
    }

    /// A steer at toolface `tf` whose propulsion gives the largest deflection up to `target`,
    /// corrected on the simulated deflection if it exceeds `cap` (both first [`Self::limited`]
    /// by the steers before it).
    #[allow(clippy::too_many_arguments)] // the pose, the shot being built and the steer's aim
    fn steer(
        &self,
        pose: &mut BitPose,
        tf: f64,
        up: bool,
        target: f64,
        cap: f64,
        schedule: &mut Vec<BoreStage>,
        run: &mut BoreRun,
    ) -> Result<bool, StageError> {
        let (lo, hi) = (self.fast.propulsion_min_n, self.fast.propulsion_max_n);
        let tf = quantise_toolface_rad(tf);
        let (target, cap) = self.limited(pose.md_m, run, target, cap);
        let mut f = self.table.propulsion_for(up, pose.position_m.z, target)?;
        let mut one = None;
        for _ in 0..5 {
            let stage = BoreStage::Steer {
                toolface_rad: tf,
                propulsion_n: f,
            };
            let r = self.steer_run(pose, tf, f)?;
            let theta = r.stages[0].deflection_rad;
            let over = theta > cap && f > lo;
            one = Some((stage, r));
            if !over {
                break;
            }
            let next = grid(f * (target / theta).min(0.99), lo, hi);
            f = if next < f {
                next
            } else {
                (f - PROPULSION_GRID_N).max(lo)
            };
        }
        let (stage, r) = one.expect("at least one attempt");
        self.append(pose, stage, r, schedule, run);
        Ok(run.surfaced.is_none())
    }

    /// The steer at toolface `tf` and propulsion `f` simulated from `pose`, or its run from
    /// [`Self::steers`] when simulated before: the same bits either way.
    fn steer_run(&self, pose: &BitPose, tf: f64, f: f64) -> Result<BoreRun, StageError> {
        let stage = BoreStage::Steer {
            toolface_rad: tf,
            propulsion_n: f,
        };
        let key = steer_key(pose, tf, f);
        if let Some(r) = self.steers.lock().expect("steer memo lock").get(&key) {
            return Ok(r.clone());
        }
        let r = self
            .fast_bore
            .run_derived(pose, &[stage], Detail::StageEnds)?;
        self.steers
            .lock()
            .expect("steer memo lock")
            .insert(key, r.clone());
        Ok(r)
    }

    /// Simulates `shape` with tangent `l1` (a level-hold-build shape: and hold `hold`) and
    /// toolface offset `delta`; `None` when the bore is not rising after its last steer (it
    /// would never come out).
    fn shoot(
        &self,
        shape: &Shape,
        l1: f64,
        hold: f64,
        delta: f64,
    ) -> Result<Option<Shot>, StageError> {
        self.shoot_part(shape, l1, hold, delta, Part::Whole)
    }

    /// [`Self::shoot`] of the part `part` of the shape: with [`Part::Open`], a bore that is
    /// not rising after its last steer is returned as it is, without a final drill (an
    /// attempt to report, not to solve on); with [`Part::Descent`] the bore ends after the
    /// last level-off steer (its residual is not computed).
    fn shoot_part(
        &self,
        shape: &Shape,
        l1: f64,
        hold: f64,
        delta: f64,
        part: Part,
    ) -> Result<Option<Shot>, StageError> {
        let mut b = self.building();
        let budget = self.kmax * self.fast.bend_window_m / shape.per_window as f64;
        let lim = SteerBudget {
            budget,
            cap: budget * (1.0 - 1e-6),
        };
        // a descent ends after its last level-off steer (when it has one)
        let descent_only = part == Part::Descent && shape.levels > 0;
        let alive = self.descend(&mut b, shape, l1, delta, lim)?
            && self.level_off(&mut b, shape, hold, delta, lim, part)?
            && (descent_only || self.build_up(&mut b, shape, delta, lim)?);
        self.finish(b, part, alive)
    }

    /// A shot at the start: the entry station, no stage yet.
    fn building(&self) -> Building {
        let pose = self.start;
        Building {
            pose,
            schedule: Vec::new(),
            run: BoreRun {
                stations: vec![BoreStation::entry(&pose)],
                stages: Vec::<StageRecord>::new(),
                end: pose,
                surfaced: None,
            },
        }
    }

    /// Appends a drill of `length_m`; false once the bore has come out or ended.
    fn drill(&self, b: &mut Building, length_m: f64) -> Result<bool, StageError> {
        self.push(
            &mut b.pose,
            BoreStage::Drill { length_m },
            &mut b.schedule,
            &mut b.run,
        )
    }

    /// Appends a steer ([`Self::steer`]); false once the bore has come out or ended.
    fn turn(
        &self,
        b: &mut Building,
        tf: f64,
        up: bool,
        target: f64,
        cap: f64,
    ) -> Result<bool, StageError> {
        self.steer(
            &mut b.pose,
            tf,
            up,
            target,
            cap,
            &mut b.schedule,
            &mut b.run,
        )
    }

    /// The descent: the lead (before a drop), the drops with their spacings, and the
    /// tangent `l1`; false once the bore has come out or ended.
    fn descend(
        &self,
        b: &mut Building,
        shape: &Shape,
        l1: f64,
        delta: f64,
        lim: SteerBudget,
    ) -> Result<bool, StageError> {
        if shape.lead_m > 0.0 && shape.drops > 0 && !self.drill(b, shape.lead_m)? {
            return Ok(false);
        }
        for k in 0..shape.drops {
            let target = AIM * lim.budget * shape.drop_share;
            if !self.turn(b, PI - delta, false, target, lim.cap)? {
                return Ok(false);
            }
            let len = if k + 1 < shape.drops {
                shape.spacing_m
            } else {
                l1
            };
            if !self.drill(b, len)? {
                return Ok(false);
            }
        }
        if shape.drops == 0 {
            return self.drill(b, l1);
        }
        Ok(true)
    }

    /// The level-off: each steer takes its share of the dip left, as far as its budget
    /// allows (a roll by `delta` turns only cos δ of a deflection in the vertical), then a
    /// spacing or, after the last, the hold; a [`Part::Descent`] ends after the last steer.
    /// False once the bore has come out or ended.
    fn level_off(
        &self,
        b: &mut Building,
        shape: &Shape,
        hold: f64,
        delta: f64,
        lim: SteerBudget,
        part: Part,
    ) -> Result<bool, StageError> {
        for k in 0..shape.levels {
            let dip = b.pose.axis().z.clamp(-1.0, 1.0).asin().max(0.0);
            let share = dip / (shape.levels - k) as f64 / delta.cos().max(0.1);
            if !self.turn(b, delta, true, share.min(AIM * lim.budget), lim.cap)? {
                return Ok(false);
            }
            if k + 1 == shape.levels && part == Part::Descent {
                return Ok(true);
            }
            let len = if k + 1 < shape.levels {
                shape.spacing_m
            } else {
                hold
            };
            if !self.drill(b, len)? {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The build-up: the builds with their spacings; false once the bore has come out or
    /// ended.
    fn build_up(
        &self,
        b: &mut Building,
        shape: &Shape,
        delta: f64,
        lim: SteerBudget,
    ) -> Result<bool, StageError> {
        for k in 0..shape.builds {
            let target = AIM * lim.budget * shape.build_share;
            if !self.turn(b, delta, true, target, lim.cap)? {
                return Ok(false);
            }
            if k + 1 < shape.builds && !self.drill(b, shape.spacing_m)? {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The shot of a built shape: a descent as it is (if alive); otherwise, if still alive,
    /// with its final drill to the exit (a bore not rising never comes out: `None`, or for
    /// [`Part::Open`] the shot as it is), and its exit residual.
    fn finish(&self, mut b: Building, part: Part, alive: bool) -> Result<Option<Shot>, StageError> {
        if part == Part::Descent {
            return Ok(alive.then(|| b.into_shot([f64::INFINITY; 2])));
        }
        if alive {
            let Some(l2) = final_drill_m(&self.fast, &self.fast_bore, &b.pose) else {
                // not rising: it never comes out
                return Ok((part == Part::Open).then(|| b.into_shot([f64::INFINITY; 2])));
            };
            self.drill(&mut b, l2)?;
        }
        let residual = exit_residual(&self.fast, &b.run);
        // the schedule as scheduled (a seabed exit's last drill runs past the seabed): the
        // judge re-simulates it at its own tolerance and cuts it where it comes out there
        Ok(Some(b.into_shot(residual)))
    }

    /// Solves `shape` for the exit; returns every shot it simulated, the last being the best.
    /// A drop-tangent-build shape solves its tangent and the toolface offset; a
    /// level-hold-build shape first solves its descent tangent for its hold depth (at no
    /// offset), then its hold and the offset.
    fn solve(&self, shape: &Shape) -> Result<Vec<Shot>, StageError> {
        let lo = shape.shortest_solved_m();
        if shape.levels == 0 {
            return self.solve_drill(lo, |l, d| self.shoot(shape, l, 0.0, d));
        }
        let Some(l1) = self.descent_m(shape)? else {
            return Ok(Vec::new());
        };
        self.solve_drill(lo, |h, d| self.shoot(shape, l1, h, d))
    }

    /// The descent tangent of a level-hold-build `shape` that puts the bit at the shape's
    /// hold depth after its last level-off steer (at no toolface offset; to
    /// [`DESCENT_TOLERANCE_M`], by Illinois regula falsi steps inside a bracket), its shortest
    /// length when that is already deep enough, the shortest tangent (to the millimetre) that
    /// reaches the depth where the depth jumps past it, or `None` when no tangent up to twice
    /// the distance to the exit reaches it or [`DESCENT_STEPS`] steps do not settle.
    fn descent_m(&self, shape: &Shape) -> Result<Option<f64>, StageError> {
        let scale = (self.fast.exit_m - self.start.position_m).norm().max(1.0);
        let lo = if shape.drops == 0 {
            shape.lead_m
        } else {
            shape.spacing_m
        };
        let hi = (2.0 * scale).max(lo);
        let target = shape.hold_depth_m;
        let depth = |l: f64| -> Result<Option<f64>, StageError> {
            let shot = self.shoot_part(shape, l, 0.0, 0.0, Part::Descent)?;
            Ok(shot.map(|s| s.run.end.position_m.z - target))
        };
        let Some(f_lo) = depth(lo)? else {
            return Ok(None);
        };
        if f_lo >= 0.0 {
            return Ok(Some(lo));
        }
        // a first step as if the depth grew by sin(dip) per metre of the tangent
        let dip = self.start.axis().z.max(0.1);
        let (mut a, mut fa) = (lo, f_lo);
        let mut b = (lo - f_lo / dip).min(hi);
        let Some(mut fb) = depth(b)? else {
            return Ok(None);
        };
        // widen until the bracket holds the depth
        while fb < 0.0 {
            if b >= hi {
                return Ok(None);
            }
            (a, fa) = (b, fb);
            b = (b + 2.0 * (b - lo)).min(hi);
            let Some(f) = depth(b)? else {
                return Ok(None);
            };
            fb = f;
        }
        // regula falsi on [a, b] (fa < 0 <= fb), with the Illinois step: an end kept twice
        // running has its weight halved, so the bracket shrinks from both sides (plain
        // regula falsi can keep one end for good and stall far from the depth)
        let (mut wa, mut wb) = (1.0, 1.0);
        let mut last = 0i8; // the end replaced last: -1 a, 1 b
        for _ in 0..DESCENT_STEPS {
            if fb.abs() < DESCENT_TOLERANCE_M {
                return Ok(Some(b));
            }
            let (ga, gb) = (wa * fa, wb * fb);
            let mut x = quantise_length_m(a - ga * (b - a) / (gb - ga));
            if x <= a || x >= b {
                // the step rounds onto an end: bisect
                x = quantise_length_m(0.5 * (a + b));
            }
            if x <= a || x >= b {
                // a and b one length quantum apart: the depth jumps (a steer meets a layer
                // boundary), and b is the shortest tangent that reaches it
                return Ok(Some(b));
            }
            let Some(fx) = depth(x)? else {
                return Ok(None);
            };
            if fx < 0.0 {
                (a, fa, wa) = (x, fx, 1.0);
                if last == -1 {
                    wb *= 0.5;
                }
                last = -1;
            } else {
                (b, fb, wb) = (x, fx, 1.0);
                if last == 1 {
                    wa *= 0.5;
                }
                last = 1;
            }
        }
        // not converged: no descent for this shape
        Ok((fb.abs() < DESCENT_TOLERANCE_M).then_some(b))
    }

    /// Solves the solved drill of a shape (at least `lo`) and the toolface offset for the
    /// exit with `shoot` (a Broyden iteration); returns every shot it simulated, the last
    /// being the best.
    fn solve_drill(
        &self,
        lo: f64,
        shoot: impl Fn(f64, f64) -> Result<Option<Shot>, StageError>,
    ) -> Result<Vec<Shot>, StageError> {
        let w = &self.fast;
        let scale = (w.exit_m - self.start.position_m).norm().max(1.0);
        // (at least `lo`: near the exit, when re-planning, the scale can be below the spacing)
        let hi = (2.0 * scale).max(lo);
        let lateral = off_vertical_plane(&self.start, &w.exit_m);
        let mut shots = Vec::new();
        let norm = |r: &[f64; 2]| r[0].hypot(r[1]);
        // a coarse scan of the drill for a start
        let mut best: Option<(f64, [f64; 2])> = None;
        for frac in [0.1, 0.35, 0.7] {
            let l1 = (lo + frac * scale).min(hi);
            if let Some(s) = shoot(l1, 0.0)? {
                if best.is_none_or(|(_, r)| norm(&s.residual) < norm(&r)) {
                    best = Some((l1, s.residual));
                }
                shots.push(s);
            }
        }
        let Some((mut l1, mut r)) = best else {
            return Ok(shots);
        };
        let mut delta = 0.0;
        // Jacobian by differences, then Broyden updates
        let mut j = [[1.0, 0.0], [0.0, 1.0]];
        let h1 = 0.05 * scale;
        let l1b = if l1 + h1 <= hi { l1 + h1 } else { l1 - h1 };
        match shoot(l1b, 0.0)? {
            Some(s) => {
                j[0][0] = (s.residual[0] - r[0]) / (l1b - l1);
                j[1][0] = (s.residual[1] - r[1]) / (l1b - l1);
                shots.push(s);
            }
            None => return Ok(shots),
        }
        if lateral {
            let h2 = 0.05;
            match shoot(l1, h2)? {
                Some(s) => {
                    j[0][1] = (s.residual[0] - r[0]) / h2;
                    j[1][1] = (s.residual[1] - r[1]) / h2;
                    shots.push(s);
                }
                None => return Ok(shots),
            }
        }
        let goal = 0.2 * w.exit_tolerance_m;
        for _ in 0..10 {
            if norm(&r) < goal {
                break;
            }
            let Some((dl, dd)) = newton_step(&j, &r, (true, lateral)) else {
                break;
            };
            // a step whose bore never comes out is halved (at most three times)
            let step = (dl.clamp(-0.5 * scale, 0.5 * scale), dd.clamp(-0.3, 0.3));
            let next = halved_step((l1, delta), step, (lo, hi), &shoot)?;
            let Some((nl, nd, s)) = next else {
                break;
            };
            broyden_update(&mut j, (nl - l1, nd - delta), &r, &s.residual);
            l1 = nl;
            delta = nd;
            r = s.residual;
            shots.push(s);
        }
        Ok(shots)
    }
}

/// How much of a shape [`Ctx::shoot_part`] simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    /// The whole bore, `None` when it is not rising after its last steer.
    Whole,
    /// The whole bore, as it is when it is not rising after its last steer.
    Open,
    /// Up to the end of the last level-off steer.
    Descent,
}

/// The length of the final drill from `pose` (after the last steer), or `None` when a
/// seabed exit's bore is not rising there (it would never come out). A seabed exit's drill
/// runs along the axis up to the mudline of `bore` (the flat seabed, or a site's gridded
/// mudline, which may lie above or below the entry's: [`ValidMudline::distance_up`]) and
/// [`SEABED_OVERSHOOT_M`] past it: the bore cuts it where it comes out, on the judge's dense
/// run as on a shot. On a grid the drill is followed only as far as the exit's tolerance
/// circle reaches: a bore that comes up beyond it misses the exit wherever it surfaces, and
/// ends underground there. A pit's runs to the point of the line nearest the pit.
///
/// [`ValidMudline::distance_up`]: crate::site::grid::ValidMudline::distance_up
pub(super) fn final_drill_m(w: &WreckSpec, bore: &ValidBoreSpec, pose: &BitPose) -> Option<f64> {
    let t = pose.axis();
    match w.exit_kind {
        ExitKind::Seabed => {
            if t.z >= -1e-9 {
                return None;
            }
            let reach = (w.exit_m.xy() - pose.position_m.xy()).norm() + w.exit_tolerance_m;
            let max_m = reach / t.xy().norm().max(1e-9);
            let up = bore.mudline().distance_up(&pose.position_m, &t, max_m)?;
            Some(up + SEABED_OVERSHOOT_M)
        }
        ExitKind::Pit => Some((w.exit_m - pose.position_m).dot(&t).max(0.0)),
    }
}

/// The shooting's residual of a simulated bore: for a seabed exit the surfacing point's (or,
/// if it never surfaced, the end's) north and east miss; for a pit the end's miss along the
/// high side and to the right of the final axis.
pub(super) fn exit_residual(w: &WreckSpec, run: &BoreRun) -> [f64; 2] {
    let target = w.exit_m;
    let end = run.surfaced.map_or(run.end.position_m, |s| s.position_m);
    match w.exit_kind {
        ExitKind::Seabed => [end.x - target.x, end.y - target.y],
        ExitKind::Pit => {
            let t = run.end.axis();
            let h = high_side(&t);
            let r = t.cross(&h);
            let e = end - target;
            [e.dot(&h), e.dot(&r)]
        }
    }
}

/// Lexicographic rank of an infeasible attempt (lower is better): class, then measure.
fn infeasible_score(w: &WreckSpec, a: &Assessment, kmax: f64) -> (u8, f64) {
    let bend_ok = a.curvature_rad_m <= kmax * (1.0 + 1e-9);
    let exit_ok = a.exit_error_m <= w.exit_tolerance_m && a.exit_point_m.is_some();
    match (exit_ok, bend_ok) {
        (true, true) => (0, -a.clearance_min_m.unwrap_or(-1e12).max(-1e12)),
        (false, true) => (1, a.exit_error_m),
        (_, false) => (2, a.curvature_rad_m),
    }
}

/// What the search has found so far.
#[derive(Default)]
struct Found {
    /// Candidate schedules simulated.
    candidates: usize,
    /// The best infeasible attempt: its score ([`infeasible_score`]) and schedule.
    best_any: Option<((u8, f64), Vec<BoreStage>)>,
    /// The feasible schedule chosen, judged on its dense run.
    chosen: Option<BoreReport>,
    /// The stage count at which the candidate budget was spent.
    gave_up_at: Option<usize>,
    /// Shapes simulated as they are when nothing came out ([`Found::attempt_open`]).
    open_attempts: usize,
    /// Whether the best attempt is the straight drill ([`Found::attempt_straight`]).
    straight: bool,
}

impl Found {
    /// Tries `shapes` (sorted by stage count) in turn, each count's shapes in parallel, until
    /// one count gives a feasible schedule, the wreck is `proven` infeasible and something
    /// was simulated, or the candidate `budget` is spent before the last count.
    fn try_in_turn(
        &mut self,
        ctx: &Ctx,
        judge: &WreckSpec,
        judge_bore: &ValidBoreSpec,
        shapes: &[Shape],
        budget: Option<usize>,
        proven: bool,
    ) -> Result<(), StageError> {
        let w = &ctx.fast;
        let start = &ctx.start;
        let mut i = 0;
        while i < shapes.len() {
            let count = shapes[i].stage_count();
            let end = shapes[i..]
                .iter()
                .position(|t| t.stage_count() != count)
                .map_or(shapes.len(), |k| i + k);
            // in parallel, collected in order: the result does not depend on the thread count
            let results: Vec<Result<Vec<Shot>, StageError>> =
                shapes[i..end].par_iter().map(|s| ctx.solve(s)).collect();
            let mut feasible: Vec<Shot> = Vec::new();
            for r in results {
                for shot in r? {
                    self.candidates += 1;
                    let a = assess_after(w, &shot.schedule, &shot.run, &ctx.drilled);
                    if a.feasible() {
                        feasible.push(shot);
                    } else {
                        self.offer(infeasible_score(w, &a, ctx.kmax), &shot.schedule);
                    }
                }
            }
            // fewest stages, then the shortest bore; each kept schedule is judged on its
            // dense run
            feasible.sort_by(|a, b| {
                a.schedule
                    .len()
                    .cmp(&b.schedule.len())
                    .then(a.run.end.md_m.total_cmp(&b.run.end.md_m))
            });
            for shot in feasible {
                let dense = judge_bore.run_derived(start, &shot.schedule, Detail::Stations)?;
                let report =
                    BoreReport::assess_after(judge, as_drilled(&dense), dense, &ctx.drilled);
                if report.feasible {
                    self.chosen = Some(report);
                    break;
                }
                let a = assess_after(judge, &report.schedule, &report.run, &ctx.drilled);
                self.offer(infeasible_score(judge, &a, ctx.kmax), &shot.schedule);
            }
            if self.chosen.is_some() || (proven && self.candidates > 0) {
                break;
            }
            if budget.is_some_and(|b| self.candidates >= b) && end < shapes.len() {
                self.gave_up_at = Some(count);
                break;
            }
            i = end;
        }
        Ok(())
    }

    /// Keeps `schedule` as the best infeasible attempt if its `score` is the best so far.
    fn offer(&mut self, score: (u8, f64), schedule: &[BoreStage]) {
        if self.best_any.as_ref().is_none_or(|(b, _)| score < *b) {
            self.best_any = Some((score, schedule.to_vec()));
        }
    }
}

/// The search (see the module doc of [`super`]): `judge` is the wreck with the stage budget
/// of this plan, `judge_bore` its bore, validated, and `drilled` the steers drilled before
/// `start` (MD order; empty from the entry); with a `budget`, it gives up after the stage
/// count at which that many candidates have been simulated without a feasible one.
pub(super) fn run(
    judge: &WreckSpec,
    judge_bore: &ValidBoreSpec,
    start: &BitPose,
    drilled: &[SteerSpan],
    budget: Option<usize>,
) -> Result<Plan, StageError> {
    let ctx = Ctx::new(judge, judge_bore, start, drilled);
    let w = &ctx.fast;
    let max_depth = w.search_max_depth_m();
    let capacity = ctx.table.capacity(max_depth)?;
    let bounds = bounds_under(
        judge,
        judge_bore.mudline(),
        &start.position_m,
        &start.axis(),
        capacity,
    )?;

    // A wreck the geometric bound rules out (a proof, see [`super::bound`]) gets attempts
    // only until one is simulated, for the best attempt's figures.
    let proven = bounds.binding.is_proof();
    let limits = Limits {
        judge,
        clear_m: ctx.clear_m,
        steers_estimate: bounds.steers_estimate,
        proven,
    };
    // the drop-tangent-build shapes, by stage count
    let shapes = limits.tangent_shapes();
    let mut found = Found::default();
    found.try_in_turn(&ctx, judge, judge_bore, &shapes, budget, proven)?;
    // The level-hold-build shapes, by stage count, when none of those is feasible (and the
    // wreck is not proven infeasible): they cost more shots each, and the common wreck
    // needs none of them.
    if found.chosen.is_none() && !proven && found.gave_up_at.is_none() {
        let hold = limits.hold_shapes(judge.hull.deepest_m() + judge.clearance_m);
        match hold.first() {
            Some(first) if budget.is_some_and(|b| found.candidates >= b) => {
                found.gave_up_at = Some(first.stage_count());
            }
            _ => found.try_in_turn(&ctx, judge, judge_bore, &hold, budget, proven)?,
        }
    }
    found.attempt_open(&ctx, &shapes)?;
    found.attempt_straight(judge, start, &shapes);
    let report = match found.chosen.take() {
        Some(mut r) => {
            r.reason = format!(
                "{}; {} stages against a lower bound of {} and {} steer stages against {} (bounds)",
                r.reason,
                r.schedule.len(),
                bounds.stages_lower_bound,
                steers(&r.schedule),
                bounds.steers_lower_bound
            );
            r
        }
        None => found.infeasible_report(judge, judge_bore, &ctx, &shapes, &bounds, budget)?,
    };
    Ok(Plan {
        report,
        candidates: found.candidates,
        bounds,
    })
}

impl Found {
    /// Nothing simulated came out: every shot of every shape ended underground, not rising
    /// (or no shape fits the budget). Simulates the first shapes as they are, for a best
    /// attempt to report.
    fn attempt_open(&mut self, ctx: &Ctx, shapes: &[Shape]) -> Result<(), StageError> {
        if self.best_any.is_some() || self.chosen.is_some() {
            return Ok(());
        }
        let w = &ctx.fast;
        for shape in shapes.iter().take(OPEN_ATTEMPTS) {
            let lo = shape.shortest_solved_m();
            if let Some(shot) = ctx.shoot_part(shape, lo, 0.0, 0.0, Part::Open)? {
                self.open_attempts += 1;
                let a = assess_after(w, &shot.schedule, &shot.run, &ctx.drilled);
                self.offer(infeasible_score(w, &a, ctx.kmax), &shot.schedule);
            }
        }
        self.candidates += self.open_attempts;
        Ok(())
    }

    /// No shape fits the stage budget: the straight bore along the start's axis to the
    /// exit's north, one stage, is still an attempt to simulate and report.
    fn attempt_straight(&mut self, judge: &WreckSpec, start: &BitPose, shapes: &[Shape]) {
        self.straight = self.best_any.is_none() && self.chosen.is_none() && shapes.is_empty();
        if self.straight {
            let t = start.axis();
            let ahead = (judge.exit_m.x - start.position_m.x).max(0.0) / t.x.max(0.1);
            let schedule = vec![BoreStage::Drill {
                length_m: quantise_length_up_m(ahead.max(0.001)),
            }];
            self.best_any = Some(((u8::MAX, 0.0), schedule));
            self.candidates += 1;
        }
    }

    /// The report of an infeasible search: its best attempt judged on its dense run, and why.
    fn infeasible_report(
        &mut self,
        judge: &WreckSpec,
        judge_bore: &ValidBoreSpec,
        ctx: &Ctx,
        shapes: &[Shape],
        bounds: &Bounds,
        budget: Option<usize>,
    ) -> Result<BoreReport, StageError> {
        let schedule = self.best_any.take().map(|(_, s)| s).unwrap_or_default();
        let dense = judge_bore.run_derived(&ctx.start, &schedule, Detail::Stations)?;
        let mut r = BoreReport::assess_after(judge, as_drilled(&dense), dense, &ctx.drilled);
        r.feasible = false;
        let attempt = assess_after(judge, &r.schedule, &r.run, &ctx.drilled);
        let fewest = shapes.iter().map(Shape::stage_count).min();
        let best = if self.straight {
            // no shape fits the stage budget
            format!(
                "no shape of the search fits max_stages {} (its shapes need at least {} steer \
                 stage(s) (estimate) between drills, at least {} stages); best attempt, one \
                 straight drill along the axis: {}",
                judge.max_stages,
                bounds.steers_estimate.max(1),
                2 * bounds.steers_estimate.max(1) + 1,
                attempt.violations.join("; ")
            )
        } else if self.open_attempts > 0 {
            format!(
                "no shot of any shape came back up to the exit (every one ended underground, \
                 not rising, within {} stages); best attempt of the first {} shapes, drilled \
                 as they are ({} stages and up): {}",
                judge.max_stages,
                self.open_attempts,
                fewest.unwrap_or(0),
                attempt.violations.join("; ")
            )
        } else if attempt.violations.is_empty() {
            "the best attempt meets every constraint but the search's".to_owned()
        } else {
            format!("best attempt: {}", attempt.violations.join("; "))
        };
        let given_up = match (budget, self.gave_up_at) {
            (Some(b), Some(n)) => format!("; given up: the budget of {b} spent at {n} stages"),
            _ => String::new(),
        };
        r.reason = format!(
            "infeasible within {} stages: {}; {} (best of {} candidate schedules{})",
            judge.max_stages,
            bounds.text(judge),
            best,
            self.candidates,
            given_up
        );
        Ok(r)
    }
}

/// The wreck as the search simulates it: the solver's tolerances loosened to [`SEARCH_RTOL`].
pub(super) fn search_spec(
    judge: &WreckSpec,
    judge_bore: &ValidBoreSpec,
) -> (WreckSpec, ValidBoreSpec) {
    let fast_bore = judge_bore.loosened(SEARCH_RTOL, SEARCH_RTOL * 1e-2);
    let fast = WreckSpec {
        bore: fast_bore.spec().clone(),
        ..judge.clone()
    };
    (fast, fast_bore)
}

/// The capacity table of the dynamics exactly as [`super::plan`] builds it for `w` (its
/// search tolerances and depth), so that a caller computes the same certificate.
pub fn capacity_of(w: &WreckSpec) -> Result<Vec<CapacityRow>, StageError> {
    let bore = ValidBoreSpec::new(w.bore.clone())?;
    let (fast, fast_bore) = search_spec(w, &bore);
    ResponseTable::new(&fast, &fast_bore).capacity(fast.search_max_depth_m())
}

/// Number of steer stages of a schedule.
pub fn steers(schedule: &[BoreStage]) -> usize {
    schedule
        .iter()
        .filter(|s| matches!(s, BoreStage::Steer { .. }))
        .count()
}
