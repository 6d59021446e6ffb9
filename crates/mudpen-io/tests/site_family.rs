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
use mudpen_io::site::plan::{plan_wire, SitePlan};
use mudpen_io::site::Wire;
use nalgebra::Vector3;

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
    let tris: Vec<_> = (0..mesh.triangles().len()).map(|i| mesh.triangle(i)).collect();
    // pruned at 1 mm above the judge's clearance: a brute minimum above that is reported as
    // a disagreement (infinite)
    let c = brute_clearance(&points, &tris, w.hole_radius_m, plan.judge.clearance_m + 1e-3);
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
        .flat_map(|seed| generate_family(seed, &options()).unwrap().wires)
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
        assert!(f.replay.feasible, "{}", f.replay.judge.violations.join("; "));
        // the witness's clearance exceeds the required by at least the slack
        let c = f.wire.toml.constraints.clearance_m;
        assert!(f.replay.judge.clearance_m >= c + f.slack_m - 1e-3);
        assert!(rejudge(&f.wire, &f.replay).is_empty());
    }
}

#[test]
fn the_planner_solves_the_family_and_claims_nothing_the_rejudge_rejects() {
    let sites = std::env::var("FAMILY_SITES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let verbose = std::env::var("FAMILY_VERBOSE").is_ok();
    let wires = family(sites);
    assert!(wires.len() >= 40 || sites < 20, "{} wires", wires.len());
    let (mut solved, mut retried, mut time) = (0, 0, 0.0);
    let mut failures = Vec::new();
    let mut rejudge_s = 0.0;
    for f in &wires {
        let p = plan_wire(&f.wire).unwrap();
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
        if p.feasible {
            solved += 1;
            let t = Instant::now();
            let why = rejudge(&f.wire, &p);
            rejudge_s += t.elapsed().as_secs_f64();
            assert!(why.is_empty(), "{}: {}", f.wire.path.display(), why.join("; "));
        } else {
            failures.push(f.wire.path.display().to_string());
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
