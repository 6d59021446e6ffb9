//! `mudpen ensemble` and `mudpen merge` through the library commands: byte identity at any
//! thread count, across a resume and across shards; draws within their bounds; the Wilson
//! interval; rejected files that name the key path; and a tiny bore ensemble with both loops.
//!
//! Sizes are small (debug builds): the stage ensembles are a little over one chunk
//! (1024 samples) so that chunk boundaries are crossed.

use std::path::{Path, PathBuf};

use mudpen_core::stats::{wilson_interval, Z95};
use mudpen_io::config::ScenarioError;
use mudpen_io::ensemble::{
    ensemble_command, load_ensemble, merge_command, parse_ensemble_in, parse_shard, EnsembleOptions,
};

const STAGE: &str = "examples/ensemble-stage.toml";
/// Enough samples that both threads take many blocks.
const N: u64 = 1100;

fn opts(samples: u64, seed: u64) -> EnsembleOptions {
    EnsembleOptions {
        samples,
        seed,
        threads: Some(1),
        resume: false,
        force: false,
        shard: None,
        progress: false,
    }
}

fn read(dir: &Path, file: &str) -> Vec<u8> {
    std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("{}/{file}: {e}", dir.display()))
}

fn assert_same_files(a: &Path, b: &Path) {
    for f in ["samples.csv", "summary.json", "ensemble.json"] {
        assert!(
            read(a, f) == read(b, f),
            "{f} differs between {a:?} and {b:?}"
        );
    }
}

/// The whole stage ensemble at one thread, computed once per test binary.
fn reference() -> &'static Path {
    static DIR: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    &DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("ref");
        ensemble_command(Path::new(STAGE), &out, &opts(N, 7)).unwrap();
        (dir, out)
    })
    .1
}

fn csv_rows(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = String::from_utf8(read(dir, "samples.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn rows_are_identical_at_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    for threads in [2, 3] {
        let out = dir.path().join(format!("t{threads}"));
        let o = EnsembleOptions {
            threads: Some(threads),
            ..opts(N, 7)
        };
        let r = ensemble_command(Path::new(STAGE), &out, &o).unwrap();
        assert_eq!(r.computed, N);
        assert_eq!(r.failed, 0);
        assert_same_files(reference(), &out);
    }
}

#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["samples.csv", "ensemble.json"] {
        std::fs::copy(reference().join(f), out.join(f)).unwrap();
    }
    // a kill mid-write: row 600 is cut in half, nothing after it, no summary yet
    let full = read(reference(), "samples.csv");
    let text = String::from_utf8(full.clone()).unwrap();
    let row600 = text.match_indices('\n').nth(600).unwrap().0 + 1;
    let cut = row600 + 9;
    std::fs::write(out.join("samples.csv"), &full[..cut]).unwrap();
    let o = EnsembleOptions {
        resume: true,
        threads: Some(2),
        ..opts(N, 7)
    };
    let r = ensemble_command(Path::new(STAGE), &out, &o).unwrap();
    assert_eq!(r.resumed_rows, Some(600));
    assert_eq!(r.computed, N - 600);
    assert_same_files(reference(), &out);

    // resuming a complete run computes nothing and changes nothing
    let r = ensemble_command(Path::new(STAGE), &out, &o).unwrap();
    assert_eq!((r.resumed_rows, r.computed), (Some(N), 0));
    assert_same_files(reference(), &out);

    // a kill inside the header: start again
    std::fs::write(out.join("samples.csv"), &full[..5]).unwrap();
    ensemble_command(Path::new(STAGE), &out, &o).unwrap();
    assert_same_files(reference(), &out);

    // resuming with another seed is refused, and leaves the files alone
    let e =
        ensemble_command(Path::new(STAGE), &out, &EnsembleOptions { seed: 8, ..o }).unwrap_err();
    assert!(format!("{e:#}").contains("seed 7 there, 8 now"), "{e:#}");
    assert_same_files(reference(), &out);

    // a corrupt complete row is not silently kept
    let mut bad = full.clone();
    bad[row600 - 3] = b'x';
    let bad_text = String::from_utf8_lossy(&bad).into_owned();
    let bad_line = bad_text.lines().nth(600).unwrap().to_owned();
    std::fs::write(
        out.join("samples.csv"),
        bad_text.replace(&bad_line, "599,1,2"),
    )
    .unwrap();
    let e = ensemble_command(Path::new(STAGE), &out, &o).unwrap_err();
    assert!(format!("{e:#}").contains("cannot resume"), "{e:#}");
}

/// A folder holding samples is never overwritten silently: without `resume` or `force` the
/// run is refused, naming both, and the files are left alone; `force` starts afresh.
#[test]
fn a_folder_with_samples_is_refused_without_resume_or_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ensemble_command(Path::new(STAGE), &out, &opts(300, 7)).unwrap();
    let before = read(&out, "samples.csv");
    let e = ensemble_command(Path::new(STAGE), &out, &opts(300, 8)).unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("a finished ensemble run (300 samples)"),
        "{msg}"
    );
    assert!(msg.contains("--resume") && msg.contains("--force"), "{msg}");
    assert_eq!(read(&out, "samples.csv"), before);

    // an unfinished run: cut after 120 rows, no summary
    let text = String::from_utf8(before.clone()).unwrap();
    let cut = text.match_indices('\n').nth(120).unwrap().0 + 1;
    std::fs::write(out.join("samples.csv"), &before[..cut]).unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let e = ensemble_command(Path::new(STAGE), &out, &opts(300, 8)).unwrap_err();
    assert!(
        format!("{e:#}").contains("an unfinished ensemble run (120 samples on disk)"),
        "{e:#}"
    );
    assert_eq!(read(&out, "samples.csv"), &before[..cut]);

    // --force discards it
    let forced = EnsembleOptions {
        force: true,
        ..opts(300, 8)
    };
    let r = ensemble_command(Path::new(STAGE), &out, &forced).unwrap();
    assert_eq!((r.resumed_rows, r.computed), (None, 300));
    // an empty folder, or one with only a header, is not refused
    std::fs::write(
        out.join("samples.csv"),
        text.lines().next().unwrap().to_owned() + "\n",
    )
    .unwrap();
    ensemble_command(Path::new(STAGE), &out, &opts(300, 7)).unwrap();
}

/// Rows that finished out of order wait in `samples.pending.csv`; a resume keeps them (and
/// ignores those `samples.csv` already holds), computes only the rest, and removes the file.
#[test]
fn a_resume_keeps_the_pending_rows() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::copy(reference().join("ensemble.json"), out.join("ensemble.json")).unwrap();
    let full = String::from_utf8(read(reference(), "samples.csv")).unwrap();
    let lines: Vec<&str> = full.lines().collect(); // lines[k + 1] is sample k
    let prefix: String = lines[..=600].iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(out.join("samples.csv"), prefix).unwrap();
    // pending: 590 (already in samples.csv), 650..700 and 800, then a cut row of 801
    let mut pending = format!("{}\n", lines[591]);
    for k in (650..700).chain([800]) {
        pending.push_str(lines[k + 1]);
        pending.push('\n');
    }
    pending.push_str(&lines[802][..7]);
    std::fs::write(out.join("samples.pending.csv"), pending).unwrap();
    let o = EnsembleOptions {
        resume: true,
        threads: Some(2),
        ..opts(N, 7)
    };
    let r = ensemble_command(Path::new(STAGE), &out, &o).unwrap();
    assert_eq!(r.resumed_rows, Some(600 + 51));
    assert_eq!(r.computed, N - 651);
    assert_same_files(reference(), &out);
    assert!(!out.join("samples.pending.csv").exists());

    // a pending row of another ensemble is not silently kept
    std::fs::write(out.join("samples.csv"), &full.as_bytes()[..20]).unwrap();
    std::fs::write(out.join("samples.pending.csv"), "5,1,2\n").unwrap();
    let e = ensemble_command(Path::new(STAGE), &out, &o).unwrap_err();
    assert!(format!("{e:#}").contains("not a complete row"), "{e:#}");
}

/// A cancelled run stops with `Cancelled`, writes no summary, and keeps only whole rows; a
/// resume then completes it, byte for byte the uninterrupted run.
#[test]
fn a_cancelled_run_stops_and_resumes_to_the_same_files() {
    use mudpen_io::cancel::{Cancel, Cancelled};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cancelled");
    let cancel = Cancel::new();
    cancel.cancel();
    let e = mudpen_io::ensemble::ensemble_command_cancellable(
        Path::new(STAGE),
        &out,
        &opts(N, 7),
        &cancel,
    )
    .unwrap_err();
    assert!(
        e.chain().any(|c| c.downcast_ref::<Cancelled>().is_some()),
        "{e:#}"
    );
    assert!(!out.join("summary.json").exists());
    let text = String::from_utf8(read(&out, "samples.csv")).unwrap();
    assert!(
        text.ends_with('\n') && text.lines().count() == 1,
        "only the header: {text:?}"
    );
    let o = EnsembleOptions {
        resume: true,
        ..opts(N, 7)
    };
    ensemble_command(Path::new(STAGE), &out, &o).unwrap();
    assert_same_files(reference(), &out);
}

/// An unsharded run grown on resume (300 → N samples, from a finished run and from a killed
/// one) equals a fresh run of N byte for byte; shrinking, or growing a shard, is refused.
#[test]
fn a_run_grown_on_resume_equals_a_fresh_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grown");
    let small = ensemble_command(Path::new(STAGE), &out, &opts(300, 7)).unwrap();
    assert_eq!(small.computed, 300);
    let grow = EnsembleOptions {
        resume: true,
        threads: Some(2),
        ..opts(N, 7)
    };
    let r = ensemble_command(Path::new(STAGE), &out, &grow).unwrap();
    assert_eq!((r.resumed_rows, r.computed), (Some(300), N - 300));
    assert_same_files(reference(), &out);

    // growing a killed small run: its complete rows are kept, the cut one recomputed
    let killed = dir.path().join("killed-small");
    ensemble_command(Path::new(STAGE), &killed, &opts(300, 7)).unwrap();
    let text = String::from_utf8(read(&killed, "samples.csv")).unwrap();
    let cut = text.match_indices('\n').nth(200).unwrap().0 + 5;
    std::fs::write(killed.join("samples.csv"), &text.as_bytes()[..cut]).unwrap();
    std::fs::remove_file(killed.join("summary.json")).unwrap();
    let r = ensemble_command(Path::new(STAGE), &killed, &grow).unwrap();
    assert_eq!(r.resumed_rows, Some(200));
    assert_same_files(reference(), &killed);

    // a run does not shrink on resume, and the files are left alone
    let e = ensemble_command(
        Path::new(STAGE),
        &out,
        &EnsembleOptions {
            samples: 300,
            ..grow
        },
    )
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("can grow on resume, not shrink"),
        "{e:#}"
    );
    assert_same_files(reference(), &out);

    // a shard does not grow: its block depends on --samples
    let shard = dir.path().join("shard");
    let s1 = EnsembleOptions {
        shard: Some((1, 2)),
        ..opts(300, 7)
    };
    ensemble_command(Path::new(STAGE), &shard, &s1).unwrap();
    let e = ensemble_command(
        Path::new(STAGE),
        &shard,
        &EnsembleOptions {
            samples: 600,
            resume: true,
            ..s1
        },
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("a shard cannot grow"), "{e:#}");
}

#[test]
fn merged_shards_equal_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut shards = Vec::new();
    for k in 1..=3 {
        let out = dir.path().join(format!("shard{k}"));
        let o = EnsembleOptions {
            shard: Some((k, 3)),
            threads: Some(1 + k as usize % 2),
            ..opts(N, 7)
        };
        let r = ensemble_command(Path::new(STAGE), &out, &o).unwrap();
        assert_eq!(r.range, mudpen_core::ensemble::shard_range(N, k, 3));
        shards.push(out);
    }
    // any order of the inputs
    let inputs = vec![shards[2].clone(), shards[0].clone(), shards[1].clone()];
    let merged = dir.path().join("merged");
    let r = merge_command(&inputs, &merged).unwrap();
    assert_eq!(r.range, 0..N);
    assert_same_files(reference(), &merged);

    // a missing shard, a shard of another seed and an incomplete shard are refused
    let e = merge_command(&shards[..2], &dir.path().join("m2")).unwrap_err();
    assert!(format!("{e:#}").contains("missing"), "{e:#}");
    let other = dir.path().join("other");
    ensemble_command(
        Path::new(STAGE),
        &other,
        &EnsembleOptions {
            shard: Some((3, 3)),
            ..opts(N, 8)
        },
    )
    .unwrap();
    let e = merge_command(
        &[shards[0].clone(), shards[1].clone(), other],
        &dir.path().join("m3"),
    )
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("not a shard of the same ensemble"),
        "{e:#}"
    );
    let csv = read(&shards[1], "samples.csv");
    std::fs::write(shards[1].join("samples.csv"), &csv[..csv.len() - 40]).unwrap();
    let e = merge_command(&inputs, &dir.path().join("m4")).unwrap_err();
    assert!(format!("{e:#}").contains("resume"), "{e:#}");
    assert!(!dir.path().join("m4").join("samples.csv").exists());
}

#[test]
fn shard_syntax_is_one_based() {
    assert_eq!(parse_shard("1/1").unwrap(), (1, 1));
    assert_eq!(parse_shard(" 3/4").unwrap(), (3, 4));
    for bad in ["0/4", "5/4", "1/0", "1", "a/b", "1/4/2"] {
        assert!(parse_shard(bad).is_err(), "{bad}");
    }
}

#[test]
fn different_seeds_draw_different_samples() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    ensemble_command(Path::new(STAGE), &a, &opts(40, 1)).unwrap();
    ensemble_command(Path::new(STAGE), &b, &opts(40, 2)).unwrap();
    let (h, ra) = csv_rows(&a);
    let (_, rb) = csv_rows(&b);
    let c = column(&h, "seabed.layers[0].cohesion_pa");
    let same = ra.iter().zip(&rb).filter(|(x, y)| x[c] == y[c]).count();
    assert_eq!(same, 0, "no draw repeats under another seed");
    // and the first 40 rows of the seed-7 reference are those of a 40-sample run
    let c7 = dir.path().join("c7");
    ensemble_command(Path::new(STAGE), &c7, &opts(40, 7)).unwrap();
    let (_, r7) = csv_rows(&c7);
    assert_eq!(r7[..], csv_rows(reference()).1[..40]);
}

/// The drawn inputs are the inputs of the simulated stage: each row's outcome is what
/// `stage_summary` gives for the base scenario with the row's values.
#[test]
fn rows_hold_the_simulated_draws() {
    let (h, rows) = csv_rows(reference());
    let mudpen_io::ensemble::Base::Stage(base) = load_ensemble(Path::new(STAGE)).unwrap().base
    else {
        panic!("a stage ensemble");
    };
    assert_eq!(base.solver.output_interval_s, None, "the fast path");
    assert_eq!(
        (base.solver.rtol, base.solver.atol),
        (1e-6, 1e-8),
        "[ensemble.solver]"
    );
    for row in rows.iter().step_by(97) {
        let mut spec = (*base).clone();
        let soil = &mut spec.seabed.layers[0].soil;
        soil.cohesion_pa = row[column(&h, "seabed.layers[0].cohesion_pa")]
            .parse()
            .unwrap();
        soil.friction_angle_rad = row[column(&h, "seabed.layers[0].friction_angle_deg")]
            .parse::<f64>()
            .unwrap()
            .to_radians();
        soil.unit_weight_n_m3 = row[column(&h, "seabed.layers[0].unit_weight_n_m3")]
            .parse()
            .unwrap();
        let s = mudpen_core::stage::stage_summary(&spec).unwrap();
        assert_eq!(
            row[column(&h, "theta_final_deg")],
            s.theta_final_deg().to_string()
        );
        assert_eq!(row[column(&h, "end_reason")], s.end_reason.label());
        assert_eq!(row[column(&h, "error")], "");
    }
}

/// summary.json's statistics are those of samples.csv: mean, sd and exact type-7 quantiles.
#[test]
fn summary_statistics_match_the_rows() {
    let (h, rows) = csv_rows(reference());
    let summary: serde_json::Value =
        serde_json::from_slice(&read(reference(), "summary.json")).unwrap();
    assert_eq!(summary["samples"], N);
    assert_eq!(summary["failed"], 0);
    for (group, key) in [
        ("outcomes", "theta_final_deg"),
        ("outcomes", "t_translation_stop_s"),
        ("inputs", "seabed.layers[0].friction_angle_deg"),
    ] {
        let c = column(&h, key);
        let mut xs: Vec<f64> = rows
            .iter()
            .filter(|r| !r[c].is_empty())
            .map(|r| r[c].parse().unwrap())
            .collect();
        let s = &summary[group][key];
        assert_eq!(s["count"], xs.len() as u64, "{key}");
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!((s["mean"].as_f64().unwrap() - mean).abs() <= 1e-12 * mean.abs().max(1.0));
        assert!((s["sd"].as_f64().unwrap() - var.sqrt()).abs() <= 1e-9 * var.sqrt());
        xs.sort_by(f64::total_cmp);
        for (name, p) in [
            ("p05", 0.05),
            ("p25", 0.25),
            ("p50", 0.5),
            ("p75", 0.75),
            ("p95", 0.95),
        ] {
            let hh = (xs.len() - 1) as f64 * p;
            let r = hh.floor() as usize;
            let q = xs[r] + (hh - r as f64) * (xs[(r + 1).min(xs.len() - 1)] - xs[r]);
            assert_eq!(s[name].as_f64().unwrap(), q, "{key} {name}");
        }
        assert_eq!(s["min"].as_f64().unwrap(), xs[0]);
        assert_eq!(s["max"].as_f64().unwrap(), *xs.last().unwrap());
    }
    let eq = summary["end_reason"]["equilibrium"].as_u64().unwrap_or(0);
    let tl = summary["end_reason"]["time_limit"].as_u64().unwrap_or(0);
    assert_eq!(eq + tl, N);
}

fn write_ensemble(dir: &Path, body: &str) -> PathBuf {
    let base = std::fs::canonicalize("examples/paper-baseline.toml").unwrap();
    let text = format!(
        "[ensemble]\nkind = \"stage\"\nbase = {:?}\n{body}",
        base.display().to_string()
    );
    let path = dir.join("ens.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn draws_respect_their_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_ensemble(
        dir.path(),
        r#"
[[ensemble.vary]]            # resampled: a tight window around the mean
target = "seabed.layers[0].cohesion_pa"
distribution = "normal"
sd = 5000.0
min = 14000.0
max = 16000.0
[[ensemble.vary]]            # clamped at once: about 16 % of draws sit on each bound
target = "seabed.layers[0].friction_angle_deg"
distribution = "normal"
sd = 3.0
min = 16.0
max = 22.0
truncate = "clamp"
[[ensemble.vary]]
target = "seabed.layers[0].unit_weight_n_m3"
distribution = "uniform"
min = 18000.0
max = 18500.0
[[ensemble.vary]]            # lognormal: positive, and below its max
target = "bit.k3_n_m"
distribution = "lognormal"
median = 27700.0
sigma = 1.0
max = 60000.0
[[ensemble.vary]]            # no bounds given: the physical range (mu >= 0) still holds
target = "bit.friction_coefficient"
distribution = "normal"
sd = 0.2
"#,
    );
    let out = dir.path().join("out");
    ensemble_command(&path, &out, &opts(400, 3)).unwrap();
    let (h, rows) = csv_rows(&out);
    let col = |k: &str| -> Vec<f64> {
        let c = column(&h, k);
        rows.iter().map(|r| r[c].parse().unwrap()).collect()
    };
    let within = |xs: &[f64], lo: f64, hi: f64| xs.iter().all(|x| (lo..=hi).contains(x));
    let c = col("seabed.layers[0].cohesion_pa");
    assert!(within(&c, 14000.0, 16000.0));
    assert!(
        c.iter().all(|x| *x != 14000.0 && *x != 16000.0),
        "resampled, not clamped"
    );
    let phi = col("seabed.layers[0].friction_angle_deg");
    assert!(within(&phi, 16.0, 22.0));
    let at_bounds = phi.iter().filter(|x| **x == 16.0 || **x == 22.0).count();
    assert!(
        (80..=180).contains(&at_bounds),
        "{at_bounds} of 400 clamped"
    );
    assert!(within(
        &col("seabed.layers[0].unit_weight_n_m3"),
        18000.0,
        18500.0
    ));
    let k3 = col("bit.k3_n_m");
    assert!(within(&k3, f64::MIN_POSITIVE, 60000.0));
    assert!(within(&col("bit.friction_coefficient"), 0.0, f64::INFINITY));
    // the drawn means are near the distributions' (truncation aside)
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    assert!((mean(&col("seabed.layers[0].unit_weight_n_m3")) - 18250.0).abs() < 30.0);
    assert!((mean(&c) - 15000.0).abs() < 100.0);
}

fn key_path_of(body: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = write_ensemble(dir.path(), body);
    match load_ensemble(&path) {
        Ok(_) => panic!("accepted:\n{body}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains(e.key_path()), "{msg}");
            match e {
                ScenarioError::Included { source, .. } => {
                    format!("ensemble.base > {}", source.key_path())
                }
                e => e.key_path().to_owned(),
            }
        }
    }
}

#[test]
fn rejected_files_name_the_key_path() {
    let vary = |extra: &str| format!("[[ensemble.vary]]\n{extra}\n");
    let normal = "target = \"seabed.layers[0].cohesion_pa\"\ndistribution = \"normal\"\n";
    let cases: Vec<(String, &str)> = vec![
        (vary("target = \"seabed.layers[0].kp\"\ndistribution = \"normal\"\nsd = 1.0"), "ensemble.vary[0].target"),
        (vary("target = \"stage.propulsion_n\"\ndistribution = \"normal\"\nsd = 1.0"), "ensemble.vary[0].target"),
        (vary("target = \"seabed.layers[2].cohesion_pa\"\ndistribution = \"normal\"\nsd = 1.0"), "ensemble.vary[0].target"),
        (vary("target = \"seabed.layers[0].top_depth_m\"\ndistribution = \"normal\"\nsd = 1.0"), "ensemble.vary[0].target"),
        (vary(normal), "ensemble.vary[0].sd"),
        (vary(&format!("{normal}sd = -1.0")), "ensemble.vary[0].sd"),
        (vary(&format!("{normal}sd = 1.0\nsdd = 2.0")), "ensemble.vary[0].sdd"),
        (vary(&format!("{normal}sd = 1.0\nsigma = 2.0")), "ensemble.vary[0].sigma"),
        (vary(&format!("{normal}sd = 1.0\nmin = -5.0")), "ensemble.vary[0].min"),
        (vary(&format!("{normal}sd = 1.0\nmin = 5.0\nmax = 1.0")), "ensemble.vary[0].max"),
        (vary(&format!("{normal}sd = 1.0\nmean = 99.0\nmax = 50.0")), "ensemble.vary[0].mean"),
        (vary("target = \"seabed.layers[0].friction_angle_deg\"\ndistribution = \"uniform\"\nmin = 10.0\nmax = 95.0"), "ensemble.vary[0].max"),
        (vary("target = \"bit.mass_kg\"\ndistribution = \"uniform\"\nmin = 10.0"), "ensemble.vary[0].max"),
        (vary("target = \"bit.mass_kg\"\ndistribution = \"lognormal\"\nsigma = 0.1\nmedian = -1.0"), "ensemble.vary[0].median"),
        (vary("target = \"bit.mass_kg\"\ndistribution = \"gamma\"\nsd = 1.0"), "ensemble.vary[0].distribution"),
        (format!("{}{}", vary(&format!("{normal}sd = 1.0")), vary(&format!("{normal}sd = 2.0"))), "ensemble.vary[1].target"),
        ("[ensemble.closed_loop]\nposition_sd_m = 0.1\n".into(), "ensemble.closed_loop"),
        ("schedule = \"s.csv\"\n".into(), "ensemble.schedule"),
        ("[ensemble.solver]\nrtol = 2.0\n".into(), "ensemble.solver.rtol"),
        ("[ensemble.solver]\nrtl = 1e-6\n".into(), "ensemble.solver.rtl"),
    ];
    for (body, want) in &cases {
        // `schedule` belongs inside [ensemble], which write_ensemble opens last
        assert_eq!(&key_path_of(body), want, "{body}");
    }

    // the base file's own errors are nested at ensemble.base
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("base.toml"),
        "[stage]\npropulsion_n = -3.0\n[plate]\nguiding_angle_deg = 30.0\n[seabed]\nsoil = \"soft\"\n",
    )
    .unwrap();
    let e = parse_ensemble_in(
        "[ensemble]\nkind = \"stage\"\nbase = \"base.toml\"\n",
        dir.path(),
    )
    .unwrap_err();
    assert_eq!(e.key_path(), "ensemble.base");
    assert_eq!(e.nested().unwrap().key_path(), "stage.propulsion_n");
    let e = parse_ensemble_in(
        "[ensemble]\nkind = \"stag\"\nbase = \"b.toml\"\n",
        dir.path(),
    )
    .unwrap_err();
    assert_eq!(e.key_path(), "ensemble.kind");
    let e = parse_ensemble_in("[ensemble]\nkind = \"stage\"\n", dir.path()).unwrap_err();
    assert_eq!(e.key_path(), "ensemble.base");
    let e = parse_ensemble_in(
        "[ensemble]\nkind = \"bore\"\nbase = \"../examples/wreck-box-22m.toml\"\nschedule = \"nope.csv\"\n",
        Path::new("tests"),
    )
    .unwrap_err();
    assert_eq!(e.key_path(), "ensemble.schedule");
    let e = parse_ensemble_in(
        "[ensemble]\nkind = \"bore\"\nbase = \"../examples/wreck-box-22m.toml\"\n\
         [ensemble.closed_loop]\nreplan_every_stages = 0\n",
        Path::new("tests"),
    )
    .unwrap_err();
    assert_eq!(e.key_path(), "ensemble.closed_loop.replan_every_stages");
    // the repair is the surveyed loop's, and only when it re-plans on a failed check
    for (closed_loop, key) in [
        ("repair = false\n", "ensemble.closed_loop.repair"),
        (
            "replan = \"every_stage\"\nrepair = true\n[ensemble.closed_loop.survey_tool]\n",
            "ensemble.closed_loop.repair",
        ),
        // the margins are the surveyed loop's re-plans', each a share in (0, 1]
        (
            "[ensemble.closed_loop.margins]\nexit_tolerance_share = 0.5\n",
            "ensemble.closed_loop.margins",
        ),
        (
            "[ensemble.closed_loop.survey_tool]\n[ensemble.closed_loop.margins]\nexit_tolerance_share = 1.5\n",
            "ensemble.closed_loop.margins.exit_tolerance_share",
        ),
        (
            "[ensemble.closed_loop.survey_tool]\n[ensemble.closed_loop.margins]\nbend_curvature_share = 0.0\n",
            "ensemble.closed_loop.margins.bend_curvature_share",
        ),
        (
            "[ensemble.closed_loop.survey_tool]\n[ensemble.closed_loop.margins]\nbend_share = 0.9\n",
            "ensemble.closed_loop.margins.bend_share",
        ),
    ] {
        let e = parse_ensemble_in(
            &format!(
                "[ensemble]\nkind = \"bore\"\nbase = \"../examples/wreck-box-22m.toml\"\n\
                 [ensemble.closed_loop]\n{closed_loop}"
            ),
            Path::new("tests"),
        )
        .unwrap_err();
        assert_eq!(e.key_path(), key, "{closed_loop}");
    }
    let e = parse_ensemble_in(
        "[ensemble]\nkind = \"bore\"\nbase = \"../examples/wreck-box-22m.toml\"\n\
         [ensemble.closed_loop.search]\npropulsion_levels = 0\n",
        Path::new("tests"),
    )
    .unwrap_err();
    assert_eq!(
        e.key_path(),
        "ensemble.closed_loop.search.propulsion_levels"
    );

    // nothing is written for a rejected file
    let out = dir.path().join("out");
    let bad = write_ensemble(dir.path(), &vary(normal));
    assert!(ensemble_command(&bad, &out, &opts(3, 1)).is_err());
    assert!(!out.exists());
}

/// A sample whose draws break the seabed (layers out of order) is a row with its error,
/// counted as failed, not an aborted run.
#[test]
fn invalid_draws_are_failed_rows() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("three-layers.toml"),
        "[stage]\npropulsion_n = 3000.0\n[plate]\nguiding_angle_deg = 30.0\n\
         [[seabed.layers]]\ntop_depth_m = 0.0\nsoil = \"soft\"\n\
         [[seabed.layers]]\ntop_depth_m = 1.04\nsoil = \"paper-a\"\n\
         [[seabed.layers]]\ntop_depth_m = 1.5\nsoil = \"hard\"\n",
    )
    .unwrap();
    // the second layer's top is drawn past the third's in about 1 sample of 7
    let path = dir.path().join("e.toml");
    std::fs::write(
        &path,
        "[ensemble]\nkind = \"stage\"\nbase = \"three-layers.toml\"\n[[ensemble.vary]]\n\
         target = \"seabed.layers[1].top_depth_m\"\ndistribution = \"uniform\"\n\
         min = 0.9\nmax = 1.6\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let r = ensemble_command(&path, &out, &opts(60, 1)).unwrap();
    let (h, rows) = csv_rows(&out);
    let (top, theta, err) = (
        column(&h, "seabed.layers[1].top_depth_m"),
        column(&h, "theta_final_deg"),
        column(&h, "error"),
    );
    let bad: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[top].parse::<f64>().unwrap() >= 1.5)
        .collect();
    assert!(!bad.is_empty());
    assert_eq!(r.failed, bad.len() as u64);
    for row in bad {
        assert_eq!(row[theta], "");
        assert!(
            row[err].contains("seabed.layers[2].top_depth_m"),
            "{}",
            row[err]
        );
    }
    assert_eq!(r.summary["failed"], r.failed);
    assert_eq!(
        r.summary["outcomes"]["theta_final_deg"]["count"],
        60 - r.failed
    );
    assert!(r.summary["first_failure"]["error"].is_string());
}

/// A tiny bore ensemble: the nominal plan replayed in sampled soils (open loop) and the job
/// re-planned from noisy fixes (closed loop), both with success rates and Wilson intervals.
#[test]
fn a_tiny_bore_ensemble_runs_both_loops() {
    let dir = tempfile::tempdir().unwrap();
    let wreck = std::fs::canonicalize("examples/wreck-box-22m.toml").unwrap();
    let path = dir.path().join("bore.toml");
    std::fs::write(
        &path,
        format!(
            r#"title = "tiny"
[ensemble]
kind = "bore"
base = {:?}
[[ensemble.vary]]
target = "seabed.layers[0].cohesion_pa"
distribution = "lognormal"
sigma = 0.3
[[ensemble.vary]]
target = "seabed.layers[0].friction_angle_deg"
distribution = "normal"
sd = 2.0
min = 12.0
max = 26.0
[ensemble.closed_loop]
position_sd_m = 0.05
inclination_sd_deg = 0.2
azimuth_sd_deg = 0.2
[ensemble.closed_loop.search]
propulsion_levels = 1
spacing_levels = 3
max_drops = 1
"#,
            wreck.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = EnsembleOptions {
        threads: Some(2),
        ..opts(3, 11)
    };
    let r = ensemble_command(&path, &out, &o).unwrap();
    assert_eq!(r.failed, 0, "{}", r.summary);
    let s = &r.summary;
    assert_eq!(s["title"], "tiny");
    for g in ["open_loop", "closed_loop"] {
        let l = &s[g];
        let (n, k) = (
            l["evaluated"].as_u64().unwrap(),
            l["successes"].as_u64().unwrap(),
        );
        assert_eq!(n, 3);
        assert_eq!(l["success_rate"].as_f64().unwrap(), k as f64 / 3.0);
        let (lo, hi) = wilson_interval(k, n, Z95);
        assert_eq!(l["success_ci95"][0].as_f64().unwrap(), lo);
        assert_eq!(l["success_ci95"][1].as_f64().unwrap(), hi);
        for q in ["clearance_min_m", "exit_error_m", "bore_length_m"] {
            assert_eq!(l["outcomes"][q]["count"], 3, "{g} {q}");
        }
    }
    assert_eq!(s["open_loop"]["outcomes"]["replans"]["max"], 0.0);
    assert!(
        s["closed_loop"]["outcomes"]["replans"]["min"]
            .as_f64()
            .unwrap()
            >= 1.0
    );
    assert!(s["context"]["nominal"]["success"].as_bool().unwrap());
    // the rows do not depend on the thread count here either
    let one = dir.path().join("one");
    ensemble_command(
        &path,
        &one,
        &EnsembleOptions {
            threads: Some(1),
            ..o
        },
    )
    .unwrap();
    assert_same_files(&out, &one);
    print!("{r}");
}

/// Throughput of the stage ensemble (release only; prints samples per second):
/// `cargo test --release --test it -- --ignored --nocapture ensemble::measure`.
#[test]
#[ignore]
fn measure_stage_throughput() {
    let n: u64 = std::env::var("ENSEMBLE_SAMPLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let dir = tempfile::tempdir().unwrap();
    for threads in [1, 2] {
        let out = dir.path().join(format!("t{threads}"));
        let t0 = std::time::Instant::now();
        let r = ensemble_command(
            Path::new(STAGE),
            &out,
            &EnsembleOptions {
                threads: Some(threads),
                ..opts(n, 1)
            },
        )
        .unwrap();
        let total = t0.elapsed().as_secs_f64();
        println!(
            "{threads} thread(s): {n} samples in {total:.2} s ({:.0} samples/s, incl. summary)",
            n as f64 / total
        );
        assert_eq!(r.failed, 0);
    }
}
