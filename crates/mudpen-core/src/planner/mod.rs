//! The threading planner: a stage-by-stage control programme that passes under a hull.
//!
//! Given a wreck ([`WreckSpec`]), the planner searches stage schedules and returns the best
//! one. A feasible schedule keeps the required clearance under the hull everywhere, stays in
//! the soil between the entry and the exit, keeps the bend measure
//! ([`crate::bore::stage_bend_curvature`]) within the minimum bend radius, and comes out at the
//! exit: by default where the bore first returns to the seabed after the hull
//! ([`ExitKind::Seabed`], within the tolerance horizontally), or at a declared exit pit
//! ([`ExitKind::Pit`], within the tolerance in 3D). Among feasible schedules it takes the
//! fewest stages, then the shortest bore.
//!
//! # The search ([`search`])
//!
//! A schedule has the shape *drops, a tangent, builds, a final drill*:
//!
//! ```text
//! [steer(180° − δ, F_i), drill d] × (n_drop − 1), steer(180° − δ, F), drill L1,
//! [steer(δ, F_j), drill d] × (n_build − 1), steer(δ, F), drill L2
//! ```
//!
//! - **Per-stage propulsion.** Each steer picks its own propulsion F in
//!   [`propulsion_min_n`, `propulsion_max_n`] (a 10 N grid): the one whose deflection is the
//!   largest that fits its share of the bend budget (κ_max · window / m, for at most m steers
//!   per window, with the drill d between steers just longer than window / m). The choice uses
//!   a **response table** of simulated deflections against propulsion and depth, per toolface
//!   (up or down), filled lazily from the stage dynamics and interpolated; the stage is then
//!   simulated, and F corrected if the deflection overshoots its share. So shallow steers push
//!   gently and deep ones hard.
//! - **3D.** Every steer is rolled by the same toolface offset δ from the vertical plane (drops
//!   at 180° − δ, builds at δ; δ > 0 turns right), so the bore reaches a target off the entry's
//!   vertical plane.
//! - **Gentle steers.** Drops aim at a share (1, 0.6 or 0.3) of their budget, and, one to a
//!   window, builds too (1, 0.6 or 0.35): a bore that must stay in a thin band, under the hull
//!   and above a stiff layer where the bit hardly steers, levels off with gentle builds.
//! - **Shooting.** For each shape (n_drop, n_build, m, the shares, the spacing d) the
//!   tangent L1 and the offset δ are solved together (a Broyden iteration on the simulated
//!   bore) so that the bore comes out at the target: for a seabed exit, L2 runs to the seabed
//!   and the residual is the surfacing point's horizontal miss; for a pit, the final line passes
//!   through the pit and L2 runs to the point nearest it.
//! - Shapes are tried in order of stage count, each count's shapes in parallel (collected in
//!   order, so the result does not depend on the thread count). Counts below the certificate's
//!   estimate of the fewest steer stages are skipped.
//! - **Level-hold-build shapes.** When no shape above is feasible (and the geometry does not
//!   rule the wreck out), the search tries, again by stage count, shapes that descend, level
//!   off, hold a level tangent under the hull, and build again:
//!
//!   ```text
//!   [steer(180° − δ, F_i), drill d] × n_drop, drill L1 (with the last drop's drill),
//!   [steer(δ, F_k), drill d] × (n_level − 1), steer(δ, F), drill H,
//!   [steer(δ, F_j), drill d] × (n_build − 1), steer(δ, F), drill L2
//!   ```
//!
//!   Each level-off steer aims at its share of the dip left (the dip over the level-off
//!   steers still to come, divided by cos δ), within its bend budget, so the bore holds level
//!   after the last one; in a stiff layer, where a steer bends less, more level-off steers
//!   take the dip out. The descent L1 is solved first (at δ = 0, by Illinois regula falsi inside a
//!   bracket on the simulated bore, to a centimetre) for the bit to level off 0.1, 0.3 or 0.6 m below the deepest point of the
//!   clearance envelope (the hull's deepest bottom plus the clearance); then the hold H and
//!   δ are solved for the exit by the shooting above, H in the place of L1. They take 1-3
//!   level-off steers and 1-6 builds (full or 0.6 share, one or two to a window, at the
//!   shortest spacing). A hold shape simulates more shots than a tangent shape and the
//!   common wreck needs none, so they come only after every tangent shape has failed: a wreck
//!   that a tangent shape solves gets the same plan with or without them.
//! - **One judge.** Every shot is a full simulation (stage ends, [`crate::bore::Detail::StageEnds`]). It is
//!   measured by [`assess`], the function that also judges a replay. The bend measure and the
//!   exit depend only on stage ends, which are bit for bit those of the dense run; the
//!   clearance is re-measured on the dense run of every feasible candidate before it is kept.
//!   A schedule the planner returns as feasible is therefore feasible when replayed.
//!
//! # The programme's precision
//!
//! Every candidate is built from quantised stages ([`BoreStage::quantised`]: lengths to 1 mm,
//! propulsion to 1 N, toolface to 0.1°), in the search and in the repair alike: drill
//! spacings and lead drills are rounded *up* (a shortened spacing would put one steer more in
//! a bend window), the shooting's tangent and final drill to the nearest millimetre, the
//! toolface offset to the nearest 0.1°. So the judge measures exactly what is printed, and no
//! rounding after the judgement can turn a feasible plan infeasible (quantising only the final
//! choice could; quantising every shot costs nothing, the residual's resolution of a
//! millimetre being far below the exit tolerance). A seabed exit's last drill is commanded to
//! the next millimetre past its cut ([`seabed_drill_command_m`]), which is cut at the same
//! point, so a replay of the printed programme is the plan, to the bit.
//!
//! # Re-plans after drilled steers ([`ValidWreckSpec::plan_from`])
//!
//! On the job the rest is re-planned from the bit's pose, often right after a steer. The
//! bend limit is a property of the whole bore: a steer scheduled at the start shares its bend
//! window with the steers drilled just before it, and their deflections add up. The re-plan
//! is therefore given the drilled steers ([`crate::bore::SteerSpan`]: MD span and
//! deflection) and judged by [`assess_after`], whose bend measure
//! ([`crate::bore::bend_curvature_after`]) counts every window that ends at one of its steers.
//! When a drilled steer ends within a bend window of the start, the search
//! - caps each steer's deflection at what its window has left, the kmax × window less the
//!   steers before it (drilled or planned) whose end lies within a window of its start (the
//!   shapes keep their own spacing rule; only the cap is added);
//! - also tries every shape behind a **lead drill** that clears the window (the first steer
//!   starts more than a window after the last drilled steer's end: a stage more, a full
//!   budget); a shape without drops gets no extra stage but a tangent at least that long.
//!
//! From the entry, or with the drilled steers out of reach, none of this applies and the
//! search is the one above, to the bit.
//!
//! # Repair before search ([`repair`])
//!
//! On the job the rest of a schedule is re-checked from every new estimate of the bit's pose
//! ([`judge_remainder`], the judge above on the whole bore). A remainder that fails is first
//! **repaired** ([`ValidWreckSpec::repair_from`]): its stages are kept and the tangent, a
//! toolface offset of the remaining steers and the final drill are re-solved for the exit by
//! the same shooting, warm-started at the remainder's own values. A repair costs a handful of
//! shots instead of the search's hundreds; the full search runs only when the judge refuses
//! the repair.
//!
//! # The certificate ([`bound`])
//!
//! Every plan carries [`Bounds`]: the geometric bound (proven for every schedule the judge
//! accepts: the tightest bend radius any bore needs to go from the entry under the clearance
//! envelope to the exit, allowing for the steers' translation along the plate and the stage
//! budget), the capacity of the dynamics (the largest deflection one steer can give at each
//! depth, at the propulsion limits), and an estimate of the fewest steer stages. An infeasible
//! plan says which of them binds (only the geometry's is a proof); when none does, its
//! numbers are only the best attempt's.
//!
//! Hand-written: the problem is specific to this bit (no crate plans steering stages of a
//! mud-penetrator); the 2×2 Broyden iteration is a few lines, smaller than an argmin set-up.

pub mod bound;
pub mod repair;
pub mod search;
mod shooting;
#[cfg(test)]
pub(crate) mod tests;

pub use bound::Bounds;
pub use repair::{judge_remainder, remainder_feasible, Repair, SoFar};

use nalgebra::Vector3;

use crate::bore::{
    bend_curvature_after, BitPose, BoreRun, BoreSpec, BoreStage, BoreStation, StageRecord,
    SteerSpan, Surfacing, ValidBoreSpec,
};
use crate::error::{ParamError, StageError};

/// The hull's bottom across the crossing: bottom TVD below the seabed against north.
#[derive(Debug, Clone, PartialEq)]
pub struct HullProfile {
    /// (north_m, bottom_tvd_m) points, north strictly increasing. Outside the first and last
    /// north there is no hull.
    pub points: Vec<(f64, f64)>,
}

impl HullProfile {
    /// A box hull of beam `beam_m` centred at `north_centre_m`, bottom at `keel_tvd_m`, with
    /// bilge radius `bilge_m` (the bottom rises by the radius at the sides), as a polyline.
    pub fn boxed(north_centre_m: f64, beam_m: f64, keel_tvd_m: f64, bilge_m: f64) -> Self {
        let half = 0.5 * beam_m;
        let r = bilge_m.clamp(0.0, half);
        let mut pts = Vec::new();
        let n = 12;
        // port bilge: from the side (north − half, keel − r) down to the flat bottom
        for k in 0..=n {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
            pts.push((
                north_centre_m - half + r - r * a.cos(),
                keel_tvd_m - r + r * a.sin(),
            ));
        }
        for k in 0..=n {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
            pts.push((
                north_centre_m + half - r + r * a.sin(),
                keel_tvd_m - r + r * a.cos(),
            ));
        }
        pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
        Self { points: pts }
    }

    /// A box hull as [`HullProfile::boxed`], listed (heeled) by `list_rad` about its keel
    /// centre: positive lowers the north side. Points whose north would not increase after the
    /// rotation (the steep top of a bilge) are dropped, so the profile stays a function of north.
    pub fn boxed_listed(
        north_centre_m: f64,
        beam_m: f64,
        keel_tvd_m: f64,
        bilge_m: f64,
        list_rad: f64,
    ) -> Self {
        let b = Self::boxed(north_centre_m, beam_m, keel_tvd_m, bilge_m);
        let (s, c) = list_rad.sin_cos();
        let mut points: Vec<(f64, f64)> = Vec::with_capacity(b.points.len());
        for (n, z) in b.points {
            let (dn, dz) = (n - north_centre_m, z - keel_tvd_m);
            let p = (
                north_centre_m + dn * c - dz * s,
                keel_tvd_m + dn * s + dz * c,
            );
            if points.last().is_none_or(|q| p.0 > q.0 + 1e-9) {
                points.push(p);
            }
        }
        Self { points }
    }

    /// The deepest bottom TVD of the hull, m.
    pub fn deepest_m(&self) -> f64 {
        self.points
            .iter()
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Checks ordering and finiteness.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        if self.points.len() < 2 {
            return Err(ParamError::new(
                prefix,
                self.points.len() as f64,
                "at least two hull points",
            ));
        }
        let mut last = f64::NEG_INFINITY;
        for (i, (n, z)) in self.points.iter().enumerate() {
            if !(n.is_finite() && *n > last) {
                return Err(ParamError::new(
                    format!("{prefix}[{i}].north_m"),
                    *n,
                    "finite, strictly increasing north",
                ));
            }
            if !z.is_finite() {
                return Err(ParamError::new(
                    format!("{prefix}[{i}].bottom_tvd_m"),
                    *z,
                    "a finite depth",
                ));
            }
            last = *n;
        }
        Ok(())
    }

    /// The bottom TVD at `north`, or `None` outside the hull.
    pub fn bottom_at(&self, north: f64) -> Option<f64> {
        let pts = &self.points;
        let (first, last) = (pts.first()?, pts.last()?);
        if north < first.0 || north > last.0 {
            return None;
        }
        let i = pts
            .partition_point(|p| p.0 <= north)
            .clamp(1, pts.len() - 1);
        let (a, b) = (pts[i - 1], pts[i]);
        let w = (north - a.0) / (b.0 - a.0);
        Some(a.1 + w * (b.1 - a.1))
    }

    /// North extent of the hull.
    pub fn extent(&self) -> (f64, f64) {
        (self.points[0].0, self.points[self.points.len() - 1].0)
    }
}

/// Where the bore must come out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExitKind {
    /// The default: the bore ends where it first returns to the seabed (TVD 0) after passing
    /// the hull; that point is the exit, and the exit miss is its horizontal distance from the
    /// target. The last drill is cut there.
    #[default]
    Seabed,
    /// A declared exit pit below the seabed: the bore must end at the target within the
    /// tolerance in 3D, and stay in the soil all the way.
    Pit,
}

/// A threading job: the bore, the hull and the constraints.
#[derive(Debug, Clone, PartialEq)]
pub struct WreckSpec {
    /// The bit, seabed, entry and solver.
    pub bore: BoreSpec,
    /// The hull's bottom.
    pub hull: HullProfile,
    /// Exit target (north, east, TVD), m.
    pub exit_m: Vector3<f64>,
    /// Exit tolerance: the largest miss distance, m (horizontal for a seabed exit, 3D for a pit).
    pub exit_tolerance_m: f64,
    /// How the exit is judged.
    pub exit_kind: ExitKind,
    /// Required clearance under the hull, m.
    pub clearance_m: f64,
    /// Minimum bend radius of the wire or pipe, m.
    pub min_bend_radius_m: f64,
    /// Length over which the bend radius is measured, m (the wire spans it).
    pub bend_window_m: f64,
    /// Largest number of stages.
    pub max_stages: usize,
    /// Smallest propulsion, N.
    pub propulsion_min_n: f64,
    /// Largest propulsion, N: > 0 and in [`crate::params::PROPULSION_N`] (at most 1 MN).
    pub propulsion_max_n: f64,
    /// Search settings.
    pub search: SearchOptions,
}

/// Search settings of the planner (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    /// Propulsion levels of the response table, evenly from `propulsion_min_n` to
    /// `propulsion_max_n`. Default 6: the deflection is smooth in the propulsion, and a steer's
    /// chosen propulsion is corrected on its simulated deflection anyway.
    pub propulsion_levels: usize,
    /// Drill spacings tried between steers: the shortest that keeps at most m steers in a bend
    /// window, times `spacing_growth^k`, k = 0..levels. Default 3.
    pub spacing_levels: usize,
    /// Ratio between successive spacings. Default 1.5.
    pub spacing_growth: f64,
    /// Largest number of drop stages. Default 3.
    pub max_drops: usize,
    /// Sampling step for the clearance check along straight segments, m. Default 0.1 m.
    pub clearance_step_m: f64,
    /// Deepest TVD the search explores, m. Default `None`: 2 × (deepest hull bottom +
    /// clearance) + 2 m, and at least 2 m below the entry and the exit. Deeper candidates are
    /// pointless and, with depth-scaled soil laws, expensive to simulate.
    pub max_depth_m: Option<f64>,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            propulsion_levels: 6,
            spacing_levels: 3,
            spacing_growth: 1.5,
            max_drops: 3,
            clearance_step_m: 0.1,
            max_depth_m: None,
        }
    }
}

/// Margins a re-plan on the job keeps inside the true constraints: the seabed the planner
/// sees is uncertain and the drilled steers are known only through the survey, so a
/// remainder planned to the very edge of a constraint breaks it about half the time.
///
/// A re-plan is planned and judged on the wreck [`Self::apply`] tightens: the exit within
/// `exit_tolerance_share` of the exit tolerance, and every bend window within
/// `bend_curvature_share` of the limit's curvature (1 / minimum bend radius). When nothing
/// meets the tightened wreck, the true constraints decide (see
/// [`crate::ensemble::job_loop`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanMargins {
    /// Share of the exit tolerance a re-plan aims within, in [[`Self::MIN_SHARE`], 1].
    pub exit_tolerance_share: f64,
    /// Share of the bend limit's curvature a re-plan's bend windows stay within, in
    /// [[`Self::MIN_SHARE`], 1].
    pub bend_curvature_share: f64,
}

impl PlanMargins {
    /// No margins: the re-plans meet the true constraints only.
    pub const NONE: Self = Self {
        exit_tolerance_share: 1.0,
        bend_curvature_share: 1.0,
    };

    /// The smallest share allowed: a twentieth of the tolerance or of the curvature already
    /// asks a re-plan for far more than the survey can tell, and the tightened wreck stays
    /// valid (a finite bend radius, a positive tolerance) for every valid wreck.
    pub const MIN_SHARE: f64 = 0.05;

    /// Checks that both shares lie in [[`Self::MIN_SHARE`], 1]; names use `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for (key, v) in [
            ("exit_tolerance_share", self.exit_tolerance_share),
            ("bend_curvature_share", self.bend_curvature_share),
        ] {
            if let Err(expected) = Self::check_share(v) {
                return Err(ParamError::new(format!("{prefix}.{key}"), v, expected));
            }
        }
        Ok(())
    }

    /// `Ok` for a share in [[`Self::MIN_SHARE`], 1], else the accepted range in words.
    pub fn check_share(v: f64) -> Result<(), &'static str> {
        if (Self::MIN_SHARE..=1.0).contains(&v) {
            Ok(())
        } else {
            Err("a share in [0.05, 1]")
        }
    }

    /// Whether these are [`Self::NONE`].
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// `w` with its exit tolerance and bend limit tightened by the margins.
    pub fn apply(&self, w: &WreckSpec) -> WreckSpec {
        WreckSpec {
            exit_tolerance_m: w.exit_tolerance_m * self.exit_tolerance_share,
            min_bend_radius_m: w.min_bend_radius_m / self.bend_curvature_share,
            ..w.clone()
        }
    }
}

impl Default for PlanMargins {
    /// The exit within 60 % of its tolerance, the bend windows within 90 % of the limit.
    fn default() -> Self {
        Self {
            exit_tolerance_share: 0.6,
            bend_curvature_share: 0.9,
        }
    }
}

impl WreckSpec {
    /// The deepest TVD the search explores, m (see [`SearchOptions::max_depth_m`]).
    pub fn search_max_depth_m(&self) -> f64 {
        self.search.max_depth_m.unwrap_or_else(|| {
            let keel = self
                .hull
                .points
                .iter()
                .map(|p| p.1)
                .fold(f64::NEG_INFINITY, f64::max);
            (2.0 * (keel + self.clearance_m) + 2.0)
                .max(self.bore.entry_m.z + 2.0)
                .max(self.exit_m.z + 2.0)
        })
    }

    /// Validates every input: the bore ([`BoreSpec::validate`]), then the rest
    /// ([`Self::validate_job`]).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.bore.validate()?;
        self.validate_job()
    }

    /// Validates everything but the bore: the hull, the exit, the constraints and the search
    /// settings.
    pub fn validate_job(&self) -> Result<(), ParamError> {
        self.hull.validate("hull.profile")?;
        for (i, v) in self.exit_m.iter().enumerate() {
            if !v.is_finite() {
                return Err(ParamError::new(
                    format!("exit.position[{i}]"),
                    *v,
                    "a finite coordinate",
                ));
            }
        }
        let pos: [(&str, f64); 4] = [
            ("exit.tolerance_m", self.exit_tolerance_m),
            ("constraints.min_bend_radius_m", self.min_bend_radius_m),
            ("constraints.bend_window_m", self.bend_window_m),
            ("constraints.propulsion_max_n", self.propulsion_max_n),
        ];
        for (k, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(k, v, "a finite value > 0"));
            }
        }
        crate::params::PROPULSION_N.check(
            "constraints.propulsion_max_n",
            self.propulsion_max_n,
            "N",
        )?;
        if !(self.clearance_m.is_finite() && self.clearance_m >= 0.0) {
            return Err(ParamError::new(
                "constraints.clearance_m",
                self.clearance_m,
                "a finite clearance >= 0 m",
            ));
        }
        if !(self.propulsion_min_n.is_finite()
            && self.propulsion_min_n > 0.0
            && self.propulsion_min_n <= self.propulsion_max_n)
        {
            return Err(ParamError::new(
                "constraints.propulsion_min_n",
                self.propulsion_min_n,
                "a propulsion in (0, propulsion_max_n]",
            ));
        }
        if self.max_stages == 0 {
            return Err(ParamError::new(
                "constraints.max_stages",
                0.0,
                "at least one stage",
            ));
        }
        if self.search.propulsion_levels == 0 {
            return Err(ParamError::new(
                "search.propulsion_levels",
                0.0,
                "at least one level",
            ));
        }
        Ok(())
    }
}

/// A simulated bore measured against a wreck's constraints ([`BoreReport::assess`]): the
/// measures of a [`Plan`], and of any replayed schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct BoreReport {
    /// Whether every constraint holds: stage count, propulsion limits, clearance, staying in
    /// the soil, bend radius and exit.
    pub feasible: bool,
    /// Why, in words, with margins.
    pub reason: String,
    /// The schedule, as drilled: a drill cut at the seabed has its cut length, and stages after
    /// the surfacing one are dropped. Replaying it gives the same run.
    pub schedule: Vec<BoreStage>,
    /// The simulated bore with dense stations (empty schedule: entry only).
    pub run: BoreRun,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Smallest clearance under the hull, m (`None` if the bore never passes under it).
    pub clearance_min_m: Option<f64>,
    /// Where the smallest clearance is, (north, east, TVD) m.
    pub clearance_min_at_m: Option<Vector3<f64>>,
    /// The exit miss, m: the exit point's horizontal distance from the target (seabed exit),
    /// the bore end's 3D distance from the target when a seabed exit is never reached, or the
    /// bore end's 3D distance from the pit.
    pub exit_error_m: f64,
    /// The exit point: where the bore returned to the seabed after the hull (seabed exit), or
    /// the bore's end (pit); `None` for a seabed exit the bore never reached.
    pub exit_point_m: Option<Vector3<f64>>,
    /// Where the bore reached the seabed, if it did (the exit of a seabed exit; a violation
    /// before the hull or with a pit).
    pub surfaced: Option<Surfacing>,
    /// The bend measure as a dogleg severity, °/30 m.
    pub max_dls_deg_30m: f64,
    /// The bend radius the bore needs (the inverse of the bend measure
    /// [`crate::bore::stage_bend_curvature`]), m; infinite for a straight bore.
    pub tightest_radius_m: f64,
    /// The constraint with the smallest relative margin, and that margin, dimensionless (see
    /// [`Assessment::binding_margin_rel`]).
    pub binding_margin_rel: (String, f64),
}

impl BoreReport {
    /// Measures `run` (the dense run of `schedule`) against `w` with [`assess`].
    pub fn assess(w: &WreckSpec, schedule: Vec<BoreStage>, run: BoreRun) -> Self {
        Self::assess_after(w, schedule, run, &[])
    }

    /// Measures `run` (the dense run of `schedule`, a remainder drilled after the steers
    /// `drilled`) against `w` with [`assess_after`]: its bend measured across the junction.
    pub fn assess_after(
        w: &WreckSpec,
        schedule: Vec<BoreStage>,
        run: BoreRun,
        drilled: &[SteerSpan],
    ) -> Self {
        let a = assess_after(w, &schedule, &run, drilled);
        Self::from_assessment(w, &a, schedule, run)
    }

    /// The report of an [`Assessment`] `a` of `run` (the dense run of `schedule`).
    pub fn from_assessment(
        w: &WreckSpec,
        a: &Assessment,
        schedule: Vec<BoreStage>,
        run: BoreRun,
    ) -> Self {
        let feasible = a.feasible();
        let reason = if feasible {
            a.feasible_text(w, schedule.len())
        } else {
            format!("infeasible: {}", a.violations.join("; "))
        };
        Self {
            feasible,
            reason,
            bore_length_m: run.end.md_m,
            clearance_min_m: a.clearance_min_m,
            clearance_min_at_m: a.clearance_min_at_m,
            exit_error_m: a.exit_error_m,
            exit_point_m: a.exit_point_m,
            surfaced: run.surfaced,
            max_dls_deg_30m: a.max_dls_deg_30m,
            tightest_radius_m: a.tightest_radius_m,
            binding_margin_rel: a.binding_margin_rel(w),
            schedule,
            run,
        }
    }
}

/// The planner's answer: the chosen schedule's dense run, measured, the search's size and the
/// certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The best schedule found, feasible or not, measured on its dense run. When it is
    /// infeasible the reason says what binds.
    pub report: BoreReport,
    /// Candidate schedules simulated (shots of the search).
    pub candidates: usize,
    /// The bounds that hold for every schedule, and how far the plan is from them.
    pub bounds: Bounds,
}

/// Clearance of a bore under a hull: the smallest (TVD − bottom) over the stations and over
/// points every `step_m` along the straight segments between them, where the hull exists.
pub fn clearance_min(stations: &[BoreStation], hull: &HullProfile, step_m: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut visit = |p: &Vector3<f64>| {
        if let Some(b) = hull.bottom_at(p.x) {
            let c = p.z - b;
            best = Some(best.map_or(c, |x: f64| x.min(c)));
        }
    };
    if let Some(first) = stations.first() {
        visit(&first.position_m);
    }
    for w in stations.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let len = (b - a).norm();
        let n = (len / step_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            visit(&(a + (b - a) * (k as f64 / n as f64)));
        }
    }
    // hull vertices between path points (a keel point can poke between samples)
    for (north, bottom) in &hull.points {
        for w in stations.windows(2) {
            let (a, b) = (w[0].position_m, w[1].position_m);
            if (a.x - north) * (b.x - north) <= 0.0 && (b.x - a.x).abs() > 1e-12 {
                let s = (north - a.x) / (b.x - a.x);
                let z = a.z + s * (b.z - a.z);
                let c = z - bottom;
                best = Some(best.map_or(c, |x: f64| x.min(c)));
            }
        }
    }
    best
}

/// Where the smallest clearance of `stations` under `hull` is: (clearance, the point), with the
/// samples of [`clearance_min`].
pub fn clearance_min_at(
    stations: &[BoreStation],
    hull: &HullProfile,
    step_m: f64,
) -> Option<(f64, Vector3<f64>)> {
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let mut visit = |p: Vector3<f64>, bottom: Option<f64>| {
        if let Some(b) = bottom {
            let c = p.z - b;
            if best.is_none_or(|(x, _)| c < x) {
                best = Some((c, p));
            }
        }
    };
    if let Some(first) = stations.first() {
        visit(first.position_m, hull.bottom_at(first.position_m.x));
    }
    for w in stations.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let len = (b - a).norm();
        let n = (len / step_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            let p = a + (b - a) * (k as f64 / n as f64);
            visit(p, hull.bottom_at(p.x));
        }
    }
    for (north, bottom) in &hull.points {
        for w in stations.windows(2) {
            let (a, b) = (w[0].position_m, w[1].position_m);
            if (a.x - north) * (b.x - north) <= 0.0 && (b.x - a.x).abs() > 1e-12 {
                let s = (north - a.x) / (b.x - a.x);
                visit(a + (b - a) * s, Some(*bottom));
            }
        }
    }
    best
}

/// A bore measured against a wreck's constraints: what `plan` reports for its choice and
/// what a replayed schedule is judged by.
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// Smallest clearance under the hull, m (`None` if the bore never passes under it).
    pub clearance_min_m: Option<f64>,
    /// Where it is.
    pub clearance_min_at_m: Option<Vector3<f64>>,
    /// The exit miss, m (see [`BoreReport::exit_error_m`]).
    pub exit_error_m: f64,
    /// The exit point (see [`BoreReport::exit_point_m`]).
    pub exit_point_m: Option<Vector3<f64>>,
    /// The bend measure ([`crate::bore::stage_bend_curvature`] over the bend window), rad/m.
    pub curvature_rad_m: f64,
    /// The same as a dogleg severity, °/30 m.
    pub max_dls_deg_30m: f64,
    /// The bend radius the bore needs (1 / curvature), m; infinite for a straight bore.
    pub tightest_radius_m: f64,
    /// Every violated constraint, in words with its margin; empty when feasible.
    pub violations: Vec<String>,
}

impl Assessment {
    /// Whether every constraint holds.
    pub fn feasible(&self) -> bool {
        self.violations.is_empty()
    }

    /// The margins of the three measured constraints, each relative to its limit
    /// (clearance: (c − required) / max(required, 0.1 m); bend: 1 − κ R_min; exit:
    /// 1 − miss / tolerance), and the smallest of them: the constraint that binds, with its
    /// relative margin (dimensionless; negative: violated).
    pub fn binding_margin_rel(&self, w: &WreckSpec) -> (String, f64) {
        let c = self
            .clearance_min_m
            .map_or(-1.0, |c| (c - w.clearance_m) / w.clearance_m.max(0.1));
        let b = 1.0 - self.curvature_rad_m * w.min_bend_radius_m;
        let e = 1.0 - self.exit_error_m / w.exit_tolerance_m;
        let mut m = [("clearance", c), ("bend radius", b), ("exit", e)];
        m.sort_by(|x, y| x.1.total_cmp(&y.1));
        (m[0].0.to_owned(), m[0].1)
    }

    /// The feasible-case summary with margins.
    pub fn feasible_text(&self, w: &WreckSpec, stages: usize) -> String {
        let c = self.clearance_min_m.unwrap_or(f64::NAN);
        format!(
            "feasible: {stages} stages, clearance {c:.3} m >= {:.3} m (margin {:.3} m), bend radius {} >= {:.1} m, exit miss {:.3} m <= {:.3} m (margin {:.3} m)",
            w.clearance_m,
            c - w.clearance_m,
            if self.tightest_radius_m.is_finite() {
                format!("{:.1} m", self.tightest_radius_m)
            } else {
                "infinite (straight)".to_string()
            },
            w.min_bend_radius_m,
            self.exit_error_m,
            w.exit_tolerance_m,
            w.exit_tolerance_m - self.exit_error_m
        )
    }
}

/// Measures a simulated bore against `w`: stage count, propulsion limits, clearance
/// ([`clearance_min`] at the search's step), staying in the soil, the bend measure
/// ([`crate::bore::stage_bend_curvature`] over the bend window) and the exit ([`ExitKind`]). `run` may be a
/// dense run or a stage-end run: only the clearance differs between them.
pub fn assess(w: &WreckSpec, schedule: &[BoreStage], run: &BoreRun) -> Assessment {
    assess_after(w, schedule, run, &[])
}

/// [`assess`] of a bore that continues past the steers `drilled` (the steers already drilled
/// when the job was re-planned, MD order; `run` starts where they left off): the bend measure
/// is [`bend_curvature_after`], every run of steers within a bend window that ends at a steer
/// of `run`, so a remainder's first steers share their window with the drilled steers just
/// before them. Everything else is measured on `run` alone. With `drilled` empty it is
/// [`assess`].
pub fn assess_after(
    w: &WreckSpec,
    schedule: &[BoreStage],
    run: &BoreRun,
    drilled: &[SteerSpan],
) -> Assessment {
    let at = clearance_min_at(&run.stations, &w.hull, w.search.clearance_step_m);
    let clearance = at.map(|(c, _)| c);
    let curvature = bend_curvature_after(drilled, &run.stages, w.bend_window_m);
    let mut why = Vec::new();
    let (exit_point, exit_error) = exit_of(w, run, &mut why);
    let tightest = if curvature > 0.0 {
        1.0 / curvature
    } else {
        f64::INFINITY
    };
    schedule_violations(w, schedule, &mut why);
    if exit_error > w.exit_tolerance_m {
        why.push(format!(
            "exit miss {:.3} m > tolerance {:.3} m (by {:.3} m)",
            exit_error,
            w.exit_tolerance_m,
            exit_error - w.exit_tolerance_m
        ));
    }
    match clearance {
        Some(c) if c < w.clearance_m => why.push(format!(
            "clearance {:.3} m < required {:.3} m (short by {:.3} m)",
            c,
            w.clearance_m,
            w.clearance_m - c
        )),
        None => why.push("the bore never passes under the hull".to_owned()),
        _ => {}
    }
    if curvature > (1.0 / w.min_bend_radius_m) * (1.0 + 1e-9) {
        why.push(format!(
            "needs a bend radius of {:.2} m < minimum {:.1} m (short by {:.2} m)",
            tightest,
            w.min_bend_radius_m,
            w.min_bend_radius_m - tightest
        ));
    }
    Assessment {
        clearance_min_m: clearance,
        clearance_min_at_m: at.map(|(_, p)| p),
        exit_error_m: exit_error,
        exit_point_m: exit_point,
        curvature_rad_m: curvature,
        max_dls_deg_30m: curvature.to_degrees() * 30.0,
        tightest_radius_m: tightest,
        violations: why,
    }
}

/// Where the bore of `run` comes out for `w`'s exit kind, and its exit miss, m; pushes to
/// `why` what keeps it from coming out as the exit needs (surfaced before the hull ends,
/// ended underground, surfaced on the way to a pit).
fn exit_of(w: &WreckSpec, run: &BoreRun, why: &mut Vec<String>) -> (Option<Vector3<f64>>, f64) {
    let horizontal =
        |p: &Vector3<f64>| ((p.x - w.exit_m.x).powi(2) + (p.y - w.exit_m.y).powi(2)).sqrt();
    let end = run.end.position_m;
    let hull_end = w.hull.extent().1;
    match w.exit_kind {
        ExitKind::Seabed => match run.surfaced {
            Some(s) if s.position_m.x > hull_end => (Some(s.position_m), horizontal(&s.position_m)),
            Some(s) => {
                why.push(format!(
                    "surfaced at north {:.3} m, before passing the hull (which ends at north {:.3} m)",
                    s.position_m.x, hull_end
                ));
                (None, horizontal(&s.position_m))
            }
            None => {
                why.push(format!(
                    "the bore ends underground at TVD {:.3} m: a seabed exit needs it to return to the seabed",
                    end.z
                ));
                // it never came out: the miss is the whole distance left to the target
                (None, (end - w.exit_m).norm())
            }
        },
        ExitKind::Pit => {
            if let Some(s) = run.surfaced {
                why.push(format!(
                    "surfaced at north {:.3} m: a bore to an exit pit stays in the soil",
                    s.position_m.x
                ));
            }
            (Some(end), (end - w.exit_m).norm())
        }
    }
}

/// Pushes to `why` the schedule's own violations: more stages than `max_stages`, a steer's
/// propulsion outside the limits.
fn schedule_violations(w: &WreckSpec, schedule: &[BoreStage], why: &mut Vec<String>) {
    if schedule.len() > w.max_stages {
        why.push(format!(
            "{} stages > max_stages {} (by {})",
            schedule.len(),
            w.max_stages,
            schedule.len() - w.max_stages
        ));
    }
    for (i, s) in schedule.iter().enumerate() {
        if let BoreStage::Steer { propulsion_n, .. } = *s {
            if propulsion_n < w.propulsion_min_n || propulsion_n > w.propulsion_max_n {
                why.push(format!(
                    "stage {}: propulsion {propulsion_n} N outside [{}, {}] N",
                    i + 1,
                    w.propulsion_min_n,
                    w.propulsion_max_n
                ));
            }
        }
    }
}

/// A [`WreckSpec`] whose every input passed [`WreckSpec::validate`], with its bore validated
/// once as a [`ValidBoreSpec`].
///
/// The only way to get one is [`ValidWreckSpec::new`] (or `TryFrom<WreckSpec>`). Its plans
/// ([`ValidWreckSpec::plan`], [`ValidWreckSpec::plan_from`]) and replays
/// ([`ValidWreckSpec::replay`]) check nothing again. It reads as a [`WreckSpec`] (`Deref`).
#[derive(Clone, PartialEq)]
pub struct ValidWreckSpec {
    spec: WreckSpec,
    bore: ValidBoreSpec,
}

impl ValidWreckSpec {
    /// Validates `spec` ([`WreckSpec::validate`]: the bore, then the rest).
    pub fn new(spec: WreckSpec) -> Result<Self, ParamError> {
        let bore = ValidBoreSpec::new(spec.bore.clone())?;
        spec.validate_job()?;
        Ok(Self { spec, bore })
    }

    /// The job under a surveyed `mudline` instead of the flat seabed at TVD 0
    /// ([`ValidBoreSpec::with_mudline`]): its bore's steers take their soil depth below the
    /// mudline and the bore surfaces through it, so a seabed exit is where the path comes up
    /// through it. The hull profile and the exit target are in the mudline's frame (z the depth
    /// below its datum). Errors when the entry lies above the mudline.
    pub fn with_mudline(
        mut self,
        mudline: crate::site::grid::ValidMudline,
    ) -> Result<Self, ParamError> {
        self.bore = self.bore.with_mudline(mudline)?;
        Ok(self)
    }

    /// The job's bore with its layers' horizons ([`ValidBoreSpec::with_horizons`]).
    pub fn with_horizons(
        mut self,
        horizons: crate::site::horizon::LayerHorizons,
    ) -> Result<Self, ParamError> {
        self.bore = self.bore.with_horizons(horizons)?;
        Ok(self)
    }

    /// The validated job.
    pub fn spec(&self) -> &WreckSpec {
        &self.spec
    }

    /// The validated bore.
    pub fn bore(&self) -> &ValidBoreSpec {
        &self.bore
    }

    /// The job with its constraints tightened by `margins` ([`PlanMargins::apply`]; valid
    /// margins, [`PlanMargins::validate`], keep it valid).
    pub fn tightened(&self, margins: &PlanMargins) -> Self {
        Self {
            spec: margins.apply(&self.spec),
            bore: self.bore.clone(),
        }
    }

    /// The job, for changing and validating again.
    pub fn into_inner(self) -> WreckSpec {
        self.spec
    }

    /// Plans a schedule from the entry (see the module doc).
    pub fn plan(&self) -> Result<Plan, StageError> {
        self.plan_from(&self.bore.entry_pose(), self.spec.max_stages, &[])
    }

    /// Plans the rest of the job from `start` (a position fix), with at most `max_stages`
    /// stages, after the steers `drilled` (the steers already drilled, MD order, on the MD of
    /// `start`; empty from the entry). The returned run starts at `start`; MD continues from
    /// `start.md_m`. The plan is judged by [`assess_after`]: its first steers leave the bend
    /// budget to the drilled steers within a bend window before `start` (see the module doc
    /// of [`search`]).
    pub fn plan_from(
        &self,
        start: &BitPose,
        max_stages: usize,
        drilled: &[SteerSpan],
    ) -> Result<Plan, StageError> {
        self.plan_from_within(start, max_stages, drilled, None)
    }

    /// [`Self::plan_from`], giving up once `budget` candidate schedules have been simulated
    /// without a feasible one (`None`: no limit). The search still finishes the stage count
    /// it is at, so the answer does not depend on the thread count; a plan given up on is
    /// infeasible, with the best attempt so far.
    pub fn plan_from_within(
        &self,
        start: &BitPose,
        max_stages: usize,
        drilled: &[SteerSpan],
        budget: Option<usize>,
    ) -> Result<Plan, StageError> {
        let judge = WreckSpec {
            max_stages,
            ..self.spec.clone()
        };
        search::run(&judge, &self.bore, start, drilled, budget)
    }

    /// Simulates `schedule` with dense stations and assesses it ([`BoreReport::assess`]).
    pub fn replay(&self, schedule: &[BoreStage]) -> Result<BoreReport, StageError> {
        let run = self.bore.run(schedule, crate::bore::Detail::Stations)?;
        Ok(BoreReport::assess(&self.spec, schedule.to_vec(), run))
    }
}

/// Prints as the [`WreckSpec`] it holds: the validated bore is derived from it, and a
/// fingerprint taken of the inputs' `Debug` text stays that of the inputs.
impl std::fmt::Debug for ValidWreckSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.spec.fmt(f)
    }
}

impl std::ops::Deref for ValidWreckSpec {
    type Target = WreckSpec;
    fn deref(&self) -> &WreckSpec {
        &self.spec
    }
}

impl TryFrom<WreckSpec> for ValidWreckSpec {
    type Error = ParamError;
    fn try_from(spec: WreckSpec) -> Result<Self, ParamError> {
        Self::new(spec)
    }
}

/// Plans a schedule for `w` from its entry (see the module doc). Validates `w` first: a
/// caller that plans more than once validates it once instead, as a [`ValidWreckSpec`].
pub fn plan(w: &WreckSpec) -> Result<Plan, StageError> {
    ValidWreckSpec::new(w.clone())?.plan()
}

/// Plans the rest of a job from `start` (a position fix), with at most `max_stages` stages,
/// after the steers `drilled` ([`ValidWreckSpec::plan_from`]). The returned run starts at
/// `start`; MD continues from `start.md_m`. Validates `w` first (see [`plan`]).
pub fn plan_from(
    w: &WreckSpec,
    start: &BitPose,
    max_stages: usize,
    drilled: &[SteerSpan],
) -> Result<Plan, StageError> {
    ValidWreckSpec::new(w.clone())?.plan_from(start, max_stages, drilled)
}

/// The schedule as drilled by `run`, as a programme to command: the stages after the
/// surfacing one dropped, and a drill cut at the seabed commanded to the next millimetre past
/// its cut ([`seabed_drill_command_m`]). Replaying it gives `run` again, to the bit: a drill
/// that would lift G out is cut where it reaches the seabed, whatever its length beyond.
pub fn as_drilled(run: &BoreRun) -> Vec<BoreStage> {
    run.stages.iter().map(commanded).collect()
}

/// The stage to command for the record `r`: its stage, except that a drill cut at the seabed
/// (its length off the millimetre grid) is commanded to [`seabed_drill_command_m`], which is
/// cut at the same point.
pub fn commanded(r: &StageRecord) -> BoreStage {
    match r.stage {
        BoreStage::Drill { length_m }
            if r.surfaced && crate::programme::quantise_length_m(length_m) != length_m =>
        {
            BoreStage::Drill {
                length_m: seabed_drill_command_m(length_m),
            }
        }
        s => s,
    }
}

/// The commanded length of a drill that was cut at the seabed after `cut_m`: the next
/// millimetre at least a micrometre (and a millionth) past the cut, so that the command still
/// lifts G out by more than [`crate::bore::SURFACE_TOL_M`] for any bore that climbs faster
/// than a thousandth, and is therefore cut at the same point.
pub fn seabed_drill_command_m(cut_m: f64) -> f64 {
    crate::programme::quantise_length_up_m(cut_m * (1.0 + 1e-6) + 1e-6)
}
