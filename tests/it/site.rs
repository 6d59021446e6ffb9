//! `mudpen plan WIRE.toml` under a surveyed site, through the binary: the two wires of
//! `examples/site-barge`, their 3D measures recomputed independently from the written files
//! (`path.csv`, `hull.stl` read back with stl_io, `mudline.asc` parsed here), the replay
//! identity with `mudpen bore`, the 3D view in headless Chromium, and rejected inputs (exit
//! code 2, the file or key named, nothing written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use nalgebra::Vector3;

const BIN: &str = env!("CARGO_BIN_EXE_mudpen");
const EXAMPLE: &str = "examples/site-barge";

fn mudpen(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("running mudpen")
}

/// A planned wire: its output directory, kept for the whole run.
struct Planned {
    _dir: tempfile::TempDir,
    out: PathBuf,
    json: serde_json::Value,
}

fn plan(wire: &str) -> Planned {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan");
    let o = mudpen(&["plan", wire, "--out", out.to_str().unwrap()]);
    assert!(
        o.status.success(),
        "{wire}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let json = serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    Planned {
        _dir: dir,
        out,
        json,
    }
}

fn planned(k: usize) -> &'static Planned {
    static P: [OnceLock<Planned>; 2] = [OnceLock::new(), OnceLock::new()];
    P[k].get_or_init(|| plan(&format!("{EXAMPLE}/wire-{}.toml", k + 1)))
}

/// `path.csv`'s (md, position) rows, site frame.
fn path_points(out: &Path) -> Vec<(f64, Vector3<f64>)> {
    let mut r = csv::Reader::from_path(out.join("path.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (md, n, e, z) = (col("md_m"), col("north_m"), col("east_m"), col("tvd_m"));
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let f = |i: usize| rec[i].parse::<f64>().unwrap();
            (f(md), Vector3::new(f(n), f(e), f(z)))
        })
        .collect()
}

fn hull_triangles(out: &Path) -> Vec<[Vector3<f64>; 3]> {
    let mut f = std::fs::File::open(out.join("hull.stl")).unwrap();
    let stl = stl_io::read_stl(&mut f).unwrap();
    let v = |i: usize| {
        let p = stl.vertices[i];
        Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
    };
    stl.faces.iter().map(|t| t.vertices.map(v)).collect()
}

fn closest_on_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
    a + ab * t
}

/// The closest point of triangle `t` to `p` (Voronoi regions, Ericson §5.1.5).
fn closest_on_triangle(p: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> Vector3<f64> {
    let [a, b, c] = *t;
    let n = (b - a).cross(&(c - a));
    let q = p - n * ((p - a).dot(&n) / n.norm_squared());
    let inside = [(a, b), (b, c), (c, a)]
        .iter()
        .all(|(u, v)| (v - u).cross(&(q - u)).dot(&n) >= 0.0);
    if inside {
        return q;
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|(u, v)| closest_on_segment(p, u, v))
        .min_by(|x, y| (x - p).norm().total_cmp(&(y - p).norm()))
        .unwrap()
}

/// The distance between segments p0-p1 and q0-q1 (clamped closest points).
fn segment_segment(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    q0: &Vector3<f64>,
    q1: &Vector3<f64>,
) -> f64 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let c = d1.dot(&r);
    let b = d1.dot(&d2);
    let den = a * e - b * b;
    let mut s = if den > 1e-300 {
        ((b * f - c * e) / den).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    ((p0 + d1 * s) - (q0 + d2 * t)).norm()
}

/// The exact distance from segment a-b to triangle t: 0 if it pierces it, else the least of
/// its ends to the triangle and of its segment to the triangle's edges.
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
        d = d.min(segment_segment(a, b, &t[k], &t[(k + 1) % 3]));
    }
    d
}

/// `mudline.asc` parsed here: (x0 east, y0 north, cell, cols, rows north-up values).
struct Asc {
    x0: f64,
    y0: f64,
    cell: f64,
    cols: usize,
    rows: usize,
    v: Vec<f64>,
}

impl Asc {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let mut head = std::collections::HashMap::new();
        for _ in 0..6 {
            let mut kv = lines.next().unwrap().split_whitespace();
            head.insert(
                kv.next().unwrap().to_owned(),
                kv.next().unwrap().parse::<f64>().unwrap(),
            );
        }
        let (cols, rows) = (head["ncols"] as usize, head["nrows"] as usize);
        let v: Vec<f64> = lines
            .flat_map(|l| l.split_whitespace().map(|t| t.parse().unwrap()))
            .collect();
        assert_eq!(v.len(), cols * rows);
        Self {
            x0: head["xllcenter"],
            y0: head["yllcenter"],
            cell: head["cellsize"],
            cols,
            rows,
            v,
        }
    }

    /// Bilinear depth at (north, east).
    fn depth(&self, n: f64, e: f64) -> f64 {
        let (u, w) = ((e - self.x0) / self.cell, (n - self.y0) / self.cell);
        let (c, r) = (
            (u.floor() as usize).min(self.cols - 2),
            (w.floor() as usize).min(self.rows - 2),
        );
        let (fu, fw) = (u - c as f64, w - r as f64);
        // the file's first line is the northernmost row
        let at = |r: usize, c: usize| self.v[(self.rows - 1 - r) * self.cols + c];
        (1.0 - fw) * ((1.0 - fu) * at(r, c) + fu * at(r, c + 1))
            + fw * ((1.0 - fu) * at(r + 1, c) + fu * at(r + 1, c + 1))
    }
}

fn vec3(v: &serde_json::Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

#[test]
fn both_wires_plan_under_the_mesh_and_the_files_agree_with_plan_json() {
    for k in 0..2 {
        let p = planned(k);
        assert_eq!(
            p.json["feasible"],
            true,
            "wire {}: {}",
            k + 1,
            p.json["reason"]
        );
        let path = path_points(&p.out);
        let tris = hull_triangles(&p.out);
        let hole = p.json["hole_radius_m"].as_f64().unwrap();
        let mut best = f64::INFINITY;
        for w in path.windows(2) {
            for t in &tris {
                best = best.min(segment_triangle(&w[0].1, &w[1].1, t));
            }
        }
        let c = p.json["clearance_min_m"].as_f64().unwrap();
        assert!(
            (best - hole - c).abs() < 1e-3,
            "wire {}: brute {} vs plan {c}",
            k + 1,
            best - hole
        );
        assert!(c >= p.json["clearance_required_m"].as_f64().unwrap());
        // the exit: where the path comes up to the mudline, bisected on the test's own grid
        let asc = Asc::read(&p.out.join("mudline.asc"));
        let below = |q: &Vector3<f64>| q.z - asc.depth(q.x, q.y);
        let exit = vec3(&p.json["exit_point_m"]);
        let seg = path
            .windows(2)
            .position(|w| below(&w[0].1) > 0.0 && below(&w[1].1) <= 1e-9)
            .unwrap();
        let (mut a, mut b) = (path[seg].1, path[seg + 1].1);
        for _ in 0..80 {
            let m = (a + b) * 0.5;
            if below(&m) > 0.0 {
                a = m
            } else {
                b = m
            }
        }
        assert!(
            (b - exit).norm() < 1e-3,
            "wire {}: exit {b:?} vs {exit:?}",
            k + 1
        );
        // in the soil up to the exit, and the exit beyond the hull: past its last vertex
        // along the wire
        assert!(path[..=seg].iter().all(|(_, q)| below(q) > -1e-6));
        let target = vec3(&p.json["exit_target_m"]);
        let miss = ((exit.x - target.x).powi(2) + (exit.y - target.y).powi(2)).sqrt();
        assert!(miss <= p.json["exit_tolerance_m"].as_f64().unwrap());
    }
}

#[test]
fn the_two_wires_pass_under_different_parts_of_the_hull() {
    let (a, b) = (
        vec3(&planned(0).json["hull_point_m"]),
        vec3(&planned(1).json["hull_point_m"]),
    );
    assert!((a - b).norm() > 20.0, "{a:?} {b:?}");
}

#[test]
fn a_bore_replay_of_the_schedule_gives_the_same_files() {
    let p = planned(0);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bore");
    let wire = format!("{EXAMPLE}/wire-1.toml");
    let sched = p.out.join("schedule.csv");
    let o = mudpen(&[
        "bore",
        &wire,
        "--schedule",
        sched.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "schedule.csv",
        "path.csv",
        "hull.stl",
        "mudline.asc",
        "scene.glb",
    ] {
        assert_eq!(
            std::fs::read(p.out.join(f)).unwrap(),
            std::fs::read(out.join(f)).unwrap(),
            "{f}"
        );
    }
    let bore: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("bore.json")).unwrap()).unwrap();
    assert_eq!(bore["clearance_min_m"], p.json["clearance_min_m"]);
    assert_eq!(bore["exit_point_m"], p.json["exit_point_m"]);
}

/// A copy of the example in a temporary folder with `edit` applied, planned: it must exit
/// 2, say `expect` on stderr, and leave no output folder.
fn refused(edit: impl FnOnce(&Path), expect: &[&str]) {
    let (dir, wire) = example_copy(edit);
    let out = dir.path().join("out");
    let o = mudpen(&[
        "plan",
        wire.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    eprintln!("refused: {err}");
    assert_eq!(o.status.code(), Some(2), "{err}");
    for e in expect {
        assert!(err.contains(e), "expected {e:?} in: {err}");
    }
    assert!(!out.exists(), "{err}");
}

fn replace_in(path: &Path, from: &str, to: &str) {
    let t = std::fs::read_to_string(path).unwrap();
    assert!(t.contains(from), "{from} not in {}", path.display());
    std::fs::write(path, t.replacen(from, to, 1)).unwrap();
}

/// Writes a binary STL of `tris`.
fn write_stl(path: &Path, tris: &[[[f32; 3]; 3]]) {
    let t: Vec<stl_io::Triangle> = tris
        .iter()
        .map(|v| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0, 0.0, 1.0]),
            vertices: v.map(stl_io::Vertex::new),
        })
        .collect();
    let mut f = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut f, t.iter()).unwrap();
}

#[test]
fn bad_meshes_are_refused_naming_the_file() {
    refused(
        |d| write_stl(&d.join("barge.stl"), &[]),
        &["barge.stl", "empty"],
    );
    refused(
        |d| {
            write_stl(
                &d.join("barge.stl"),
                &[[[0.0, 0.0, 0.0], [f32::NAN, 1.0, 0.0], [0.0, 30.0, 0.0]]],
            )
        },
        &["barge.stl", "not finite"],
    );
    refused(
        |d| {
            write_stl(
                &d.join("barge.stl"),
                &[[[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]]],
            )
        },
        &["barge.stl", "degenerate"],
    );
    refused(
        |d| replace_in(&d.join("site.toml"), "units = \"m\"", "units = \"mm\""),
        &["barge.stl", "6.000 cm", "wrong units"],
    );
    refused(
        |d| replace_in(&d.join("site.toml"), "units = \"m\"", "units = \"km\""),
        &["site.units", "km"],
    );
    // the barge with its bottom's triangles under wire 1 removed: open where the wire passes
    refused(
        |d| {
            let tris = hull_triangles_of(&d.join("barge.stl"));
            let kept: Vec<[[f32; 3]; 3]> = tris
                .into_iter()
                .filter(|t| {
                    !(t.iter().all(|v| v[2] > -0.01) && t.iter().all(|v| (v[0] + 15.0).abs() < 3.0))
                })
                .collect();
            write_stl(&d.join("barge.stl"), &kept);
        },
        &["barge.stl", "open where the wire passes"],
    );
}

fn hull_triangles_of(path: &Path) -> Vec<[[f32; 3]; 3]> {
    let mut f = std::fs::File::open(path).unwrap();
    let stl = stl_io::read_stl(&mut f).unwrap();
    stl.faces
        .iter()
        .map(|t| t.vertices.map(|i| stl.vertices[i].0))
        .collect()
}

/// A copy of the example in a temporary folder (the wire's constants path made absolute) with
/// `edit` applied; returns the folder and the wire file.
fn example_copy(edit: impl FnOnce(&Path)) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    std::fs::create_dir(&site).unwrap();
    for f in ["site.toml", "wire-1.toml", "barge.stl", "mudline.asc"] {
        std::fs::copy(Path::new(EXAMPLE).join(f), site.join(f)).unwrap();
    }
    let wire = site.join("wire-1.toml");
    let text = std::fs::read_to_string(&wire).unwrap().replace(
        "../../data/",
        &format!("{}/data/", env!("CARGO_MANIFEST_DIR")),
    );
    std::fs::write(&wire, text).unwrap();
    edit(&site);
    (dir, wire)
}

/// Plans the copy's `wire` into `dir/out`, which must succeed (`what` names the case).
fn plan_copy(dir: &tempfile::TempDir, wire: &Path, what: &str) -> PathBuf {
    let out = dir.path().join("out");
    let o = mudpen(&[
        "plan",
        wire.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// plan.json without its wall time.
fn plan_json_timeless(out: &Path) -> serde_json::Value {
    let mut j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    j.as_object_mut().unwrap().remove("planning_time_s");
    j
}

/// The example's mudline given as a GeoTIFF (written here from `mudline.asc`, each
/// georeferencing the reader takes) plans wire 1 to the same files as the `.asc` one.
#[test]
fn a_geotiff_mudline_plans_as_the_asc_one() {
    use mudpen_io::site::geotiff::{geotiff_bytes, Referencing};
    let asc = planned(0);
    let how = [
        Referencing::AreaTiepoint,
        Referencing::PointTiepoint,
        Referencing::AreaTransform,
    ];
    for (k, how) in how.into_iter().enumerate() {
        let (dir, wire) = example_copy(|d| {
            let grid = mudpen_io::site::readers::read_grid(&d.join("mudline.asc")).unwrap();
            std::fs::write(d.join("mudline.tif"), geotiff_bytes(&grid, how)).unwrap();
            std::fs::remove_file(d.join("mudline.asc")).unwrap();
            replace_in(
                &d.join("site.toml"),
                "grid = \"mudline.asc\"",
                "grid = \"mudline.tif\"",
            );
        });
        let out = plan_copy(&dir, &wire, &format!("{how:?}"));
        for f in ["schedule.csv", "path.csv", "mudline.asc", "hull.stl"] {
            assert_eq!(
                std::fs::read(asc.out.join(f)).unwrap(),
                std::fs::read(out.join(f)).unwrap(),
                "{how:?}: {f}"
            );
        }
        assert_eq!(
            plan_json_timeless(&asc.out),
            plan_json_timeless(&out),
            "{how:?}"
        );
        // an elevation raster (up positive) of the same seabed, read with
        // `values = "elevation"`, is the same mudline: once is enough
        if k == 0 {
            let (dir, wire) = example_copy(|d| {
                let grid = mudpen_io::site::readers::read_grid(&d.join("mudline.asc")).unwrap();
                let mut spec = grid.spec().clone();
                spec.values.iter_mut().for_each(|v| *v = -*v);
                let up = mudpen_core::site::grid::Grid::new(spec).unwrap();
                std::fs::write(d.join("up.tif"), geotiff_bytes(&up, how)).unwrap();
                replace_in(
                    &d.join("site.toml"),
                    "grid = \"mudline.asc\"",
                    "grid = \"up.tif\"\nvalues = \"elevation\"",
                );
            });
            let out = plan_copy(&dir, &wire, "elevation");
            assert_eq!(
                std::fs::read(asc.out.join("path.csv")).unwrap(),
                std::fs::read(out.join("path.csv")).unwrap(),
                "elevation"
            );
        }
    }
}

#[test]
fn bad_grids_and_keys_are_refused_naming_the_file_and_key() {
    // a nodata node where wire 1 passes (its entry at north 102, east 66.5: row 51, col 33)
    refused(
        |d| {
            let p = d.join("mudline.asc");
            let t = std::fs::read_to_string(&p).unwrap();
            let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
            let row = 6 + (100 - 51);
            let mut v: Vec<&str> = lines[row].split(' ').collect();
            v[36] = "-9999";
            lines[row] = v.join(" ");
            std::fs::write(&p, lines.join("\n")).unwrap();
        },
        &["mudline.asc", "no data"],
    );
    // a grid that stops short of the exit
    refused(
        |d| {
            let p = d.join("mudline.asc");
            let t = std::fs::read_to_string(&p).unwrap();
            let lines: Vec<String> = t.lines().map(str::to_owned).collect();
            let mut out = lines[..6].to_vec();
            out[0] = "ncols 50".into();
            out.extend(
                lines[6..]
                    .iter()
                    .map(|l| l.split(' ').take(50).collect::<Vec<_>>().join(" ")),
            );
            std::fs::write(&p, out.join("\n")).unwrap();
        },
        &["wire-1.toml", "mudline.asc", "does not cover"],
    );
    refused(
        |d| {
            std::fs::write(
                d.join("m.csv"),
                "east_m,north_m,depth_m\n0,0,20\n10,0,20\n0,10,20\n10,10,20\n3.3,10,20\n",
            )
            .unwrap();
            replace_in(
                &d.join("site.toml"),
                "grid = \"mudline.asc\"",
                "grid = \"m.csv\"",
            );
        },
        &["m.csv", "row 5", "irregular"],
    );
    // a GeoTIFF without georeferencing, and a `values` the site cannot read
    refused(
        |d| {
            std::fs::write(d.join("m.tif"), b"II*\0not really a tiff").unwrap();
            replace_in(
                &d.join("site.toml"),
                "grid = \"mudline.asc\"",
                "grid = \"m.tif\"",
            );
        },
        &["m.tif", "not a GeoTIFF"],
    );
    refused(
        |d| {
            replace_in(
                &d.join("site.toml"),
                "grid = \"mudline.asc\"",
                "grid = \"mudline.asc\"\nvalues = \"height\"",
            );
        },
        &["site.toml", "site.mudline.values = \"height\""],
    );
    refused(
        |d| {
            replace_in(
                &d.join("wire-1.toml"),
                "clearance_m = 1.0",
                "clearance_m = -1.0",
            )
        },
        &["wire-1.toml", "constraints.clearance_m = -1"],
    );
    refused(
        |d| replace_in(&d.join("site.toml"), "heel_deg = 5.0", "heel_deg = 95.0"),
        &["site.toml", "site.pose.heel_deg = 95"],
    );
    refused(
        |d| {
            replace_in(
                &d.join("site.toml"),
                "soil = \"paper-a\"",
                "soil = \"peat\"",
            )
        },
        &["site.toml", "seabed.soil = \"peat\""],
    );
    refused(
        |d| {
            replace_in(
                &d.join("wire-1.toml"),
                "depth_below_mudline_m = 1.0",
                "depth_below_mudline_m = -0.5",
            )
        },
        &[
            "wire-1.toml",
            "entry.depth_below_mudline_m = -0.5",
            "above the mudline",
        ],
    );
    refused(
        |d| {
            let w = d.join("wire-1.toml");
            replace_in(&w, "north_m = 102.01", "north_m = 100.0");
            replace_in(&w, "east_m = 66.519", "east_m = 100.0");
            replace_in(&w, "depth_below_mudline_m = 1.0", "depth_m = 21.5");
        },
        &["wire-1.toml", "inside the hull"],
    );
}

#[test]
fn the_view_loads_in_headless_chromium_and_draws() {
    if Command::new("chromium").arg("--version").output().is_err() {
        eprintln!("skipped: no chromium on PATH (apt-get install -y chromium)");
        return;
    }
    let p = planned(0);
    let profile = tempfile::tempdir().unwrap();
    let url = format!("file://{}", p.out.join("view.html").display());
    let o = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--no-first-run",
            "--disable-quic",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--window-size=1000,700",
            "--dump-dom",
            "--virtual-time-budget=5000",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(&url)
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout);
    let log = String::from_utf8_lossy(&o.stderr);
    let status = dom
        .split("data-status=\"")
        .nth(1)
        .and_then(|s| s.split('"').next())
        .unwrap_or("");
    let drawn: usize = status
        .strip_prefix("ok:")
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("status {status:?}: {log}"));
    assert!(drawn > 1000, "{status}");
    for line in log.lines() {
        assert!(
            !line.contains("Uncaught") && !line.contains("CONSOLE"),
            "console: {line}"
        );
    }
}
