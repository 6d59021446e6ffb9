//! A time-boxed fuzz harness on the stable toolchain (proptest): the scenario, wreck, ensemble,
//! site, wire and schedule parsers, and the stage simulator with arbitrary finite parameters.
//!
//! Every target must hold three properties for every input: no panic, no hang (a stage that
//! does not finish within [`HANG_LIMIT`] fails), and no NaN or infinity in an output (a stage
//! that runs must render `trajectory.csv`, `events.csv` and `summary.json`, which refuse
//! non-finite numbers). An error is a fine answer; a panic or a NaN is not.
//!
//! The inputs are the shipped examples, mutated: a value replaced by an arbitrary TOML value
//! (any f64 including NaN, ±inf and subnormals, integers, strings, booleans, arrays, tables), a
//! key deleted or added, or the text cut and spliced at random. The stage target draws every
//! numeric constant, the plate, the propulsion, the depth and the solver settings as arbitrary
//! finite numbers, mostly near the baseline and sometimes anywhere in ±1e300.
//!
//! Duration: `MUDPEN_FUZZ_SECONDS` (default 4 s, split over the targets; CI runs 40 s). Seed:
//! `MUDPEN_FUZZ_SEED` (default 1); each round of 32 cases derives its own seed from it, so a run
//! is reproducible for a given duration and machine speed. A failure prints the shrunk input:
//! add it to the regression tests at the end of this file.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use mudpen_core::params::NUMERIC_KEYS;
use mudpen_core::stage::{run_stage, EndReason, StageSpec};
use mudpen_io::output::StageFiles;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

/// A stage that runs longer than this is a hang.
const HANG_LIMIT: Duration = Duration::from_secs(10);

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn examples_dir() -> PathBuf {
    repo("examples")
}

fn example(name: &str) -> String {
    std::fs::read_to_string(repo(&format!("examples/{name}"))).expect("shipped example")
}

const STAGE_EXAMPLES: [&str; 4] = [
    "paper-baseline.toml",
    "paper-baseline-calibrated.toml",
    "layered-seabed.toml",
    "geology-change.toml",
];
const WRECK_EXAMPLES: [&str; 3] = [
    "wreck-box-22m.toml",
    "wreck-layered.toml",
    "wreck-infeasible.toml",
];
const ENSEMBLE_EXAMPLES: [&str; 2] = ["ensemble-stage.toml", "ensemble-bore.toml"];
/// The site files swept (under `examples/site-barge/`): the site file, and a wire file of it.
const SITE_EXAMPLES: [&str; 2] = ["site.toml", "wire-1.toml"];

// ---------------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------------

/// Floats a parser must cope with: every class of f64, and the edges people type.
fn wild_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => any::<f64>(),
        2 => prop::sample::select(vec![
            0.0, -0.0, -1.0, 1.0, 1e9, -1e9, 1e300, -1e300, f64::MAX, f64::MIN,
            f64::MIN_POSITIVE, 5e-324, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.5, 90.0,
            -90.0, 180.0, 360.0,
        ]),
        2 => -1e4..1e4f64,
    ]
}

/// An arbitrary TOML value, a few levels deep.
fn toml_value() -> impl Strategy<Value = toml::Value> {
    let leaf = prop_oneof![
        4 => wild_f64().prop_map(toml::Value::Float),
        2 => any::<i64>().prop_map(toml::Value::Integer),
        2 => prop_oneof![
            Just("abc".to_string()),
            Just(String::new()),
            Just("rankine".to_string()),
            Just("paper-a".to_string()),
            Just("../data/calibrated.toml".to_string()),
            Just("/nonexistent/file.toml".to_string()),
            "\\PC{0,12}",
        ]
        .prop_map(toml::Value::String),
        1 => any::<bool>().prop_map(toml::Value::Boolean),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(toml::Value::Array),
            prop::collection::btree_map("[a-z_]{1,8}", inner, 0..3)
                .prop_map(|m| toml::Value::Table(m.into_iter().collect())),
        ]
    })
}

/// One edit of a TOML document.
#[derive(Debug, Clone)]
enum Edit {
    /// Replace the value at the leaf picked by the index.
    Replace(prop::sample::Index, toml::Value),
    /// Remove the key picked by the index.
    Delete(prop::sample::Index),
    /// Add a key (usually unknown) to the table picked by the index.
    Insert(prop::sample::Index, String, toml::Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        6 => (any::<prop::sample::Index>(), toml_value()).prop_map(|(i, v)| Edit::Replace(i, v)),
        2 => any::<prop::sample::Index>().prop_map(Edit::Delete),
        1 => (any::<prop::sample::Index>(), "[a-z_]{1,12}", toml_value())
            .prop_map(|(i, k, v)| Edit::Insert(i, k, v)),
    ]
}

/// How a document is mutated: structured edits, or a raw cut-and-splice of its text.
#[derive(Debug, Clone)]
enum Mutation {
    Edits(Vec<Edit>),
    Splice {
        at: prop::sample::Index,
        cut: usize,
        insert: String,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        5 => prop::collection::vec(edit(), 1..4).prop_map(Mutation::Edits),
        1 => (any::<prop::sample::Index>(), 0..40usize, "\\PC{0,16}|[\\[\\]=\"#\n. ]{0,6}")
            .prop_map(|(at, cut, insert)| Mutation::Splice { at, cut, insert }),
    ]
}

/// Paths of every key in a table tree, depth first: (path of the parent table, key).
fn keys(table: &toml::Table, prefix: &mut Vec<String>, out: &mut Vec<(Vec<String>, String)>) {
    for (k, v) in table {
        out.push((prefix.clone(), k.clone()));
        match v {
            toml::Value::Table(t) => {
                prefix.push(k.clone());
                keys(t, prefix, out);
                prefix.pop();
            }
            toml::Value::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    if let toml::Value::Table(t) = item {
                        prefix.push(format!("{k}[{i}]"));
                        keys(t, prefix, out);
                        prefix.pop();
                    }
                }
            }
            _ => {}
        }
    }
}

fn table_at<'a>(root: &'a mut toml::Table, path: &[String]) -> Option<&'a mut toml::Table> {
    let mut t = root;
    for seg in path {
        let v = match seg.split_once('[') {
            Some((k, rest)) => {
                let i: usize = rest.trim_end_matches(']').parse().ok()?;
                t.get_mut(k)?.as_array_mut()?.get_mut(i)?
            }
            None => t.get_mut(seg.as_str())?,
        };
        t = v.as_table_mut()?;
    }
    Some(t)
}

/// Applies a mutation to a document's text.
fn mutate(text: &str, m: &Mutation) -> String {
    match m {
        Mutation::Splice { at, cut, insert } => {
            let chars: Vec<char> = text.chars().collect();
            let at = at.index(chars.len().max(1)).min(chars.len());
            let end = (at + cut).min(chars.len());
            let mut s: String = chars[..at].iter().collect();
            s.push_str(insert);
            s.extend(&chars[end..]);
            s
        }
        Mutation::Edits(edits) => {
            let mut root: toml::Table = text.parse().expect("shipped example is TOML");
            for e in edits {
                let mut all = Vec::new();
                keys(&root, &mut Vec::new(), &mut all);
                if all.is_empty() {
                    break;
                }
                match e {
                    Edit::Replace(i, v) => {
                        let (path, k) = all[i.index(all.len())].clone();
                        if let Some(t) = table_at(&mut root, &path) {
                            t.insert(k, v.clone());
                        }
                    }
                    Edit::Delete(i) => {
                        let (path, k) = all[i.index(all.len())].clone();
                        if let Some(t) = table_at(&mut root, &path) {
                            t.remove(&k);
                        }
                    }
                    Edit::Insert(i, k, v) => {
                        let (path, _) = all[i.index(all.len())].clone();
                        if let Some(t) = table_at(&mut root, &path) {
                            t.insert(k.clone(), v.clone());
                        }
                    }
                }
            }
            toml::to_string(&root).unwrap_or_default()
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Properties
// ---------------------------------------------------------------------------------------------

/// Runs `f` on another thread and fails if it takes longer than [`HANG_LIMIT`] or panics.
fn within_limit<T: Send + 'static>(
    what: String,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(HANG_LIMIT) {
        Ok(v) => {
            let _ = handle.join();
            Ok(v)
        }
        Err(mpsc::RecvTimeoutError::Timeout) => Err(TestCaseError::fail(format!(
            "{what}: no answer within {} s (a hang)",
            HANG_LIMIT.as_secs()
        ))),
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            let msg = match handle.join() {
                Err(p) => p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default(),
                Ok(()) => String::new(),
            };
            Err(TestCaseError::fail(format!("{what}: panicked: {msg}")))
        }
    }
}

/// Most output-grid rows a fuzzed stage records. A finer grid only makes the output larger and
/// the run proportionally slower, which is not a hang (see the regression test
/// `a_fine_output_grid_is_slow_not_a_hang`), so it is coarsened to this many rows.
const MAX_GRID_ROWS: f64 = 5e4;

/// Simulates a validated stage and renders its outputs: no hang, no panic, no NaN.
fn stage_holds(mut spec: StageSpec, what: &str) -> Result<(), TestCaseError> {
    if let Some(dt) = spec.solver.output_interval_s {
        let span = spec.solver.t_max_s.min(1e3);
        if dt > 0.0 && span / dt > MAX_GRID_ROWS {
            spec.solver.output_interval_s = Some(span / MAX_GRID_ROWS);
        }
    }
    let what = what.to_string();
    let w = what.clone();
    within_limit(what, move || -> Result<(), String> {
        let Ok(run) = run_stage(&spec) else {
            return Ok(()); // an error is an answer
        };
        StageFiles::render(&run).map_err(|e| format!("{w}: outputs: {e:#}"))?;
        Ok(())
    })?
    .map_err(TestCaseError::fail)
}

fn scenario_holds(name: &str, text: &str) -> Result<(), TestCaseError> {
    let dir = examples_dir();
    let t = text.to_string();
    let parsed = within_limit(format!("parse_scenario {name}"), move || {
        mudpen_io::config::parse_scenario_in(&t, Some(&dir)).ok()
    })?;
    match parsed {
        Some(sc) => stage_holds(sc.spec.into_inner(), &format!("stage of mutated {name}")),
        None => Ok(()),
    }
}

fn wreck_holds(name: &str, text: &str) -> Result<(), TestCaseError> {
    let dir = examples_dir();
    let t = text.to_string();
    within_limit(format!("parse_wreck {name}"), move || {
        let _ = mudpen_io::wreck::parse_wreck_in(&t, Some(&dir));
    })
}

fn ensemble_holds(name: &str, text: &str) -> Result<(), TestCaseError> {
    let dir = examples_dir();
    let t = text.to_string();
    within_limit(format!("parse_ensemble {name}"), move || {
        let _ = mudpen_io::ensemble::parse_ensemble_in(&t, &dir);
    })
}

/// A copy of `examples/site-barge` (the wire's constants path made absolute) in a temporary
/// folder, for the site target to write its mutated files into.
fn site_scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    for e in std::fs::read_dir(repo("examples/site-barge")).unwrap() {
        let p = e.unwrap().path();
        let to = dir.path().join(p.file_name().unwrap());
        std::fs::copy(&p, &to).unwrap();
    }
    let wire = dir.path().join("wire-1.toml");
    let text = std::fs::read_to_string(&wire).unwrap().replace(
        "../../data/",
        &format!("{}/data/", env!("CARGO_MANIFEST_DIR")),
    );
    std::fs::write(&wire, text).unwrap();
    dir
}

/// A mutated site or wire file (`name`) beside the example's other files in `dir`: loading
/// the wire and building its job must not panic or hang, and an error must name a file of
/// the site. The shipped file is put back after.
fn site_holds(dir: &Path, name: &str, text: &str) -> Result<(), TestCaseError> {
    let file = dir.join(name);
    let shipped = std::fs::read(&file).unwrap();
    std::fs::write(&file, text).unwrap();
    let wire = dir.join("wire-1.toml");
    let got = within_limit(format!("load_wire with a mutated {name}"), move || {
        let w = mudpen_io::site::load_wire(&wire)?;
        mudpen_io::site::plan::wire_spec(&w).map(|_| ())
    });
    std::fs::write(&file, shipped).unwrap();
    if let Err(e) = got? {
        let msg = mudpen_io::app::error_report(&e);
        if !["site.toml", "wire-1.toml", "barge.stl", "mudline.asc"]
            .iter()
            .any(|f| msg.contains(f))
        {
            return Err(TestCaseError::fail(format!(
                "a mutated {name} is refused without naming a file: {msg}"
            )));
        }
    }
    Ok(())
}

fn schedule_holds(text: &str) -> Result<(), TestCaseError> {
    let t = text.to_string();
    within_limit("parse_schedule".into(), move || {
        let _ = mudpen_io::wreck::parse_schedule(&t);
    })
}

/// A schedule CSV: the real header (sometimes shuffled or cut), then rows of arbitrary fields.
fn schedule_text() -> impl Strategy<Value = String> {
    let field = prop_oneof![
        3 => wild_f64().prop_map(|v| v.to_string()),
        2 => prop::sample::select(vec!["steer", "drill", "", "abc", "nan", "-inf", "1e999", "#x"])
            .prop_map(str::to_string),
        1 => "\\PC{0,6}",
    ];
    let header = prop::sample::select(vec![
        "kind,toolface_deg,propulsion_n,drill_length_m",
        "index,kind,toolface_deg,propulsion_n,drill_length_m,md_start_m,md_end_m,deflection_deg",
        "drill_length_m,propulsion_n,kind,toolface_deg",
        "kind,toolface_deg",
        "",
    ]);
    (
        header,
        prop::collection::vec(prop::collection::vec(field, 0..9), 0..6),
    )
        .prop_map(|(h, rows)| {
            let mut s = format!("{h}\n");
            for r in rows {
                s.push_str(&r.join(","));
                s.push('\n');
            }
            s
        })
}

/// A finite number: mostly the baseline value scaled by up to ±10⁶ (where the physics is),
/// sometimes anywhere in ±1e300.
fn finite_near(base: f64) -> impl Strategy<Value = f64> {
    let b = if base == 0.0 { 1.0 } else { base };
    prop_oneof![
        3 => (-6.0..6.0f64, any::<bool>()).prop_map(move |(e, neg)| {
            let v = b * 10f64.powf(e);
            if neg { -v } else { v }
        }),
        1 => (-300.0..300.0f64, any::<bool>()).prop_map(|(e, neg)| {
            let v = 10f64.powf(e);
            if neg { -v } else { v }
        }),
        1 => Just(0.0),
        1 => Just(base),
    ]
}

/// A baseline stage with 1-4 inputs replaced by arbitrary finite numbers.
fn stage_spec() -> impl Strategy<Value = StageSpec> {
    // every numeric input of a stage, by name; NUMERIC_KEYS are the [bit] constants
    let names: Vec<&'static str> = NUMERIC_KEYS
        .iter()
        .copied()
        .chain([
            "stage.propulsion_n",
            "stage.initial_depth_m",
            "plate.guiding_angle_rad",
            "plate.area_m2",
            "solver.rtol",
            "solver.atol",
            "solver.t_max_s",
            "solver.output_interval_s",
            "solver.initial_step_s",
            "depth_gradient.0",
            "depth_gradient.1",
        ])
        .collect();
    let base = StageSpec::paper_baseline();
    let pick = prop::sample::select(names).prop_flat_map(move |name| {
        let current = value_of(&base, name);
        finite_near(current).prop_map(move |v| (name, v))
    });
    prop::collection::vec(pick, 1..5).prop_map(|changes| {
        let mut spec = StageSpec::paper_baseline();
        // keep the recorded trajectory small: the property is about the solver
        spec.solver.output_interval_s = Some(0.01);
        for (name, v) in changes {
            set_value(&mut spec, name, v);
        }
        spec
    })
}

fn value_of(spec: &StageSpec, name: &str) -> f64 {
    match name {
        "stage.propulsion_n" => spec.propulsion_n,
        "stage.initial_depth_m" => spec.initial_depth_m,
        "plate.guiding_angle_rad" => spec.plate.guiding_angle_rad,
        "plate.area_m2" => spec.plate.area_m2,
        "solver.rtol" => spec.solver.rtol,
        "solver.atol" => spec.solver.atol,
        "solver.t_max_s" => spec.solver.t_max_s,
        "solver.output_interval_s" => 0.01,
        "solver.initial_step_s" => spec.solver.initial_step_s,
        "depth_gradient.0" => spec.depth_gradient[0],
        "depth_gradient.1" => spec.depth_gradient[1],
        key => spec.constants.get(key).unwrap_or(1.0),
    }
}

fn set_value(spec: &mut StageSpec, name: &str, v: f64) {
    match name {
        "stage.propulsion_n" => spec.propulsion_n = v,
        "stage.initial_depth_m" => spec.initial_depth_m = v,
        "plate.guiding_angle_rad" => spec.plate.guiding_angle_rad = v,
        "plate.area_m2" => spec.plate.area_m2 = v,
        "solver.rtol" => spec.solver.rtol = v,
        "solver.atol" => spec.solver.atol = v,
        "solver.t_max_s" => spec.solver.t_max_s = v,
        "solver.output_interval_s" => spec.solver.output_interval_s = Some(v),
        "solver.initial_step_s" => spec.solver.initial_step_s = v,
        "depth_gradient.0" => spec.depth_gradient[0] = v,
        "depth_gradient.1" => spec.depth_gradient[1] = v,
        // `set` validates; a rejected value leaves the constant as it was
        key => {
            let _ = spec.constants.set(key, v);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The time-boxed driver
// ---------------------------------------------------------------------------------------------

fn budget() -> Duration {
    let s = std::env::var("MUDPEN_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .unwrap_or(4.0);
    Duration::from_secs_f64(s)
}

fn base_seed() -> u64 {
    std::env::var("MUDPEN_FUZZ_SEED")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(1)
}

/// Runs rounds of 32 cases of `strategy` against `property` until `time` is spent; panics with
/// the shrunk failing input. Returns the number of cases run.
fn fuzz<S: Strategy>(
    target: &str,
    time: Duration,
    strategy: S,
    property: impl Fn(S::Value) -> Result<(), TestCaseError>,
) -> u64
where
    S::Value: std::fmt::Debug,
{
    let deadline = Instant::now() + time;
    let mut cases = 0u64;
    let mut round = 0u64;
    // FNV-1a of the target name, so the targets draw different streams
    let salt = target.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    loop {
        let seed = base_seed()
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add(round)
            ^ salt;
        let mut bytes = [0u8; 32];
        for (i, chunk) in bytes.chunks_mut(8).enumerate() {
            chunk.copy_from_slice(&seed.rotate_left(i as u32 * 16).to_le_bytes());
        }
        let config = Config {
            cases: 32,
            failure_persistence: None,
            max_shrink_time: 60_000,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &bytes));
        if let Err(e) = runner.run(&strategy, &property) {
            panic!(
                "fuzz target {target} (seed {}, round {round}): {e}",
                base_seed()
            );
        }
        cases += 32;
        round += 1;
        if Instant::now() >= deadline {
            break;
        }
    }
    eprintln!(
        "fuzz target {target}: {cases} cases in {:.1} s",
        time.as_secs_f64()
    );
    cases
}

#[test]
fn fuzz_parsers_and_stage_within_the_time_budget() {
    let total = budget();
    // the stage target gets the largest share: it is the one that computes
    let share = |w: u32| total.mul_f64(f64::from(w) / 11.0);
    let stage_texts: Vec<(String, String)> = STAGE_EXAMPLES
        .iter()
        .map(|n| (n.to_string(), example(n)))
        .collect();
    let wreck_texts: Vec<(String, String)> = WRECK_EXAMPLES
        .iter()
        .map(|n| (n.to_string(), example(n)))
        .collect();
    let ensemble_texts: Vec<(String, String)> = ENSEMBLE_EXAMPLES
        .iter()
        .map(|n| (n.to_string(), example(n)))
        .collect();
    let site_texts: Vec<(String, String)> = SITE_EXAMPLES
        .iter()
        .map(|n| {
            // the copy's wire reads the shipped constants by absolute path, as site_scratch's
            let text = example(&format!("site-barge/{n}")).replace(
                "../../data/",
                &format!("{}/data/", env!("CARGO_MANIFEST_DIR")),
            );
            (n.to_string(), text)
        })
        .collect();
    let site_dir = site_scratch();

    let mut n = 0;
    n += fuzz(
        "scenario",
        share(3),
        (prop::sample::select(stage_texts), mutation()),
        |((name, text), m)| scenario_holds(&name, &mutate(&text, &m)),
    );
    n += fuzz(
        "wreck",
        share(1),
        (prop::sample::select(wreck_texts), mutation()),
        |((name, text), m)| wreck_holds(&name, &mutate(&text, &m)),
    );
    n += fuzz(
        "ensemble",
        share(1),
        (prop::sample::select(ensemble_texts), mutation()),
        |((name, text), m)| ensemble_holds(&name, &mutate(&text, &m)),
    );
    n += fuzz(
        "site",
        share(1),
        (prop::sample::select(site_texts), mutation()),
        |((name, text), m)| site_holds(site_dir.path(), &name, &mutate(&text, &m)),
    );
    n += fuzz("schedule", share(1), schedule_text(), |t| {
        schedule_holds(&t)
    });
    n += fuzz("simulate_stage", share(4), stage_spec(), |spec| {
        stage_holds(spec, "simulate_stage")
    });
    assert!(n > 0);
}

// ---------------------------------------------------------------------------------------------
// Regressions: inputs the harness once failed on
// ---------------------------------------------------------------------------------------------

/// Found by the 10-minute run (seed 13): the baseline with an output interval of 3.3 µs took
/// more than 10 s in a debug build on a loaded machine. It is not a hang: the stage records
/// one row per 3.3 µs of a 1.35 s stage (about 4·10⁵ rows), and finishes. This checks that it
/// finishes and that the grid has the rows asked for.
#[test]
fn a_fine_output_grid_is_slow_not_a_hang() {
    let mut spec = StageSpec::paper_baseline();
    let dt = 3.269507687404839e-6;
    spec.solver.output_interval_s = Some(dt);
    let run = run_stage(&spec).expect("the baseline runs");
    let grid = run
        .trajectory
        .iter()
        .filter(|s| s.kind == mudpen_core::stage::SampleKind::Output)
        .count() as f64;
    let expected = run.summary.t_end_s / dt;
    assert!(
        (grid - expected).abs() <= 2.0,
        "{grid} grid rows, expected {expected:.0}"
    );
    assert_eq!(run.summary.end_reason, EndReason::Equilibrium);
}

/// Found by the second 10-minute run (seed 13, round 73, on a machine with a load of about 8
/// on 2 cores): the baseline with a viscous rotation c_q = 17 848 N·m·s/rad (inertial) and a
/// 1.5 µs output grid (coarsened by the harness; here 5·10⁴ rows over the 10 s limit) gave no
/// answer within 10 s. Run alone it finishes (3.6 s in a debug build with 2·10⁵ rows, most of it
/// rendering), at `time_limit`: the creep stop is never reached. This checks that it finishes
/// with finite outputs; the harness now keeps grids at 5·10⁴ rows so a loaded machine does not
/// pass for a hang.
#[test]
fn viscous_rotation_on_a_fine_grid_finishes() {
    let mut spec = StageSpec::paper_baseline();
    spec.constants.rotation_viscosity_n_m_s_rad = 17_847.787_141_118_224;
    spec.solver.output_interval_s = Some(10.0 / MAX_GRID_ROWS);
    let t0 = Instant::now();
    let run = run_stage(&spec).expect("the stage runs");
    StageFiles::render(&run).expect("finite outputs");
    // the creep stop is never reached: the stage runs to its time limit, on the fine grid
    assert_eq!(run.summary.end_reason, EndReason::TimeLimit);
    assert_eq!(run.summary.t_end_s, spec.solver.t_max_s);
    assert!(
        run.trajectory.len() as f64 >= MAX_GRID_ROWS,
        "{} rows on a grid of {MAX_GRID_ROWS}",
        run.trajectory.len()
    );
    eprintln!(
        "viscous rotation: {} samples, {} steps, end {} at {} s, {:.2} s wall",
        run.trajectory.len(),
        run.summary.solver.steps,
        run.summary.end_reason.label(),
        run.summary.t_end_s,
        t0.elapsed().as_secs_f64()
    );
}
