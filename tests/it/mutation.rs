//! The mutation sweep: every numeric leaf of every shipped example set to −1, 0, NaN, inf, 1e9,
//! 1e300 and "abc", one at a time. Each mutated file must either be rejected with an error that
//! names the key (the CLI prints it and exits 2), or give a physically meaningful result:
//! - a stage (stage scenarios, and the base of a stage ensemble): every output finite, and,
//!   if it ends at `equilibrium` or `time_limit`, the bit never back at the seabed (depth 0;
//!   a start at the mudline is allowed) and its deflection within ±90° all along. A stage that ends with another `end_reason`
//!   has said why it left the model's validity, which is meaningful;
//! - a wreck: parsing and validation (planning every accepted mutation is the deep sweep,
//!   `MUDPEN_MUTATION_DEEP=1`: the plan's outputs finite, the exit code 0 or 1);
//! - an ensemble: parsed, and a stage ensemble run with 2 samples (its outputs finite); a
//!   bore ensemble is run only in the deep sweep.
//!
//! Mutations that are accepted with an absurd result today, because the keys have no
//! physical range yet, are listed in [`PENDING_RANGES`]: the key ranges (docs/scenario.md)
//! reject them. A failure that is not listed fails the test; a listed one that passes is
//! reported so that the list can shrink. The counts are printed (`--nocapture`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mudpen_core::stage::{run_stage, StageRun, StageSpec};
use mudpen_io::output::StageFiles;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The mutations, as TOML values; an integer leaf gets integers where the value is one.
fn mutations(original: &toml::Value) -> Vec<(&'static str, toml::Value)> {
    let int = matches!(original, toml::Value::Integer(_));
    let num = |i: i64, f: f64| {
        if int {
            toml::Value::Integer(i)
        } else {
            toml::Value::Float(f)
        }
    };
    vec![
        ("-1", num(-1, -1.0)),
        ("0", num(0, 0.0)),
        ("nan", toml::Value::Float(f64::NAN)),
        ("inf", toml::Value::Float(f64::INFINITY)),
        ("1e9", toml::Value::Float(1e9)),
        ("1e300", toml::Value::Float(1e300)),
        ("abc", toml::Value::String("abc".into())),
    ]
}

/// A numeric leaf: its key path as the errors spell it (`seabed.layers[1].top_depth_m`), and
/// the steps to reach it.
#[derive(Debug, Clone)]
struct Leaf {
    path: String,
    steps: Vec<Step>,
    value: toml::Value,
}

#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

fn leaves(v: &toml::Value, path: &str, steps: &mut Vec<Step>, out: &mut Vec<Leaf>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(Leaf {
            path: path.to_string(),
            steps: steps.clone(),
            value: v.clone(),
        }),
        toml::Value::Table(t) => {
            for (k, child) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                steps.push(Step::Key(k.clone()));
                leaves(child, &p, steps, out);
                steps.pop();
            }
        }
        toml::Value::Array(items) => {
            for (i, child) in items.iter().enumerate() {
                steps.push(Step::Index(i));
                leaves(child, &format!("{path}[{i}]"), steps, out);
                steps.pop();
            }
        }
        _ => {}
    }
}

fn set(root: &mut toml::Value, steps: &[Step], value: toml::Value) {
    let mut v = root;
    for s in steps {
        v = match s {
            Step::Key(k) => v.get_mut(k.as_str()).expect("leaf key"),
            Step::Index(i) => v.get_mut(*i).expect("leaf index"),
        };
    }
    *v = value;
}

/// What happened to one mutation.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    /// Rejected, naming the key.
    RejectedWell,
    /// Accepted, and the result is physically meaningful.
    Meaningful,
    /// Rejected without naming the key.
    RejectedBadly(String),
    /// Accepted with an absurd result.
    Absurd(String),
}

impl Verdict {
    fn passes(&self) -> bool {
        matches!(self, Verdict::RejectedWell | Verdict::Meaningful)
    }
}

/// Whether an error message names the leaf: its full key path, or (for an error raised on a
/// derived quantity, or inside an included file) its own key.
fn names_key(message: &str, leaf: &Leaf) -> bool {
    let own = leaf
        .path
        .rsplit('.')
        .next()
        .unwrap_or(&leaf.path)
        .split('[')
        .next()
        .unwrap_or("");
    // a consistency error between keys (the hull now overlaps the entry) is reported at the
    // other key, and names the mutated key's table ("the hull, which starts at ...")
    let table = leaf.path.split(['.', '[']).next().unwrap_or("");
    message.contains(&leaf.path)
        || (!own.is_empty() && message.contains(own))
        || (!table.is_empty() && message.contains(&format!("the {table}")))
}

/// A stage's result is physically meaningful: finite outputs; and at `equilibrium` or
/// `time_limit`, the bit below the seabed with |θ| ≤ 90° all along.
fn stage_meaning(run: &StageRun) -> Result<(), String> {
    StageFiles::render(run).map_err(|e| format!("outputs: {e:#}"))?;
    let reason = run.summary.end_reason.label();
    if reason != "equilibrium" && reason != "time_limit" {
        return Ok(()); // the stage said why it stopped
    }
    // a bit that starts below the seabed must stay below it (a start at the mudline, H0 = 0,
    // is allowed: the plate takes it down)
    let start = run.trajectory.first().map_or(0.0, |s| s.depth_m);
    let surfaced = run
        .trajectory
        .iter()
        .skip(1)
        .find(|s| s.depth_m <= 0.0 && (start > 0.0 || s.state.zeta_m < 0.0));
    if let Some(s) = surfaced {
        return Err(format!(
            "{reason} after the bit reached the seabed at t = {} s (ζ = {:.4e} m)",
            s.t_s, s.state.zeta_m
        ));
    }
    let max_theta = run
        .trajectory
        .iter()
        .map(|s| s.state.theta_rad.to_degrees().abs())
        .fold(0.0, f64::max);
    if max_theta > 90.0 {
        return Err(format!(
            "{reason} after a deflection of {max_theta:.4e} deg"
        ));
    }
    Ok(())
}

fn stage_verdict(spec: &StageSpec) -> Result<(), String> {
    match run_stage(spec) {
        Ok(run) => stage_meaning(&run),
        Err(e) => Err(format!("stage failed: {e}")),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Stage,
    Wreck,
    Ensemble,
    /// A site file (`examples/site-barge/site.toml`), judged through the wire beside it.
    Site,
    /// A wire file (`examples/site-barge/wire-1.toml`).
    Wire,
}

/// The shipped site files swept, under `examples/`: the site file and a wire file of it.
const SITE_EXAMPLES: [(&str, Kind); 2] = [
    ("site-barge/site.toml", Kind::Site),
    ("site-barge/wire-1.toml", Kind::Wire),
];

fn deep() -> bool {
    std::env::var("MUDPEN_MUTATION_DEEP").is_ok_and(|v| v == "1")
}

/// Parses (and for a stage, simulates) one mutated file written in `dir` beside copies of
/// the files it refers to.
fn judge(kind: Kind, file: &Path, leaf: &Leaf) -> Verdict {
    let report = |e: anyhow::Error| mudpen_io::app::error_report(&e);
    let by_key = |e: anyhow::Error| {
        let msg = report(e);
        if names_key(&msg, leaf) {
            Verdict::RejectedWell
        } else {
            Verdict::RejectedBadly(msg)
        }
    };
    match kind {
        // the wire's job is built (the shared tables validated, the mudline resampled over the
        // corridor, the hull's profile made): planning it is the deep sweep's
        Kind::Site | Kind::Wire => {
            let wire = match kind {
                Kind::Site => file.with_file_name("wire-1.toml"),
                _ => file.to_owned(),
            };
            match mudpen_io::site::load_wire(&wire) {
                Err(e) => by_key(e),
                Ok(w) => match mudpen_io::site::plan::wire_spec(&w) {
                    Err(e) => by_key(e),
                    Ok(_) if !deep() => Verdict::Meaningful,
                    Ok(_) => match mudpen_io::site::plan_wire(&w) {
                        Ok(p)
                            if p.stations
                                .iter()
                                .all(|s| s.position_m.iter().all(|v| v.is_finite())) =>
                        {
                            Verdict::Meaningful
                        }
                        Ok(_) => Verdict::Absurd("a non-finite station".into()),
                        Err(e) => by_key(e),
                    },
                },
            }
        }
        Kind::Stage => match mudpen_io::config::load_scenario(file) {
            Err(e) => {
                let msg = report(e.into());
                if names_key(&msg, leaf) {
                    Verdict::RejectedWell
                } else {
                    Verdict::RejectedBadly(msg)
                }
            }
            Ok(sc) => match stage_verdict(&sc.spec) {
                Ok(()) => Verdict::Meaningful,
                // a solver failure is a rejection: it must name the parameter
                Err(msg) if msg.starts_with("stage failed") => {
                    if names_key(&msg, leaf) {
                        Verdict::RejectedWell
                    } else {
                        Verdict::RejectedBadly(msg)
                    }
                }
                Err(msg) => Verdict::Absurd(msg),
            },
        },
        Kind::Wreck => match mudpen_io::wreck::load_wreck(file) {
            Err(e) => {
                let msg = report(e.into());
                if names_key(&msg, leaf) {
                    Verdict::RejectedWell
                } else {
                    Verdict::RejectedBadly(msg)
                }
            }
            Ok(_) if !deep() => Verdict::Meaningful,
            Ok(_) => {
                let out = tempfile::tempdir().expect("tempdir");
                match mudpen_io::wreck::plan_command(
                    file,
                    out.path(),
                    &mudpen_io::wreck::PlanOptions { plots: false },
                ) {
                    Ok(_) => Verdict::Meaningful,
                    Err(e) => {
                        let msg = report(e);
                        if names_key(&msg, leaf) {
                            Verdict::RejectedWell
                        } else {
                            Verdict::RejectedBadly(msg)
                        }
                    }
                }
            }
        },
        Kind::Ensemble => match mudpen_io::ensemble::load_ensemble(file) {
            Err(e) => {
                let msg = report(e.into());
                if names_key(&msg, leaf) {
                    Verdict::RejectedWell
                } else {
                    Verdict::RejectedBadly(msg)
                }
            }
            // a bore ensemble plans and re-plans: only in the deep sweep
            Ok(e) if !deep() && !matches!(e.base, mudpen_io::ensemble::Base::Stage(_)) => {
                Verdict::Meaningful
            }
            Ok(_) => {
                let out = tempfile::tempdir().expect("tempdir");
                let opts = mudpen_io::ensemble::EnsembleOptions {
                    samples: 2,
                    seed: 1,
                    threads: Some(1),
                    resume: false,
                    force: false,
                    shard: None,
                    progress: false,
                };
                match mudpen_io::ensemble::ensemble_command(file, out.path(), &opts) {
                    Ok(_) => Verdict::Meaningful,
                    Err(e) => {
                        let msg = report(e);
                        if names_key(&msg, leaf) {
                            Verdict::RejectedWell
                        } else {
                            Verdict::RejectedBadly(msg)
                        }
                    }
                }
            }
        },
    }
}

/// Copies `examples/` and `data/` into a temporary tree, so that a mutated example resolves
/// its relative references (`../data/calibrated.toml`, `base = "paper-baseline.toml"`) as
/// the shipped one does.
fn scratch_tree() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    for sub in ["examples", "examples/site-barge", "data"] {
        std::fs::create_dir_all(dir.path().join(sub)).unwrap();
        for e in std::fs::read_dir(repo(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, dir.path().join(sub).join(p.file_name().unwrap())).unwrap();
            }
        }
    }
    dir
}

/// Mutations known to fail, `example:key=mutation`. Empty: with the key ranges of
/// docs/scenario.md and the solver's named stiff failures, every mutation of every shipped
/// example is rejected naming its key or gives a physically meaningful result. (Before the
/// ranges, 19 did not: propulsion or k_MS at 1e9 turned the bit by 10⁴ degrees or lifted it out
/// of the seabed, atol = 1e300 accepted any step, and the rest failed in the solver with a
/// message that did not name the key.) A mutation added here must say why.
const PENDING_RANGES: &[&str] = &[];

fn shipped_examples() -> Vec<(String, Kind)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(repo("examples")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let text = std::fs::read_to_string(&p).unwrap();
            let kind = match mudpen_io::app::InputKind::of_toml(&text) {
                Some(mudpen_io::app::InputKind::Wreck) => Kind::Wreck,
                Some(mudpen_io::app::InputKind::Ensemble) => Kind::Ensemble,
                _ => Kind::Stage,
            };
            out.push((name, kind));
        }
    }
    out.sort();
    out.extend(SITE_EXAMPLES.iter().map(|&(n, k)| (n.to_string(), k)));
    out
}

#[test]
fn every_numeric_leaf_of_every_example_is_rejected_by_key_or_meaningful() {
    let tree = scratch_tree();
    let examples = shipped_examples();
    assert!(examples.len() >= 9, "{examples:?}");
    let mut counts: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut per_example: BTreeMap<String, [usize; 4]> = BTreeMap::new();
    let mut unexpected = Vec::new();
    let mut now_passing = Vec::new();
    let mut pending_failing = Vec::new();
    for (name, kind) in &examples {
        let text = std::fs::read_to_string(repo(&format!("examples/{name}"))).unwrap();
        let doc: toml::Value = toml::Value::Table(text.parse().unwrap());
        let mut all = Vec::new();
        leaves(&doc, "", &mut Vec::new(), &mut all);
        assert!(!all.is_empty(), "{name} has numeric keys");
        // the mutated file sits beside the shipped ones, so relative references resolve; a
        // mutated site file takes the shipped one's place, for the wire beside it to read
        let shipped = tree.path().join("examples").join(name);
        let file = match kind {
            Kind::Site => shipped.clone(),
            _ => shipped.with_file_name(format!(
                "mutated-{}",
                shipped.file_name().unwrap().to_string_lossy()
            )),
        };
        for leaf in &all {
            for (label, value) in mutations(&leaf.value) {
                let mut m = doc.clone();
                set(&mut m, &leaf.steps, value);
                std::fs::write(&file, toml::to_string(&m).unwrap()).unwrap();
                let verdict = judge(*kind, &file, leaf);
                let id = format!("{name}:{}={label}", leaf.path);
                let slot = match &verdict {
                    Verdict::RejectedWell => 0,
                    Verdict::Meaningful => 1,
                    Verdict::RejectedBadly(_) => 2,
                    Verdict::Absurd(_) => 3,
                };
                per_example.entry(name.clone()).or_default()[slot] += 1;
                *counts
                    .entry(match slot {
                        0 => "rejected naming the key",
                        1 => "accepted, meaningful",
                        2 => "rejected without naming the key",
                        _ => "accepted, absurd",
                    })
                    .or_default() += 1;
                let pending = PENDING_RANGES.contains(&id.as_str());
                match (verdict.passes(), pending) {
                    (true, true) => now_passing.push(id),
                    (false, true) => pending_failing.push(format!("{id}: {verdict:?}")),
                    (false, false) => unexpected.push(format!("{id}: {verdict:?}")),
                    (true, false) => {}
                }
            }
        }
        std::fs::write(&shipped, &text).unwrap();
    }
    let total: usize = counts.values().sum();
    eprintln!(
        "mutation sweep: {total} mutations of {} examples",
        examples.len()
    );
    for (k, v) in &counts {
        eprintln!("  {k}: {v}");
    }
    for (name, [well, ok, badly, absurd]) in &per_example {
        eprintln!("  {name}: {well} rejected by key, {ok} meaningful, {badly} rejected badly, {absurd} absurd");
    }
    for p in &pending_failing {
        eprintln!("  pending the key ranges: {p}");
    }
    for p in &now_passing {
        eprintln!("  now passes, remove from PENDING_RANGES: {p}");
    }
    assert!(
        unexpected.is_empty(),
        "{} mutations neither rejected by key nor meaningful:\n{}",
        unexpected.len(),
        unexpected.join("\n")
    );
}
