//! Wire files under a surveyed site wherever a wreck file is accepted, through the binary:
//! - a bore ensemble of a wire (`kind = "bore"`, `base = WIRE.toml`) agrees sample by sample
//!   with the one-wire job ensemble of the same wire (no re-drills): the same surveyed closed
//!   loop, the same 3D judge and the same oracle on the same drawn seabeds and survey noise;
//! - with no spread in the seabed, its open loop is the wire's plan (`mudpen plan WIRE.toml`),
//!   for each wire of the example, and a schedule file replays to the same row;
//! - `mudpen plan WIRE.toml --robust N` scores its nominal optimum on the seabeds a bore
//!   ensemble of the wire draws under the robust stream's seed: the same successes, for each
//!   wire; the ensemble's `[ensemble.robust]` drills the plan `--robust` chooses;
//! - `mudpen replan WIRE.toml` with an exact survey of the stages done keeps the plan's own
//!   remainder, and the whole bore is the plan's in 3D, for each wire;
//! - refused inputs exit 2, name the file or the key and write nothing: a wire ensemble's
//!   noisy-fix closed loop and solver override, `--robust` over a layer the site lacks, and
//!   the `top_depth_m` target of a site layer whose top is a horizon grid (job and wire
//!   ensembles, `--robust`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_mudpen");
const EXAMPLE: &str = "examples/site-barge";

fn mudpen(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("running mudpen")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The shipped constants, as an absolute path for files written outside the example.
fn data() -> String {
    format!("{}/data/", env!("CARGO_MANIFEST_DIR"))
}

/// A copy of the example site with both wires (their constants path made absolute).
fn site_copy() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    std::fs::create_dir(&site).unwrap();
    for f in ["site.toml", "barge.stl", "mudline.asc"] {
        std::fs::copy(Path::new(EXAMPLE).join(f), site.join(f)).unwrap();
    }
    for f in ["wire-1.toml", "wire-2.toml"] {
        let t = std::fs::read_to_string(Path::new(EXAMPLE).join(f))
            .unwrap()
            .replace("../../data/", &data());
        std::fs::write(site.join(f), t).unwrap();
    }
    (dir, site)
}

/// `samples.csv` as (header, rows).
fn samples(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let t = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let mut lines = t.lines();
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

fn field<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    &row[i]
}

fn num(header: &[String], row: &[String], name: &str) -> f64 {
    field(header, row, name)
        .parse()
        .unwrap_or_else(|_| panic!("{name} = {:?}", field(header, row, name)))
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn ensemble(file: &Path, out: &Path, samples: &str) -> Output {
    mudpen(&[
        "ensemble",
        s(file),
        "--samples",
        samples,
        "--seed",
        "3",
        "--no-progress",
        "--out",
        s(out),
    ])
}

/// The surveyed closed loop with the oracle and the re-plans' coarse search.
const CLOSED_LOOP: &str = r#"
[ensemble.closed_loop]
oracle = true

[ensemble.closed_loop.survey_tool]
inclination_sd_deg = 0.1
azimuth_sd_deg = 0.5

[ensemble.closed_loop.search]
propulsion_levels = 2
spacing_levels = 4
max_drops = 2
"#;

/// The clay's cohesion, about 25 % spread.
const COHESION: &str = r#"
[[ensemble.vary]]
target = "seabed.layers[0].cohesion_pa"
distribution = "lognormal"
sigma = 0.25
min = 6000.0
max = 40000.0
"#;

/// The clay's cohesion spread wide enough that the closed loop fails on some draws (on the
/// first three of seed 3 it threads two and fails one), so that the agreement is on both
/// outcomes.
const WIDE: &str = r#"
[[ensemble.vary]]
target = "seabed.layers[0].cohesion_pa"
distribution = "lognormal"
sigma = 0.8
min = 2000.0
max = 100000.0
"#;

#[test]
fn a_bore_ensemble_of_a_wire_is_its_one_wire_job_ensemble_sample_by_sample() {
    let (_dir, site) = site_copy();
    // the example job's first wire alone, drilled once
    let job = std::fs::read_to_string("examples/job-barge/job.toml")
        .unwrap()
        .replace("../site-barge/site.toml", "site.toml")
        .replace("../../data/", &data());
    let second = job.match_indices("[[wires]]").nth(1).unwrap().0;
    let order = job.lines().find(|l| l.starts_with("order = ")).unwrap();
    let job = job[..second].replace(order, "order = [\"w1\"]");
    let job_toml = site.join("job.toml");
    std::fs::write(&job_toml, &job).unwrap();
    // the same wire as a wire file: its entry and exit exactly as the job places them
    let j = mudpen_io::job::load_job(&job_toml).unwrap();
    let t = &j.wires[0].wire.toml;
    let c = &t.constraints;
    let wire = format!(
        "site = \"site.toml\"\n\n[constants]\nfile = \"{}calibrated.toml\"\n\n[plate]\n\
         guiding_angle_deg = 30.0\narea_m2 = 0.025\n\n[entry]\nnorth_m = {:?}\neast_m = {:?}\n\
         depth_below_mudline_m = {:?}\nazimuth_deg = {:?}\ninclination_deg = {:?}\n\n[exit]\n\
         north_m = {:?}\neast_m = {:?}\ntolerance_m = {:?}\n\n[constraints]\nclearance_m = {:?}\n\
         min_bend_radius_m = {:?}\nbend_window_m = {:?}\nmax_stages = {}\n\
         propulsion_min_n = {:?}\npropulsion_max_n = {:?}\n",
        data(),
        t.entry.north_m,
        t.entry.east_m,
        t.entry.depth_below_mudline_m.unwrap(),
        t.entry.azimuth_deg,
        t.entry.inclination_deg,
        t.exit.north_m,
        t.exit.east_m,
        t.exit.tolerance_m,
        c.clearance_m,
        c.min_bend_radius_m,
        c.bend_window_m.unwrap(),
        c.max_stages,
        c.propulsion_min_n,
        c.propulsion_max_n,
    );
    std::fs::write(site.join("wire-j.toml"), wire).unwrap();
    let job_ens = site.join("job-ensemble.toml");
    std::fs::write(
        &job_ens,
        format!(
            "[ensemble]\nkind = \"job\"\nbase = \"job.toml\"\n{WIDE}{CLOSED_LOOP}\n\
             [ensemble.job]\nredrills = 0\n"
        ),
    )
    .unwrap();
    let wire_ens = site.join("wire-ensemble.toml");
    std::fs::write(
        &wire_ens,
        format!("[ensemble]\nkind = \"bore\"\nbase = \"wire-j.toml\"\n{WIDE}{CLOSED_LOOP}"),
    )
    .unwrap();
    let (jo, wo) = (site.join("job-out"), site.join("wire-out"));
    let o = ensemble(&job_ens, &jo, "3");
    assert!(o.status.success(), "{}", text(&o));
    let o = ensemble(&wire_ens, &wo, "3");
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(json(&wo.join("summary.json"))["kind"], "bore");
    let (jh, jr) = samples(&jo);
    let (wh, wr) = samples(&wo);
    assert_eq!(jr.len(), 3);
    assert_eq!(wr.len(), 3);
    for (a, b) in jr.iter().zip(&wr) {
        let k = "seabed.layers[0].cohesion_pa";
        assert_eq!(field(&jh, a, k), field(&wh, b, k), "the same draw");
        assert_eq!(field(&jh, a, "error"), "");
        assert_eq!(field(&wh, b, "error"), "");
        assert_eq!(
            field(&jh, a, "closed_all"),
            field(&wh, b, "closed_success"),
            "the surveyed closed loop, sample {}",
            a[0]
        );
        assert_eq!(
            field(&jh, a, "oracle_all"),
            field(&wh, b, "oracle_success"),
            "the oracle, sample {}",
            a[0]
        );
        // the 3D measures of a bore that threads are the judge's
        if field(&wh, b, "closed_success") == "1" {
            assert!(num(&wh, b, "closed_clearance_min_m") >= 1.0);
            assert!(num(&wh, b, "closed_exit_error_m") <= 0.5);
        }
    }
    let closed: Vec<&str> = wr.iter().map(|r| field(&wh, r, "closed_success")).collect();
    assert!(
        closed.contains(&"0") && closed.contains(&"1"),
        "the draws should thread and fail the wire: {closed:?}"
    );
}

#[test]
fn with_no_spread_the_open_loop_of_each_wire_is_its_plan() {
    let (_dir, site) = site_copy();
    for k in 1..=2 {
        let wire = site.join(format!("wire-{k}.toml"));
        let plan = site.join(format!("plan-{k}"));
        let o = mudpen(&["plan", s(&wire), "--no-plots", "--out", s(&plan)]);
        assert!(o.status.success(), "{}", text(&o));
        let p = json(&plan.join("plan.json"));
        let sd0 = "[[ensemble.vary]]\ntarget = \"seabed.layers[0].cohesion_pa\"\n\
                   distribution = \"normal\"\nsd = 0.0\n";
        let planned = site.join(format!("planned-{k}.toml"));
        std::fs::write(
            &planned,
            format!("[ensemble]\nkind = \"bore\"\nbase = \"wire-{k}.toml\"\n{sd0}"),
        )
        .unwrap();
        let replayed = site.join(format!("replayed-{k}.toml"));
        std::fs::write(
            &replayed,
            format!(
                "[ensemble]\nkind = \"bore\"\nbase = \"wire-{k}.toml\"\n\
                 schedule = \"plan-{k}/schedule.csv\"\n{sd0}"
            ),
        )
        .unwrap();
        let (a, b) = (site.join(format!("ens-{k}")), site.join(format!("rep-{k}")));
        for (f, out) in [(&planned, &a), (&replayed, &b)] {
            let o = ensemble(f, out, "2");
            assert!(o.status.success(), "{}", text(&o));
        }
        let (h, rows) = samples(&a);
        let m = json(&a.join("ensemble.json"));
        assert_eq!(m["context"]["nominal"]["success"], p["feasible"]);
        for r in &rows {
            assert_eq!(field(&h, r, "error"), "");
            assert_eq!(field(&h, r, "open_success"), "1", "wire {k}: {r:?}");
            for (col, key) in [
                ("open_clearance_min_m", "clearance_min_m"),
                ("open_exit_error_m", "exit_error_m"),
                ("open_bore_length_m", "bore_length_m"),
            ] {
                let (x, y) = (num(&h, r, col), p[key].as_f64().unwrap());
                assert!((x - y).abs() < 1e-6, "wire {k}: {col} {x} against {y}");
            }
            assert_eq!(num(&h, r, "open_stages"), p["stages"].as_f64().unwrap());
        }
        // the schedule file replayed under the site: the same rows
        let (h2, rows2) = samples(&b);
        assert_eq!(h, h2);
        assert_eq!(rows, rows2, "wire {k}: the plan's schedule file");
    }
}

/// The seed of `--robust`'s seabed streams under `--seed 1` (`ROBUST_SALT`, "ROBUST").
const ROBUST_STREAM_SEED: u64 = 1 ^ 0x0000_524F_4255_5354;

#[test]
fn a_robust_plan_of_a_wire_scores_its_plan_on_the_ensembles_seabeds() {
    let (_dir, site) = site_copy();
    // a spread narrow enough that the blind plan threads on some draws and misses on others
    let narrow = "[[ensemble.vary]]\ntarget = \"seabed.layers[0].cohesion_pa\"\n\
                  distribution = \"lognormal\"\nsigma = 0.05\n";
    for k in 1..=2 {
        let ens = site.join(format!("narrow-{k}.toml"));
        std::fs::write(
            &ens,
            format!("[ensemble]\nkind = \"bore\"\nbase = \"wire-{k}.toml\"\n{narrow}"),
        )
        .unwrap();
        let wire = site.join(format!("wire-{k}.toml"));
        let out = site.join(format!("robust-{k}"));
        let o = mudpen(&[
            "plan",
            s(&wire),
            "--robust",
            "8",
            "--ensemble",
            s(&ens),
            "--seed",
            "1",
            "--no-plots",
            "--out",
            s(&out),
        ]);
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
        let p = json(&out.join("plan.json"));
        let r = &p["robust"];
        assert_eq!(r["stream_seed"].as_u64().unwrap(), ROBUST_STREAM_SEED);
        let nominal = &r["nominal_optimum"];
        assert_eq!(nominal["evaluated"], 8);
        assert!(r["chosen"]["successes"].as_u64() >= nominal["successes"].as_u64());
        // the bore ensemble's open loop drills the same nominal plan on the same seabeds
        let e = site.join(format!("ens-{k}"));
        let o = mudpen(&[
            "ensemble",
            s(&ens),
            "--samples",
            "8",
            "--seed",
            &ROBUST_STREAM_SEED.to_string(),
            "--no-progress",
            "--out",
            s(&e),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let (h, rows) = samples(&e);
        let threaded = rows
            .iter()
            .filter(|r| field(&h, r, "open_success") == "1")
            .count();
        assert_eq!(
            threaded as u64,
            nominal["successes"].as_u64().unwrap(),
            "wire {k}: the nominal optimum's open-loop successes"
        );
        // [ensemble.robust] drills the chosen plan: its stages, on the nominal seabed
        let rob = site.join(format!("rob-{k}.toml"));
        std::fs::write(
            &rob,
            format!(
                "[ensemble]\nkind = \"bore\"\nbase = \"wire-{k}.toml\"\n{narrow}\n\
                 [ensemble.robust]\nsamples = 8\nseed = 1\n"
            ),
        )
        .unwrap();
        let e = site.join(format!("rob-{k}"));
        let o = ensemble(&rob, &e, "1");
        assert!(o.status.success(), "{}", text(&o));
        let m = json(&e.join("ensemble.json"));
        assert_eq!(m["context"]["robust"]["chosen"], r["chosen"]);
        assert_eq!(m["context"]["nominal"]["stages"], p["stages"]);
        assert_eq!(m["context"]["nominal"]["success"], p["feasible"]);
    }
}

/// The first `k` data rows of a CSV, with its header.
fn head(path: &Path, k: usize) -> String {
    let t = std::fs::read_to_string(path).unwrap();
    t.lines().take(k + 1).map(|l| format!("{l}\n")).collect()
}

#[test]
fn replanning_a_wire_from_an_exact_survey_keeps_its_plan() {
    let (_dir, site) = site_copy();
    for (w, k) in [(1, 7), (2, 5)] {
        let wire = site.join(format!("wire-{w}.toml"));
        let d = site.join(format!("job-{w}"));
        let p = |f: &str| d.join(f);
        let o = mudpen(&["plan", s(&wire), "--no-plots", "--out", s(&p("plan"))]);
        assert!(o.status.success(), "{}", text(&o));
        std::fs::write(p("done.csv"), head(&p("plan/schedule.csv"), k)).unwrap();
        let o = mudpen(&[
            "bore",
            s(&wire),
            "--schedule",
            s(&p("done.csv")),
            "--no-plots",
            "--out",
            s(&p("done")),
        ]);
        // the partial bore is not a crossing yet
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        // the survey of the stages done: the bore's stations, azimuths from north
        let path = std::fs::read_to_string(p("done/path.csv")).unwrap();
        let mut survey = String::from("md_m,inc_deg,azi_deg\n");
        let mut last = Vec::new();
        for l in path.lines().skip(1) {
            let c: Vec<&str> = l.split(',').collect();
            survey.push_str(&format!("{},{},{}\n", c[0], c[4], c[5]));
            last = c[1..4].iter().map(|x| x.parse::<f64>().unwrap()).collect();
        }
        std::fs::write(p("survey.csv"), survey).unwrap();
        // the plan's own rest, its final drill scheduled 1 m past the seabed
        let planned = std::fs::read_to_string(p("plan/schedule.csv")).unwrap();
        let mut lines: Vec<String> = planned.lines().map(str::to_owned).collect();
        let n = lines.len();
        let mut fin: Vec<String> = lines[n - 1].split(',').map(str::to_owned).collect();
        fin[4] = format!("{}", fin[4].parse::<f64>().unwrap() + 1.0);
        lines[n - 1] = fin.join(",");
        let rest = format!("{}\n{}\n", lines[0], lines[k + 1..].join("\n"));
        std::fs::write(p("rest.csv"), rest).unwrap();
        let o = mudpen(&[
            "replan",
            s(&wire),
            "--done",
            s(&p("done.csv")),
            "--survey",
            s(&p("survey.csv")),
            "--remainder",
            s(&p("rest.csv")),
            "--no-plots",
            "--no-learning",
            "--exit-tolerance-share",
            "1",
            "--bend-curvature-share",
            "1",
            "--out",
            s(&p("replan")),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        assert!(
            text(&o).contains("(the remainder in hand, kept)"),
            "{}",
            text(&o)
        );
        let pose = json(&p("replan/pose.json"));
        assert_eq!(pose["remainder_in_hand"], "kept");
        assert_eq!(pose["feasible"], true);
        // the estimate from a dense exact survey: the bit, in the site frame
        for (i, x) in last.iter().enumerate() {
            let e = pose["position_m"][i].as_f64().unwrap();
            assert!((e - x).abs() < 1e-2, "wire {w}: bit {e} against {x}");
        }
        let (a, b) = (json(&p("plan/plan.json")), json(&p("replan/plan.json")));
        assert_eq!(b["command"], "replan");
        assert_eq!(b["feasible"], true);
        for key in ["clearance_min_m", "exit_error_m", "bore_length_m"] {
            let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
            assert!((x - y).abs() < 1e-4, "wire {w}: {key} {x} against {y}");
        }
        assert_eq!(
            b["stages"].as_u64().unwrap() + k as u64,
            a["stages"].as_u64().unwrap()
        );
    }
}

/// `args` exits 2 with every one of `expect` in its message and writes nothing at `out`.
fn refused(args: &[&str], out: &Path, expect: &[&str]) {
    let o = mudpen(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
    let msg = String::from_utf8_lossy(&o.stderr);
    for e in expect {
        assert!(msg.contains(e), "{args:?}: {e:?} not in {msg}");
    }
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn refused_wire_inputs_exit_2_naming_the_key_and_write_nothing() {
    let (_dir, site) = site_copy();
    let out = site.join("out");
    let wire = site.join("wire-1.toml");
    let write = |name: &str, t: &str| {
        let p = site.join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    // the distributions of a wreck's layer the site's one-layer seabed lacks
    let wreck = std::fs::read_to_string("examples/wreck-layered.toml")
        .unwrap()
        .replace("../data/", &data());
    std::fs::write(site.join("wreck.toml"), wreck).unwrap();
    let layers = write(
        "layers.toml",
        "[ensemble]\nkind = \"bore\"\nbase = \"wreck.toml\"\n\n[[ensemble.vary]]\n\
         target = \"seabed.layers[2].cohesion_pa\"\ndistribution = \"lognormal\"\nsigma = 0.2\n",
    );
    let robust = |ens: &Path| {
        vec![
            "plan".to_owned(),
            s(&wire).to_owned(),
            "--robust".to_owned(),
            "4".to_owned(),
            "--ensemble".to_owned(),
            s(ens).to_owned(),
            "--out".to_owned(),
            s(&out).to_owned(),
        ]
    };
    let args = robust(&layers);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(
        &args,
        &out,
        &[
            "ensemble.vary[0].target",
            "seabed.layers[2].cohesion_pa",
            "site.toml",
        ],
    );
    let solver = write(
        "solver.toml",
        &format!(
            "[ensemble]\nkind = \"bore\"\nbase = \"wire-1.toml\"\n{COHESION}\n\
             [ensemble.solver]\nrtol = 1e-6\n"
        ),
    );
    refused(
        &["ensemble", s(&solver), "--samples", "1", "--out", s(&out)],
        &out,
        &["ensemble.solver", "wire-1.toml"],
    );
    let noisy = write(
        "noisy.toml",
        &format!(
            "[ensemble]\nkind = \"bore\"\nbase = \"wire-1.toml\"\n{COHESION}\n\
             [ensemble.closed_loop]\nposition_sd_m = 0.1\n"
        ),
    );
    refused(
        &["ensemble", s(&noisy), "--samples", "1", "--out", s(&out)],
        &out,
        &["ensemble.closed_loop", "survey_tool"],
    );

    // a second layer whose top is a horizon grid 3 m below the mudline
    let site_toml = std::fs::read_to_string(site.join("site.toml")).unwrap();
    let layered = site_toml.replace(
        "[seabed]\nsoil = \"paper-a\"",
        "[[seabed.layers]]\ntop_depth_m = 0.0\nsoil = \"paper-a\"\n\n\
         [[seabed.layers]]\nhorizon = \"horizon.asc\"\nsoil = \"paper-a\"",
    );
    assert_ne!(layered, site_toml);
    std::fs::write(site.join("site.toml"), layered).unwrap();
    let asc = std::fs::read_to_string(site.join("mudline.asc")).unwrap();
    let horizon: String = asc
        .lines()
        .map(
            |l| match l.split_whitespace().next().map(str::parse::<f64>) {
                Some(Ok(_)) => {
                    let v: Vec<String> = l
                        .split_whitespace()
                        .map(|x| format!("{}", x.parse::<f64>().unwrap() + 3.0))
                        .collect();
                    format!("{}\n", v.join(" "))
                }
                _ => format!("{l}\n"),
            },
        )
        .collect();
    std::fs::write(site.join("horizon.asc"), horizon).unwrap();
    let job = std::fs::read_to_string("examples/job-barge/job.toml")
        .unwrap()
        .replace("../site-barge/site.toml", "site.toml")
        .replace("../../data/", &data());
    std::fs::write(site.join("job.toml"), job).unwrap();
    let top = "[[ensemble.vary]]\ntarget = \"seabed.layers[1].top_depth_m\"\n\
               distribution = \"uniform\"\nmin = 2.0\nmax = 4.0\n";
    for (kind, base) in [("job", "job.toml"), ("bore", "wire-1.toml")] {
        let f = write(
            &format!("top-{kind}.toml"),
            &format!("[ensemble]\nkind = \"{kind}\"\nbase = \"{base}\"\n{top}{CLOSED_LOOP}"),
        );
        refused(
            &["ensemble", s(&f), "--samples", "1", "--out", s(&out)],
            &out,
            &["ensemble.vary[0].target", "horizon grid", "horizon.asc"],
        );
    }
    // --robust over a wreck's boundary depth, on the wire whose layer is a horizon grid
    let wreck_top = write(
        "wreck-top.toml",
        "[ensemble]\nkind = \"bore\"\nbase = \"wreck.toml\"\n\n[[ensemble.vary]]\n\
         target = \"seabed.layers[1].top_depth_m\"\ndistribution = \"normal\"\nsd = 0.2\n",
    );
    let args = robust(&wreck_top);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, &out, &["ensemble.vary[0].target", "horizon grid"]);
    // the layer's soil may vary: the wire's open loop under the layered site runs
    let soil = write(
        "soil.toml",
        "[ensemble]\nkind = \"bore\"\nbase = \"wire-1.toml\"\n\n[[ensemble.vary]]\n\
         target = \"seabed.layers[1].cohesion_pa\"\ndistribution = \"lognormal\"\nsigma = 0.2\n",
    );
    let o = ensemble(&soil, &out, "1");
    assert!(o.status.success(), "{}", text(&o));
    let (h, rows) = samples(&out);
    assert_eq!(field(&h, &rows[0], "error"), "");
}
