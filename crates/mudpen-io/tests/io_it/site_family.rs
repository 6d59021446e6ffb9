//! The seeded family of site wires (`mudpen_io::site::family`): every witness replays
//! feasible, the planner (`plan_wire`, defaults) solves at least 95 % of the wires, and no
//! plan it calls feasible is rejected by an independent re-judge: the 3D clearance recomputed
//! by brute force over the triangles (an exact segment-triangle distance written here), and
//! the mudline bilinear from the grid's values here, sampled along every segment.
//!
//! `FAMILY_SITES` sets the number of sites (two wires each; default 20, so 40 wires);
//! `FAMILY_VERBOSE=1` prints one line per wire.

use std::time::Instant;

use mudpen_core::bore::BoreStation;
use mudpen_core::site::generate::SiteOptions;
use mudpen_io::site::family::{generate_family, FamilyOptions, FamilyWire};
use mudpen_io::site::plan::{plan_attempt, plan_wire, SitePlan, ATTEMPTS};
use mudpen_io::site::Wire;
use nalgebra::Vector3;
use rayon::prelude::*;

fn closest_on_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
    a + ab * t
}

/// The closest point of triangle `t` to `p`: its projection when inside, else the nearest of
/// its edges.
fn closest_on_triangle(p: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> Vector3<f64> {
    let [a, b, c] = *t;
    let n = (b - a).cross(&(c - a));
    let q = p - n * ((p - a).dot(&n) / n.norm_squared());
    let edges = [(a, b), (b, c), (c, a)];
    if edges
        .iter()
        .all(|(u, v)| (v - u).cross(&(q - u)).dot(&n) >= 0.0)
    {
        return q;
    }
    edges
        .iter()
        .map(|(u, v)| closest_on_segment(p, u, v))
        .min_by(|x, y| (x - p).norm().total_cmp(&(y - p).norm()))
        .unwrap()
}

/// The distance between segments p0-p1 and q0-q1, by golden-section search of the distance
/// from a point of p0-p1 to q0-q1 (a convex function of the point's parameter).
fn segment_segment(p0: &Vector3<f64>, p1: &Vector3<f64>, q: (&Vector3<f64>, &Vector3<f64>)) -> f64 {
    let f = |s: f64| {
        let x = p0 + (p1 - p0) * s;
        (closest_on_segment(&x, q.0, q.1) - x).norm()
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    let g = 0.618_033_988_75;
    for _ in 0..60 {
        let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(m1) < f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    f(0.5 * (lo + hi)).min(f(0.0)).min(f(1.0))
}

/// The exact distance from segment a-b to triangle t: 0 if it pierces it, else the least of
/// its ends to the triangle and of the segment to the triangle's edges.
fn segment_triangle(a: &Vector3<f64>, b: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> f64 {
    let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
    let (da, db) = ((a - t[0]).dot(&n), (b - t[0]).dot(&n));
    if da * db <= 0.0 && da != db {
        let x = a + (b - a) * (da / (da - db));
        if (closest_on_triangle(&x, t) - x).norm() < 1e-12 {
            return 0.0;
        }
    }
    let mut d = (closest_on_triangle(a, t) - a)
        .norm()
        .min((closest_on_triangle(b, t) - b).norm());
    for k in 0..3 {
        d = d.min(segment_segment(a, b, (&t[k], &t[(k + 1) % 3])));
    }
    d
}

/// The clearance of the centreline from the triangles less the hole, by brute force, or
/// infinity when it is above `bound` (each triangle skipped when its bounding box is farther
/// than the best so far, at first `bound` plus the hole).
fn brute_clearance(
    points: &[Vector3<f64>],
    tris: &[[Vector3<f64>; 3]],
    hole: f64,
    bound: f64,
) -> f64 {
    let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = tris
        .iter()
        .map(|t| {
            let lo = t[0].inf(&t[1]).inf(&t[2]);
            (lo, t[0].sup(&t[1]).sup(&t[2]))
        })
        .collect();
    let mut best = bound + hole;
    let mut found = false;
    for s in points.windows(2) {
        let (lo, hi) = (s[0].inf(&s[1]), s[0].sup(&s[1]));
        for (t, (blo, bhi)) in tris.iter().zip(&boxes) {
            let gap = (blo - hi).sup(&(lo - bhi)).sup(&Vector3::zeros());
            if gap.norm() >= best {
                continue;
            }
            let d = segment_triangle(&s[0], &s[1], t);
            if d < best {
                (best, found) = (d, true);
            }
        }
    }
    if found {
        best - hole
    } else {
        f64::INFINITY
    }
}

/// The mudline's depth at (north, east), bilinear from the grid's node values.
fn mudline(w: &Wire, n: f64, e: f64) -> f64 {
    let mudpen_core::site::grid::Mudline::Grid(g) = &w.site.mudline else {
        panic!("the family's mudlines are grids");
    };
    let s = g.spec();
    let (u, v) = (
        (n - s.origin_north_m) / s.cell_north_m,
        (e - s.origin_east_m) / s.cell_east_m,
    );
    let (r, c) = (
        (u.floor() as usize).min(s.rows - 2),
        (v.floor() as usize).min(s.cols - 2),
    );
    let (fu, fv) = (u - r as f64, v - c as f64);
    let at = |r: usize, c: usize| s.values[r * s.cols + c];
    (1.0 - fu) * ((1.0 - fv) * at(r, c) + fv * at(r, c + 1))
        + fu * ((1.0 - fv) * at(r + 1, c) + fv * at(r + 1, c + 1))
}

/// What the independent re-judge finds wrong with a plan called feasible.
fn rejudge(w: &Wire, plan: &SitePlan) -> Vec<String> {
    let mut why = Vec::new();
    let st: &[BoreStation] = &plan.stations;
    let points: Vec<Vector3<f64>> = st.iter().map(|s| s.position_m).collect();
    let mesh = w.site.hull.mesh();
    let tris: Vec<_> = (0..mesh.triangles().len())
        .map(|i| mesh.triangle(i))
        .collect();
    // pruned at 1 mm above the judge's clearance: a brute minimum above that is reported as
    // a disagreement (infinite)
    let c = brute_clearance(
        &points,
        &tris,
        w.hole_radius_m,
        plan.judge.clearance_m + 1e-3,
    );
    let required = w.toml.constraints.clearance_m;
    if c < required - 1e-9 {
        why.push(format!("brute clearance {c:.4} < required {required:.4}"));
    }
    if (c - plan.judge.clearance_m).abs() > 1e-3 {
        why.push(format!(
            "brute clearance {c:.4} differs from the judge's {:.4}",
            plan.judge.clearance_m
        ));
    }
    let (Some(exit), Some(exit_md)) = (plan.judge.exit_point_m, plan.judge.exit_md_m) else {
        why.push("no exit".into());
        return why;
    };
    let exit = Vector3::from(exit);
    if (exit.z - mudline(w, exit.x, exit.y)).abs() > 1e-3 {
        why.push(format!("the exit {exit:?} is not on the mudline"));
    }
    let miss = (exit.x - w.exit_m.x).hypot(exit.y - w.exit_m.y);
    if miss > w.toml.exit.tolerance_m + 1e-9 {
        why.push(format!("exit miss {miss:.4} m"));
    }
    // the exit is beyond the hull: no triangle's projection covers it
    let (lo, hi) = mesh.bounding_box();
    if (lo.x..=hi.x).contains(&exit.x) && (lo.y..=hi.y).contains(&exit.y) {
        let covered = tris.iter().any(|t| {
            let d = |a: &Vector3<f64>, b: &Vector3<f64>| {
                (b.x - a.x) * (exit.y - a.y) - (b.y - a.y) * (exit.x - a.x)
            };
            let s = [d(&t[0], &t[1]), d(&t[1], &t[2]), d(&t[2], &t[0])];
            s.iter().all(|&v| v >= 0.0) || s.iter().all(|&v| v <= 0.0)
        });
        if covered {
            why.push(format!("the exit {exit:?} lies under the hull"));
        }
    }
    // in the soil up to the exit: every segment sampled at 20 points
    for s in st.windows(2).take_while(|s| s[0].md_m < exit_md) {
        for k in 0..=20 {
            let f = k as f64 / 20.0;
            let md = s[0].md_m + f * (s[1].md_m - s[0].md_m);
            if md >= exit_md - 1e-6 {
                break;
            }
            let p = s[0].position_m + (s[1].position_m - s[0].position_m) * f;
            let above = mudline(w, p.x, p.y) - p.z;
            if above > 1e-6 {
                why.push(format!("{above:.4} m above the mudline at MD {md:.3} m"));
                return why;
            }
        }
    }
    why
}

/// The family's options here: hulls of 30 sections × 24 points (1 440 triangles), so that the
/// brute-force re-judge stays quick in a debug build.
fn options() -> FamilyOptions {
    FamilyOptions {
        site: SiteOptions {
            sections: 30,
            section_points: 24,
            ..SiteOptions::default()
        },
        ..FamilyOptions::default()
    }
}

fn family(sites: u64) -> Vec<FamilyWire> {
    let t0 = Instant::now();
    let out: Vec<FamilyWire> = (0..sites)
        .into_par_iter()
        .map(|seed| generate_family(seed, &options()).unwrap().wires)
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect();
    eprintln!(
        "family: {} wires generated in {:.1} s",
        out.len(),
        t0.elapsed().as_secs_f64()
    );
    out
}

#[test]
fn family_witnesses_replay_feasible_and_are_seeded() {
    let a = generate_family(3, &FamilyOptions::default()).unwrap();
    let b = generate_family(3, &FamilyOptions::default()).unwrap();
    assert_eq!(a.site.mesh.triangles().len(), 4_800);
    assert_eq!(a.wires.len(), 2);
    for (x, y) in a.wires.iter().zip(&b.wires) {
        assert_eq!(x.witness, y.witness, "seeded");
        assert_eq!(x.wire.exit_m, y.wire.exit_m, "seeded");
    }
    for f in &a.wires {
        assert!(
            f.replay.feasible,
            "{}",
            f.replay.judge.violations.join("; ")
        );
        // the witness's clearance exceeds the required by at least the slack
        let c = f.wire.toml.constraints.clearance_m;
        assert!(f.replay.judge.clearance_m >= c + f.slack_m - 1e-3);
        assert!(rejudge(&f.wire, &f.replay).is_empty());
    }
}

/// A feasible plan's re-judge: its violations and the time it took, s.
type Rejudged = (Vec<String>, f64);

#[test]
fn the_planner_solves_the_family_and_claims_nothing_the_rejudge_rejects() {
    let sites = std::env::var("FAMILY_SITES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let verbose = std::env::var("FAMILY_VERBOSE").is_ok();
    let wires = family(sites);
    assert!(wires.len() >= 40 || sites < 20, "{} wires", wires.len());
    // The wires are planned and re-judged in parallel (each plan is deterministic, and the
    // planner's own parallel search nests in rayon's pool), then tallied in order.
    let results: Vec<(SitePlan, Option<Rejudged>)> = wires
        .par_iter()
        .map(|f| {
            let p = plan_wire(&f.wire).unwrap();
            let rejudged = p.feasible.then(|| {
                let t = Instant::now();
                let why = rejudge(&f.wire, &p);
                (why, t.elapsed().as_secs_f64())
            });
            (p, rejudged)
        })
        .collect();
    let (mut solved, mut retried, mut time) = (0, 0, 0.0);
    let mut failures = Vec::new();
    let mut rejudge_s = 0.0;
    for (f, (p, rejudged)) in wires.iter().zip(&results) {
        time += p.planning_time_s;
        retried += usize::from(p.margins_m.len() > 1);
        if verbose {
            eprintln!(
                "{}: feasible {} ({:.2} s, margins {:?}, {} stages vs witness {}): {}",
                f.wire.path.display(),
                p.feasible,
                p.planning_time_s,
                p.margins_m,
                p.report.schedule.len(),
                f.witness.len(),
                if p.feasible {
                    String::new()
                } else {
                    format!("{} | {}", p.report.reason, p.judge.violations.join("; "))
                }
            );
        }
        match rejudged {
            Some((why, s)) => {
                solved += 1;
                rejudge_s += s;
                assert!(
                    why.is_empty(),
                    "{}: {}",
                    f.wire.path.display(),
                    why.join("; ")
                );
            }
            None => failures.push(f.wire.path.display().to_string()),
        }
    }
    let n = wires.len();
    eprintln!(
        "family: solved {solved}/{n}, {retried} retried with a larger margin, {:.2} s a wire \
         (planning), re-judge {rejudge_s:.1} s in all; unsolved: {failures:?}",
        time / n as f64
    );
    assert!(solved * 100 >= 95 * n, "solved {solved}/{n}: {failures:?}");
}

/// A closed box between `lo` and `hi` in the wire frame of `plan`, in the site frame:
/// (vertices, triangles, outward).
fn wire_box(
    plan: &SitePlan,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    let v: Vec<Vector3<f64>> = (0..8)
        .map(|k| {
            let pick = |bit: usize, a: f64, b: f64| if k & bit == 0 { a } else { b };
            let q = Vector3::new(
                pick(1, lo.x, hi.x),
                pick(2, lo.y, hi.y),
                pick(4, lo.z, hi.z),
            );
            plan.frame.to_site(&q)
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let t = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    (v, t)
}

/// A wire whose plan's first attempt fails the 3D judge, by construction: a family wire with
/// no profile margin (`wire.band_margin_m = 0`, so the band is ±(clearance + hole) about the
/// wire's plane) and its exit target moved 4 or 8 m sideways, so that the bore drifts out of the
/// plane under the hull; then a fin is added to the hull just outside that band (0.03-0.22 m
/// beyond it, inside the next attempt's band of +0.25 m), reaching down to 5 cm above the
/// first plan's bore where the bore passes beside it. The first attempt's profile does not
/// see the fin, so it plans the same bore, which the 3D judge refuses. `plan_wire` must then
/// plan again with the margin doubled (0, 0.25, 0.5, ... m, at most `ATTEMPTS`), report every
/// margin it tried, and return its last attempt.
#[test]
fn a_plan_refused_in_3d_is_planned_again_with_a_doubled_margin() {
    let mut checked = 0;
    for (f, offset) in family(3).iter().flat_map(|f| [4.0, 8.0].map(|o| (f, o))) {
        let mut w = f.wire.clone();
        w.band_margin_m = 0.0;
        let frame = plan_attempt(&w, 0.0).unwrap().frame;
        let mut exit = frame.to_wire(&w.exit_m);
        exit.y += offset;
        let e = frame.to_site(&exit);
        let Ok(z) = w.site.mudline.depth_at(e.x, e.y) else {
            continue;
        };
        w.exit_m = Vector3::new(e.x, e.y, z);
        (w.toml.exit.north_m, w.toml.exit.east_m) = (e.x, e.y);
        let p0 = plan_wire(&w).unwrap();
        if !p0.feasible || p0.margins_m.len() > 1 {
            continue;
        }
        // where the bore passes just outside the first band, inside the second, under the
        // hull (wire frame)
        let b0 = w.toml.constraints.clearance_m + w.hole_radius_m;
        let (y0, y1) = (b0 + 0.03, b0 + 0.22);
        let (h0, h1) = p0.spec.hull.extent();
        let beside: Vec<Vector3<f64>> = p0
            .stations
            .iter()
            .map(|s| p0.frame.to_wire(&s.position_m))
            .filter(|q| q.x > h0 && q.x < h1 && (y0 + 0.01..=y1 - 0.01).contains(&q.y.abs()))
            .collect();
        if beside.is_empty() {
            continue;
        }
        let side = beside[0].y.signum();
        let lo_x = beside.iter().map(|q| q.x).fold(f64::INFINITY, f64::min);
        let hi_x = beside.iter().map(|q| q.x).fold(f64::NEG_INFINITY, f64::max);
        let top = beside.iter().map(|q| q.z).fold(f64::INFINITY, f64::min);
        let deck = p0
            .spec
            .hull
            .points
            .iter()
            .map(|p| p.1)
            .fold(f64::INFINITY, f64::min);
        let (y0, y1) = if side > 0.0 { (y0, y1) } else { (-y1, -y0) };
        let (fv, ft) = wire_box(
            &p0,
            Vector3::new(lo_x - 0.1, y0, deck),
            Vector3::new(hi_x + 0.1, y1, top - 0.05),
        );
        let mesh = w.site.hull.mesh();
        let n = mesh.vertices().len() as u32;
        let mut vertices = mesh.vertices().to_vec();
        vertices.extend(fv);
        let mut triangles = mesh.triangles().to_vec();
        triangles.extend(ft.iter().map(|t| t.map(|i| i + n)));
        let finned = mudpen_core::site::mesh::Mesh::new(vertices, triangles).unwrap();
        w.site.hull = std::sync::Arc::new(mudpen_core::site::clearance::IndexedMesh::new(finned));
        let first = plan_attempt(&w, 0.0).unwrap();
        assert!(
            first.stations == p0.stations,
            "the fin is outside the first band"
        );
        assert!(first.report.feasible, "{}", first.report.reason);
        assert!(
            !first.feasible && first.judge.clearance_m < 0.0,
            "{:?}",
            first.judge
        );
        let p = plan_wire(&w).unwrap();
        let m = &p.margins_m;
        assert!(m.len() >= 2 && m.len() <= ATTEMPTS && m[0] == 0.0, "{m:?}");
        for k in 1..m.len() {
            assert_eq!(m[k], (2.0 * m[k - 1]).max(0.25), "{m:?}");
        }
        let last = plan_attempt(&w, *m.last().unwrap()).unwrap();
        assert!(
            last.stations == p.stations,
            "the last attempt is the answer"
        );
        assert_eq!(last.feasible, p.feasible);
        checked += 1;
    }
    assert!(checked > 0, "no family wire made a retry case");
}
