//! Planning a job: every wire in the drilling order, each keeping clear of the bores planned
//! before it ([`plan_wire_among`]), then every pair of bores measured.
//!
//! **Order and speed.** A wire's plan depends on the earlier bores only when one of them comes
//! within the separation of its vertical plane under the hull (they then deepen its profile,
//! `site::plan`'s module doc). So every wire is first planned alone, in parallel; then, in the
//! drilling order, a wire that an earlier bore does come near is planned again with the
//! earlier bores, and every wire is judged with them. The result is the sequential plan's, bit
//! for bit, whatever the thread count: a wire planned alone and one planned among bores that
//! never reach its profile get the same profile, hence the same search.

use std::time::Instant;

use anyhow::{Context, Result};
use mudpen_core::mwd::separation::{separation, separation_factor, SIGMA_SCALE};
use mudpen_core::mwd::uncertainty::{along_bore, StationCovariance};
use mudpen_core::mwd::SurveyTool;
use mudpen_core::site::separation::closest_approach;
use rayon::prelude::*;

use super::schema::{Job, JobWire};
use crate::site::plan::{
    judge_3d_among, plan_wire_among, wire_frame, Obstacle, Obstacles, SitePlan,
};

/// A wire of a planned job.
#[derive(Debug, Clone)]
pub struct PlannedWire {
    /// Its index in the job's wires (`[[wires]]` order).
    pub index: usize,
    /// Its place in the drilling order (0 first).
    pub drilled: usize,
    /// The plan, judged among the bores before it.
    pub plan: SitePlan,
    /// Whether it was planned again among the earlier bores (one of them came near its
    /// plane).
    pub replanned: bool,
    /// The position covariance at every station of the plan, as the job's survey tool
    /// would survey it ([`along_bore`]).
    pub covariance: Vec<StationCovariance>,
    /// The least separation factor to the hull: at each station, the distance from the
    /// centreline to the mesh over the 2σ position radius along it (`None`: no position
    /// error, an infinite factor).
    pub hull_factor: Option<f64>,
}

/// Where two bores of a job come closest.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSeparation {
    /// The first wire's index (`[[wires]]` order).
    pub a: usize,
    /// The second's.
    pub b: usize,
    /// Centre-to-centre distance, m.
    pub distance_m: f64,
    /// The point on the first bore, site frame, m.
    pub at_a_m: [f64; 3],
    /// Its MD, m.
    pub md_a_m: f64,
    /// The point on the second, m.
    pub at_b_m: [f64; 3],
    /// Its MD, m.
    pub md_b_m: f64,
    /// The least separation factor of the pair (`None`: no position error, an infinite
    /// factor), and the MDs along each where it occurs.
    pub separation_factor: Option<(f64, f64, f64)>,
}

/// A planned job.
#[derive(Debug, Clone)]
pub struct JobPlan {
    /// The wires, in `[[wires]]` order.
    pub wires: Vec<PlannedWire>,
    /// Every pair's closest approach (a < b).
    pub pairs: Vec<PairSeparation>,
    /// Every wire feasible, no pair closer than the separation, and no separation factor
    /// below the least required.
    pub feasible: bool,
    /// Wall time of the whole planning, s.
    pub planning_time_s: f64,
}

impl JobPlan {
    /// The pair of wires `i` and `j` (either order).
    pub fn pair(&self, i: usize, j: usize) -> Option<&PairSeparation> {
        let (a, b) = (i.min(j), i.max(j));
        self.pairs.iter().find(|p| p.a == a && p.b == b)
    }

    /// The least separation of the job, if it has two wires.
    pub fn least_separation(&self) -> Option<&PairSeparation> {
        self.pairs
            .iter()
            .min_by(|x, y| x.distance_m.total_cmp(&y.distance_m))
    }
}

/// The earlier bores as obstacles.
fn obstacles(job: &Job, done: &[(usize, SitePlan)]) -> Obstacles {
    Obstacles {
        bores: done
            .iter()
            .map(|(i, p)| Obstacle::bore(job.wires[*i].name.clone(), p.stations.clone()))
            .collect(),
        separation_m: job.separation_m,
    }
}

/// Whether any earlier bore comes within the separation of `w`'s vertical plane (the wire
/// frame's |y| < S) anywhere: only then can it change `w`'s profile.
fn comes_near(w: &JobWire, obs: &Obstacles) -> bool {
    let frame = wire_frame(&w.wire);
    obs.bores.iter().any(|b| {
        b.stations.windows(2).any(|s| {
            let (p, q) = (
                frame.to_wire(&s[0].position_m),
                frame.to_wire(&s[1].position_m),
            );
            // the segment's sideways range meets (−S, S)
            p.y.min(q.y) < obs.separation_m && p.y.max(q.y) > -obs.separation_m
        })
    })
}

/// Plans every wire of `job` (see the module doc). Pure: no I/O. An infeasible wire is a value.
pub fn plan_job(job: &Job) -> Result<JobPlan> {
    let t0 = Instant::now();
    let alone: Vec<SitePlan> = job
        .wires
        .par_iter()
        .map(|w| plan_wire_among(&w.wire, &Obstacles::default()))
        .collect::<Result<_>>()?;
    let mut done: Vec<(usize, SitePlan)> = Vec::with_capacity(job.wires.len());
    let mut replanned = vec![false; job.wires.len()];
    for &i in &job.order {
        let w = &job.wires[i];
        let obs = obstacles(job, &done);
        let plan = if comes_near(w, &obs) {
            replanned[i] = true;
            plan_wire_among(&w.wire, &obs)?
        } else {
            let mut p = alone[i].clone();
            p.judge = judge_3d_among(&w.wire, &p.stations, &obs);
            p.feasible = p.report.feasible && p.judge.violations.is_empty();
            if p.judge
                .separations
                .iter()
                .any(|s| s.distance_m < obs.separation_m)
            {
                // planned among the bores, a too-close attempt would have been retried
                replanned[i] = true;
                plan_wire_among(&w.wire, &obs)?
            } else {
                p
            }
        };
        done.push((i, plan));
    }
    let drilled: Vec<usize> = {
        let mut d = vec![0; job.wires.len()];
        for (k, &i) in job.order.iter().enumerate() {
            d[i] = k;
        }
        d
    };
    done.sort_by_key(|(i, _)| *i);
    let tool = SurveyTool::default();
    let wires: Vec<PlannedWire> = done
        .into_iter()
        .map(|(i, plan)| {
            let covariance =
                along_bore(&plan.stations, &tool, &job.error_model).with_context(|| {
                    format!("the position covariance of wire \"{}\"", job.wires[i].name)
                })?;
            let hull_factor = hull_factor(&job.wires[i], &covariance);
            Ok(PlannedWire {
                index: i,
                drilled: drilled[i],
                plan,
                replanned: replanned[i],
                covariance,
                hull_factor,
            })
        })
        .collect::<Result<_>>()?;
    let pairs = pair_separations(&wires);
    let factor_ok = |p: &PairSeparation| match (job.min_separation_factor, p.separation_factor) {
        (Some(min), Some((f, _, _))) => f >= min,
        _ => true,
    };
    let feasible = wires.iter().all(|w| w.plan.feasible)
        && pairs
            .iter()
            .all(|p| p.distance_m >= job.separation_m && factor_ok(p));
    Ok(JobPlan {
        wires,
        pairs,
        feasible,
        planning_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// Every pair's closest approach.
fn pair_separations(wires: &[PlannedWire]) -> Vec<PairSeparation> {
    let mut out = Vec::new();
    for (j, b) in wires.iter().enumerate() {
        for (i, a) in wires[..j].iter().enumerate() {
            if let Some(x) = closest_approach(&a.plan.stations, &b.plan.stations) {
                out.push(PairSeparation {
                    a: i,
                    b: j,
                    distance_m: x.distance_m,
                    at_a_m: x.point_a_m.into(),
                    md_a_m: x.md_a_m,
                    at_b_m: x.point_b_m.into(),
                    md_b_m: x.md_b_m,
                    separation_factor: finite_factor(&a.covariance, &b.covariance),
                });
            }
        }
    }
    out
}

/// The least separation factor of two bores with their covariances, with the MDs where it
/// occurs; `None` when it is infinite (no position error).
fn finite_factor(a: &[StationCovariance], b: &[StationCovariance]) -> Option<(f64, f64, f64)> {
    let s = separation(a, b)?;
    let f = s.least_factor;
    f.separation_factor
        .is_finite()
        .then_some((f.separation_factor, f.a.md_m, f.b.md_m))
}

/// The least separation factor of a bore to the hull mesh (see [`PlannedWire::hull_factor`]).
fn hull_factor(w: &JobWire, covariance: &[StationCovariance]) -> Option<f64> {
    covariance
        .iter()
        .filter_map(|c| {
            let near = w.wire.site.hull.clearance(&[c.position_m], 0.0)?;
            let d = near.mesh_m - c.position_m;
            let n = d.try_normalize(1e-12)?;
            let radius = SIGMA_SCALE * c.sd_along_m(&n);
            let f = separation_factor(d.norm(), radius, 0.0);
            f.is_finite().then_some(f)
        })
        .reduce(f64::min)
}
