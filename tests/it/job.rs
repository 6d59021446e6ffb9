//! `mudpen job JOB.toml` through the binary: the six wires of `examples/job-barge`, every
//! separation recomputed independently from the wires' `path.csv` (a golden-section search,
//! not the product's closed-form closest points of two segments), the drilling order, a job
//! whose wires are too close, and rejected inputs (exit code 2, the key named, nothing
//! written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use nalgebra::Vector3;

const BIN: &str = env!("CARGO_BIN_EXE_mudpen");
const EXAMPLE: &str = "examples/job-barge/job.toml";

fn mudpen(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("running mudpen")
}

/// A planned job: its output directory, kept for the whole run.
struct Planned {
    _dir: tempfile::TempDir,
    out: PathBuf,
    json: serde_json::Value,
    code: Option<i32>,
    stdout: String,
}

fn run_job(job: &Path) -> Planned {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("job");
    let o = mudpen(&["job", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let text = std::fs::read(out.join("job.json"))
        .unwrap_or_else(|_| panic!("no job.json: {}", String::from_utf8_lossy(&o.stderr)));
    Planned {
        _dir: dir,
        json: serde_json::from_slice(&text).unwrap(),
        out,
        code: o.status.code(),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
    }
}

fn example() -> &'static Planned {
    static P: OnceLock<Planned> = OnceLock::new();
    P.get_or_init(|| run_job(Path::new(EXAMPLE)))
}

/// `path.csv`'s positions, site frame.
fn path_points(csv_path: &Path) -> Vec<P3> {
    let mut r = csv::Reader::from_path(csv_path).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (n, e, z) = (col("north_m"), col("east_m"), col("tvd_m"));
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let f = |i: usize| rec[i].parse::<f64>().unwrap();
            [f(n), f(e), f(z)]
        })
        .collect()
}

type P3 = [f64; 3];

fn sub(a: &P3, b: &P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: &P3, b: &P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn along(a: &P3, b: &P3, u: f64) -> P3 {
    [
        a[0] + u * (b[0] - a[0]),
        a[1] + u * (b[1] - a[1]),
        a[2] + u * (b[2] - a[2]),
    ]
}

/// The distance from `p` to the segment a-b (plain arrays: this runs unoptimised).
fn point_segment(p: &P3, a: &P3, b: &P3) -> f64 {
    let (ab, ap) = (sub(b, a), sub(p, a));
    let t = (dot(&ap, &ab) / dot(&ab, &ab).max(1e-300)).clamp(0.0, 1.0);
    let d = sub(p, &along(a, b, t));
    dot(&d, &d).sqrt()
}

/// The least distance between two polylines, by a golden-section search along each segment
/// pair that bounding spheres cannot rule out against the least vertex-to-segment distance
/// (not the product's closed-form closest points of two segments).
fn sampled_separation(a: &[P3], b: &[P3]) -> f64 {
    // every vertex of each against every segment of the other: an upper bound within a
    // segment's sag of the least distance
    let vertex_bound = |a: &[P3], b: &[P3]| {
        a.iter()
            .flat_map(|p| b.windows(2).map(move |t| point_segment(p, &t[0], &t[1])))
            .fold(f64::INFINITY, f64::min)
    };
    let upper = vertex_bound(a, b).min(vertex_bound(b, a));
    let sphere = |s: &[P3]| {
        let c = along(&s[0], &s[1], 0.5);
        let d = sub(&s[1], &s[0]);
        (c, 0.5 * dot(&d, &d).sqrt())
    };
    let mut best = upper;
    for sa in a.windows(2) {
        let (ca, ra) = sphere(sa);
        for sb in b.windows(2) {
            let (cb, rb) = sphere(sb);
            let d = sub(&ca, &cb);
            if dot(&d, &d).sqrt() - ra - rb > upper {
                continue;
            }
            // the distance from a point moving along sa to the segment sb is convex in
            // its parameter: a golden-section search finds its least value
            let f = |u: f64| point_segment(&along(&sa[0], &sa[1], u), &sb[0], &sb[1]);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..50 {
                let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
                if f(x1) <= f(x2) {
                    hi = x2;
                } else {
                    lo = x1;
                }
            }
            best = best.min(f(0.5 * (lo + hi))).min(f(0.0)).min(f(1.0));
        }
    }
    best
}

#[test]
fn the_example_job_plans_every_wire_and_writes_each_folder() {
    let p = example();
    assert_eq!(p.code, Some(0), "{}", p.stdout);
    assert_eq!(p.json["feasible"], true, "{}", p.json["reason"]);
    let wires = p.json["wires"].as_array().unwrap();
    assert_eq!(wires.len(), 6);
    for w in wires {
        let name = w["name"].as_str().unwrap();
        assert_eq!(w["feasible"], true, "{name}: {}", w["reason"]);
        let dir = p.out.join("wires").join(name);
        for f in [
            "plan.json",
            "schedule.csv",
            "path.csv",
            "hull.stl",
            "view.html",
        ] {
            assert!(dir.join(f).is_file(), "{name}: no {f}");
        }
        let plan: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("plan.json")).unwrap()).unwrap();
        assert_eq!(plan["clearance_min_m"], w["clearance_min_m"], "{name}");
        assert!(
            w["clearance_min_m"].as_f64().unwrap() >= w["clearance_required_m"].as_f64().unwrap()
        );
    }
    for f in ["plots/plan_view.svg", "view.html", "scene.glb"] {
        assert!(p.out.join(f).is_file(), "no {f}");
    }
    let html = std::fs::read_to_string(p.out.join("view.html")).unwrap();
    for w in wires {
        let name = w["name"].as_str().unwrap();
        assert!(
            html.contains(&format!("{name} bore")),
            "{name} not in the 3D view"
        );
    }
    // the drilling order of the file, from amidships outwards
    let order: Vec<&str> = {
        let mut by: Vec<_> = wires
            .iter()
            .map(|w| (w["drilled"].as_u64().unwrap(), w["name"].as_str().unwrap()))
            .collect();
        by.sort();
        by.into_iter().map(|(_, n)| n).collect()
    };
    assert_eq!(order, ["w3", "w4", "w2", "w5", "w1", "w6"]);
}

#[test]
fn every_separation_recomputed_from_the_paths_agrees_with_job_json_to_a_millimetre() {
    let p = example();
    let wires = p.json["wires"].as_array().unwrap();
    let paths: Vec<Vec<P3>> = wires
        .iter()
        .map(|w| {
            let name = w["name"].as_str().unwrap();
            path_points(&p.out.join("wires").join(name).join("path.csv"))
        })
        .collect();
    let mut least = f64::INFINITY;
    for (i, w) in wires.iter().enumerate() {
        let seps = w["separations"].as_array().unwrap();
        assert_eq!(seps.len(), wires.len() - 1);
        for s in seps {
            let to = s["to"].as_str().unwrap();
            let j = wires.iter().position(|o| o["name"] == to).unwrap();
            let mine = sampled_separation(&paths[i], &paths[j]);
            let theirs = s["distance_m"].as_f64().unwrap();
            assert!(
                (mine - theirs).abs() < 1e-3,
                "{} to {to}: recomputed {mine} m, job.json {theirs} m",
                w["name"]
            );
            let at = Vector3::from_iterator(
                s["at_m"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap()),
            );
            let other = Vector3::from_iterator(
                s["other_at_m"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap()),
            );
            assert!(((at - other).norm() - theirs).abs() < 1e-9);
            least = least.min(theirs);
        }
    }
    let reported = p.json["separation_min_m"].as_f64().unwrap();
    assert_eq!(reported, least);
    assert!(reported >= p.json["separation_required_m"].as_f64().unwrap());
}

/// A copy of the example job with `edit` applied to its text, in a temporary folder, with
/// the site's and the constants' paths made absolute.
fn edited(edit: impl FnOnce(String) -> String) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(EXAMPLE)
        .unwrap()
        .replace(
            "\"../site-barge/",
            &format!("\"{root}/examples/site-barge/"),
        )
        .replace("\"../../data/", &format!("\"{root}/data/"));
    let path = dir.path().join("job.toml");
    std::fs::write(&path, edit(text)).unwrap();
    (dir, path)
}

/// Two wires 1.5 m apart where 3 m is required: the later cannot keep clear of the earlier
/// near their entries, so the job is infeasible and says which wire and why.
#[test]
fn wires_closer_than_the_separation_make_the_job_infeasible_with_the_reason() {
    let (_d, path) = edited(|t| {
        t.replacen("station_m = -12.0", "station_m = -18.5", 1)
            .replacen(
                "order = [\"w3\", \"w4\", \"w2\", \"w5\", \"w1\", \"w6\"]",
                "order = [\"w2\", \"w1\", \"w3\", \"w4\", \"w5\", \"w6\"]",
                1,
            )
    });
    let p = run_job(&path);
    assert_eq!(p.code, Some(1), "{}", p.stdout);
    assert_eq!(p.json["feasible"], false);
    let w1 = &p.json["wires"][0];
    assert_eq!(w1["name"], "w1");
    assert_eq!(w1["feasible"], false);
    assert_eq!(w1["replanned"], true);
    let reason = w1["reason"].as_str().unwrap();
    assert!(
        reason.contains("separation") && reason.contains("\"w2\""),
        "{reason}"
    );
    assert_eq!(w1["binding_constraint"], "separation");
    assert_eq!(p.json["wires"][1]["feasible"], true, "w2 is drilled first");
    assert!(p.json["separation_min_m"].as_f64().unwrap() < 3.0);
}

/// An edit of a job file's text.
type Edit = Box<dyn Fn(String) -> String>;

/// Each edit is refused with exit code 2, the message names the key (and the value), and
/// nothing is written.
#[test]
fn bad_jobs_are_refused_naming_the_key() {
    let cases: Vec<(Edit, Vec<&str>)> = vec![
        (
            Box::new(|t| t.replacen("station_m = -20.0", "statoin_m = -20.0", 1)),
            vec!["statoin_m"],
        ),
        (
            Box::new(|t| t.replacen("station_m = 20.0", "station_m = 31.0", 1)),
            vec!["wires[5].station_m", "31", "outside the hull's length"],
        ),
        (
            Box::new(|t| t.replacen("station_m = 12.0", "station_m = 4.1", 1)),
            vec!["wires[4].station_m", "4.1", "overlap", "w4"],
        ),
        (
            Box::new(|t| t.replacen("side = \"port\"", "side = \"portside\"", 1)),
            vec!["wires[0].side", "portside"],
        ),
        (
            Box::new(|t| t.replacen("name = \"w2\"", "name = \"w1\"", 1)),
            vec!["wires[1].name", "w1"],
        ),
        (
            Box::new(|t| t.replacen("\"w5\", \"w1\"", "\"w5\", \"w9\"", 1)),
            vec!["job.order[4]", "w9"],
        ),
        (
            Box::new(|t| t.replacen(", \"w6\"]", "]", 1)),
            vec!["job.order", "w6"],
        ),
        (
            Box::new(|t| t.replacen("separation_m = 3.0", "separation_m = -1.0", 1)),
            vec!["job.separation_m", "-1"],
        ),
        (
            Box::new(|t| t.replacen("entry = { offset_m = 30.0,", "entry = { offset_m = 0.0,", 1)),
            vec!["wires[0].entry.offset_m", "0"],
        ),
        (
            Box::new(|t| {
                t.replacen(
                    "constraints = { clearance_m = 1.2 }",
                    "constraints = { clearence_m = 1.2 }",
                    1,
                )
            }),
            vec!["clearence_m"],
        ),
    ];
    for (edit, expect) in cases {
        let (dir, path) = edited(edit);
        let out = dir.path().join("out");
        let o = mudpen(&[
            "job",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{expect:?}: {err}");
        for e in &expect {
            assert!(err.contains(e), "expected {e:?} in: {err}");
        }
        assert!(err.contains("job.toml"), "the file is named: {err}");
        assert!(!out.exists(), "{err}");
    }
}

/// A required separation factor above what the example's bores reach makes the job
/// infeasible, naming the factor; a bad survey error key is refused naming it.
#[test]
fn the_separation_factor_is_required_when_asked_and_the_error_model_is_checked() {
    let least = example().json["separation_factor_min"].as_f64().unwrap();
    assert!(
        least > 1.5,
        "the example meets its own requirement: {least}"
    );
    let (_d, path) = edited(|t| {
        t.replacen(
            "min_separation_factor = 1.5",
            &format!("min_separation_factor = {}", least + 0.5),
            1,
        )
    });
    let p = run_job(&path);
    assert_eq!(p.code, Some(1), "{}", p.stdout);
    let reason = p.json["reason"].as_str().unwrap();
    assert!(reason.contains("separation factor"), "{reason}");
    for w in p.json["wires"].as_array().unwrap() {
        assert_eq!(w["feasible"], true, "each wire alone is still planned");
    }
    let (dir, path) = edited(|t| t.replacen("azimuth_systematic_deg", "azimuth_sistematic_deg", 1));
    let out = dir.path().join("out");
    let o = mudpen(&[
        "job",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("job.survey_error.azimuth_sistematic_deg"),
        "{err}"
    );
    assert!(!out.exists());
}

// --- the generated job family (issue 24, item 5) ---------------------------------------------

use mudpen_core::site::generate::SiteOptions;
use mudpen_io::job::family::job_of_family;
use mudpen_io::job::plan::plan_job;
use mudpen_io::site::family::{generate_job_family, JobFamilyOptions};

fn points(stations: &[mudpen_core::bore::BoreStation]) -> Vec<P3> {
    stations
        .iter()
        .map(|s| [s.position_m.x, s.position_m.y, s.position_m.z])
        .collect()
}

/// Tallies of a job family run.
#[derive(Debug, Default)]
struct JobTally {
    jobs: usize,
    jobs_planned: usize,
    wires: usize,
    wires_planned: usize,
    failures: Vec<String>,
}

/// Generates and plans the jobs of `seeds`: every witness pair is at least the separation
/// apart (recomputed here), and every pair of a job the planner calls feasible too.
fn run_job_family(seeds: std::ops::Range<u64>, options: &JobFamilyOptions) -> JobTally {
    let mut t = JobTally::default();
    for seed in seeds {
        let f = generate_job_family(seed, options).unwrap();
        for (i, a) in f.wires.iter().enumerate() {
            assert!(a.replay.feasible, "seed {seed}: witness {i}");
            for b in &f.wires[i + 1..] {
                let d =
                    sampled_separation(&points(&a.replay.stations), &points(&b.replay.stations));
                assert!(
                    d >= f.separation_m - 1e-6,
                    "seed {seed}: witnesses {d} m apart"
                );
            }
        }
        let job = job_of_family(&f);
        let plan = plan_job(&job).unwrap();
        let planned = plan.wires.iter().filter(|w| w.plan.feasible).count();
        t.jobs += 1;
        t.wires += plan.wires.len();
        t.wires_planned += planned;
        if plan.feasible {
            t.jobs_planned += 1;
            for (i, a) in plan.wires.iter().enumerate() {
                for b in &plan.wires[i + 1..] {
                    let d =
                        sampled_separation(&points(&a.plan.stations), &points(&b.plan.stations));
                    assert!(
                        d >= f.separation_m - 1e-6,
                        "seed {seed}: planned bores {d} m apart"
                    );
                }
            }
        } else {
            t.failures.push(format!(
                "seed {seed}: {planned}/{} wires planned, spacing {:.2} m",
                plan.wires.len(),
                f.spacing_m
            ));
        }
    }
    eprintln!(
        "job family: {}/{} jobs planned fully, {}/{} wires; {:?}",
        t.jobs_planned, t.jobs, t.wires_planned, t.wires, t.failures
    );
    t
}

/// Small hulls of 30 sections x 24 points, so that the generation stays quick unoptimised.
fn small_site() -> SiteOptions {
    SiteOptions {
        sections: 30,
        section_points: 24,
        ..SiteOptions::default()
    }
}

/// The `cargo test` subset: two jobs of 2-3 wires.
#[test]
fn generated_jobs_are_feasible_with_the_others_in_place_and_plan() {
    let options = JobFamilyOptions {
        site: small_site(),
        wires: (2, 3),
        ..JobFamilyOptions::default()
    };
    let t = run_job_family(0..2, &options);
    assert_eq!(t.jobs, 2);
    assert!(t.wires_planned + 1 >= t.wires, "{t:?}");
}

/// The family: 20 jobs of 2-12 wires; at least 95 % of the wires and 90 % of the jobs
/// planned. `cargo test --release --test it job::job_family_full -- --ignored --nocapture`
/// (the seeds `JOB_FAMILY_FROM..JOB_FAMILY_JOBS`, 0..20 unless set).
#[test]
#[ignore]
fn job_family_full() {
    let jobs = std::env::var("JOB_FAMILY_JOBS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let from: u64 = std::env::var("JOB_FAMILY_FROM")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let t = run_job_family(from..jobs, &JobFamilyOptions::default());
    assert!(t.wires_planned * 100 >= 95 * t.wires, "{t:?}");
    assert!(t.jobs_planned * 100 >= 90 * t.jobs, "{t:?}");
}
