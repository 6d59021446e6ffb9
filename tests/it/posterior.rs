//! `mudpen posterior` end to end: the bands of a posterior drawn from synthetic records cover
//! the true values at about their nominal rate, the sample does not depend on the thread
//! count, config errors name their key, and the shipped sample reads back. The sampler is the
//! shipped config's: differential-evolution moves only.
//!
//! The problems are tiny (two constants, study D's 18 numbers, the reference closure of about
//! 60 steps a stage) so that these tests stay fast in debug builds.

use std::path::PathBuf;

use mudpen_core::mcmc::walker_rng;
use mudpen_core::stage::stage_summary;
use mudpen_core::stats::standard_normal;
use mudpen_io::calibrate::CalibrationConfig;
use mudpen_io::cancel::Cancel;
use mudpen_io::config::from_toml_str;
use mudpen_io::posterior::{
    bands, load_posterior, pointwise_log_likelihood, posterior_command, sample_posterior,
    sample_posterior_cancellable, PointwiseError, PosteriorError, PosteriorOptions, PosteriorSets,
    PosteriorToml,
};
use mudpen_io::studies::{paper_cases, quantity, PaperConstants, Record, ReferenceData};
use rand::Rng;

const CALIBRATION: &str = r#"
start = "start.toml"
studies = ["D"]
[optimizer]
method = "nelder-mead"
[[parameter]]
key = "k3_n_m"
min = 10000.0
max = 60000.0
scale = "log"
[[parameter]]
key = "mass_kg"
min = 20.0
max = 80.0
scale = "log"
"#;

fn posterior_toml(seed: u64, iterations: usize, sets: usize) -> String {
    format!(
        r#"
calibration = "calibration.toml"
init = "start.toml"
seed = {seed}
[sampler]
walkers = 8
iterations = {iterations}
burn_in = {burn}
init_spread = 0.5
sets = {sets}
de_fraction = 1.0
[error]
model_error = 0.05
rounding = false
"#,
        burn = iterations / 3
    )
}

/// A temporary directory with the start constants, the calibration and a posterior config.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new(posterior: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let f = Self { dir };
        f.write("start.toml", &PaperConstants::reference().to_toml());
        f.write("calibration.toml", CALIBRATION);
        f.write("posterior.toml", posterior);
        f
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, text: &str) {
        std::fs::write(self.path(name), text).unwrap();
    }
}

/// Every (study, case, quantity) value of every study at `pc`.
fn truth(pc: &PaperConstants) -> Vec<(Record, f64)> {
    let mut out = Vec::new();
    for c in paper_cases(pc).unwrap() {
        let s = stage_summary(&c.spec).unwrap();
        for q in c.quantities {
            out.push((
                Record {
                    study: c.study.into(),
                    case: c.label.clone(),
                    quantity: (*q).into(),
                    unit: String::new(),
                    model: None,
                    paper: None,
                },
                quantity(&s, q).unwrap(),
            ));
        }
    }
    out
}

/// Simulation-based calibration: constants drawn from the prior, records drawn from the error
/// model at those constants; the posterior's 90 % bands must then cover the true model values
/// (fitted D, and predicted F) and the noisy records at about 90 %.
#[test]
fn bands_from_synthetic_records_cover_the_truth_at_about_ninety_percent() {
    let sigma = 0.05;
    let datasets = 6;
    let mut covered = [0usize; 3];
    let mut total = [0usize; 3];
    for d in 0..datasets {
        let fx = Fixture::new(&posterior_toml(100 + d, 240, 80));
        // θ* from the prior: uniform in ln between the bounds.
        let mut rng = walker_rng(42, d, 0);
        let k3 = (10_000f64.ln() + rng.random::<f64>() * (6f64).ln()).exp();
        let mass = (20f64.ln() + rng.random::<f64>() * (4f64).ln()).exp();
        let mut pc = PaperConstants::reference();
        pc.bit.k3_n_m = k3;
        pc.bit.mass_kg = mass;
        let truth = truth(&pc);
        // p (1 − σ ε) = m: exactly the likelihood's e ~ N(0, (σ p)²).
        let records: Vec<Record> = truth
            .iter()
            .filter(|(r, _)| r.study == "D")
            .map(|(r, m)| {
                let e = standard_normal(&mut rng);
                Record {
                    paper: Some(m / (1.0 - sigma * e)),
                    ..r.clone()
                }
            })
            .collect();
        let reference = ReferenceData {
            source: "synthetic".into(),
            records,
        };
        let loaded = load_posterior(&fx.path("posterior.toml"), None).unwrap();
        let out = sample_posterior(&loaded.config, &reference, &|_, _| {}).unwrap();
        let sets = PosteriorSets::of(&loaded.config, &out);
        let b = bands(&loaded.config.calibration.start, &sets, &reference, false).unwrap();
        assert_eq!(b.len(), truth.len());
        for (band, (r, m)) in b.iter().zip(&truth) {
            assert_eq!((&band.study, &band.case), (&r.study, &r.case));
            let k = match band.study.as_str() {
                "D" => 0,
                "F" => 1,
                _ => continue,
            };
            total[k] += 1;
            covered[k] += usize::from(band.band.contains(*m));
            if let Some(p) = band.paper {
                total[2] += 1;
                covered[2] += usize::from(band.predictive.contains(p));
            }
        }
    }
    for (k, what) in ["fitted D truth", "predicted F truth", "noisy D records"]
        .iter()
        .enumerate()
    {
        let rate = covered[k] as f64 / total[k] as f64;
        eprintln!("{what}: {}/{} = {rate:.3}", covered[k], total[k]);
        // Nominal 0.9. The records of one data set share its posterior, so the spread over
        // six data sets is wide: accept 0.7-1.0 (a band without the parameter uncertainty,
        // or a predictive band without σ, falls far below).
        assert!(
            (0.7..=1.0).contains(&rate),
            "{what}: {}/{} = {rate}",
            covered[k],
            total[k]
        );
    }
}

#[test]
fn the_sample_does_not_depend_on_the_thread_count() {
    // With a pilot, so that the over-dispersed start is checked too.
    let fx = Fixture::new(&posterior_toml(5, 12, 8).replace("[sampler]", "[sampler]\npilot = 8"));
    let run = |threads: usize, dir: &str| {
        posterior_command(
            &fx.path("posterior.toml"),
            &fx.path(dir),
            &PosteriorOptions {
                seed: None,
                threads: Some(threads),
                progress: false,
            },
        )
        .unwrap();
        [
            "chain.csv",
            "posterior.csv",
            "bands.csv",
            "identifiability.csv",
        ]
        .map(|f| std::fs::read(fx.path(dir).join(f)).unwrap())
    };
    let one = run(1, "one");
    assert_eq!(one, run(3, "three"));
    // The shipped format reads back, and each set rebuilds its constants.
    let text = String::from_utf8(one[1].clone()).unwrap();
    let sets = PosteriorSets::from_csv(&text).unwrap();
    assert_eq!(sets.values.len(), 8);
    assert_eq!(sets.parameters[0].0, "k3_n_m");
    let pc = sets.constants(&PaperConstants::reference(), 3).unwrap();
    assert_eq!(pc.bit.k3_n_m, sets.values[3][0]);
    assert_eq!(sets.model_error, vec![0.05; 8]);
    // Another seed, another sample.
    let other = posterior_command(
        &fx.path("posterior.toml"),
        &fx.path("other"),
        &PosteriorOptions {
            seed: Some(6),
            threads: Some(2),
            progress: false,
        },
    )
    .unwrap();
    assert_eq!(other.seed, 6);
    assert_ne!(std::fs::read(fx.path("other/chain.csv")).unwrap(), one[0]);
}

/// The log-density of each published number at the draws of a chain, simulated again, sums
/// (with the normalising n ln(2π)/2) to the log-posterior the sampler accepted them with: the
/// prior is flat in the unit cube, and the stage simulations are deterministic.
#[test]
fn the_pointwise_log_likelihood_sums_to_the_chain_log_posterior() {
    let fx = Fixture::new(&posterior_toml(2, 12, 4));
    let loaded = load_posterior(&fx.path("posterior.toml"), None).unwrap();
    let cfg = &loaded.config;
    let out = sample_posterior(cfg, &loaded.reference, &|_, _| {}).unwrap();
    let draws: Vec<Vec<f64>> = (out.burn_in..out.chain.iterations)
        .map(|t| {
            let (mut v, sigma) = cfg.values_at(out.chain.position(t, t % cfg.walkers));
            if cfg.dim() > v.len() {
                v.push(sigma);
            }
            v
        })
        .collect();
    let (numbers, ll) =
        pointwise_log_likelihood(cfg, &loaded.reference, &draws, &Cancel::new()).unwrap();
    assert_eq!(numbers.len(), 18);
    assert_eq!(numbers[0].id.study, "D");
    assert_eq!(ll.len(), draws.len());
    let half_ln_tau = 0.5 * std::f64::consts::TAU.ln();
    for (k, row) in ll.iter().enumerate() {
        let t = out.burn_in + k;
        let total: f64 = row.iter().sum::<f64>() + numbers.len() as f64 * half_ln_tau;
        let lp = out.chain.log_prob_at(t, t % cfg.walkers);
        assert!(
            (total - lp).abs() < 1e-9 * lp.abs().max(1.0),
            "{total} vs {lp}"
        );
    }
    let short = vec![vec![30_000.0]];
    assert!(matches!(
        pointwise_log_likelihood(cfg, &loaded.reference, &short, &Cancel::new()),
        Err(PointwiseError::DrawLength {
            draw: 0,
            got: 1,
            expected: 2
        })
    ));
    // A cancelled flag stops both.
    let cancel = Cancel::new();
    cancel.cancel();
    assert!(matches!(
        pointwise_log_likelihood(cfg, &loaded.reference, &draws, &cancel),
        Err(PointwiseError::Cancelled(_))
    ));
    assert!(matches!(
        sample_posterior_cancellable(cfg, &loaded.reference, &|_, _| {}, &cancel),
        Err(PosteriorError::Cancelled(_))
    ));
}

#[test]
fn config_errors_name_the_key() {
    let cal = CalibrationConfig::from_toml_str(CALIBRATION, PaperConstants::reference()).unwrap();
    let base = posterior_toml(1, 30, 10);
    let err = |text: &str| {
        let t: PosteriorToml = match from_toml_str(text) {
            Ok(t) => t,
            Err(e) => return e.key_path().to_string(),
        };
        t.to_config(cal.clone(), PaperConstants::reference())
            .unwrap_err()
            .key_path()
            .to_string()
    };
    assert_eq!(
        err(&base.replace("walkers = 8", "walkers = 7")),
        "sampler.walkers"
    );
    assert_eq!(
        err(&base.replace("walkers = 8", "walkers = 2")),
        "sampler.walkers"
    );
    assert_eq!(
        err(&base.replace("burn_in = 10", "burn_in = 29")),
        "sampler.burn_in"
    );
    assert_eq!(err(&base.replace("sets = 10", "sets = 0")), "sampler.sets");
    assert_eq!(
        err(&base.replace("sets = 10", "sets = 1000")),
        "sampler.sets"
    );
    assert_eq!(
        err(&base.replace("init_spread = 0.5", "init_spread = 0.0")),
        "sampler.init_spread"
    );
    assert_eq!(
        err(&base.replace("init_spread = 0.5", "stretch = 1.0")),
        "sampler.stretch"
    );
    assert_eq!(
        err(&base.replace("model_error = 0.05", "model_error = 1.5")),
        "error.model_error"
    );
    assert_eq!(
        err(&base.replace("rounding = false", "model_error_min = 0.01")),
        "error.model_error_min"
    );
    assert_eq!(
        err(&base.replace("model_error = 0.05", "model_error_max = 2.0")),
        "error.model_error_max"
    );
    assert_eq!(
        err(&base.replace("[sampler]", "[sampler]\npilot = 2")),
        "sampler.pilot"
    );
    assert_eq!(
        err(&base.replace("[sampler]", "[sampler]\npilot = 10\npilot_dispersion = 0.5")),
        "sampler.pilot_dispersion"
    );
    assert_eq!(
        err(&base.replace("de_fraction = 1.0", "de_fraction = 1.5")),
        "sampler.de_fraction"
    );
    assert_eq!(
        err(&base.replace("[sampler]", "[sampler]\ncoordinates = \"cube\"")),
        "sampler.coordinates"
    );
    assert_eq!(err(&base.replace("seed", "sed")), "sed");
    assert_eq!(
        err(&base.replace("[sampler]", "[sampler]\nthin = 3")),
        "sampler.thin"
    );
    // Errors inside the named files are nested at the key that names them.
    let fx = Fixture::new(&base);
    fx.write(
        "calibration.toml",
        &CALIBRATION.replace("[\"D\"]", "[\"F\"]"),
    );
    let e = load_posterior(&fx.path("posterior.toml"), None).unwrap_err();
    assert_eq!(e.key_path(), "calibration");
    assert_eq!(e.nested().unwrap().key_path(), "studies[0]");
}

#[test]
fn the_cli_rejects_a_bad_config_with_code_2_and_writes_nothing() {
    let fx = Fixture::new(&posterior_toml(1, 30, 10).replace("walkers = 8", "walkers = 3"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mudpen"))
        .arg("posterior")
        .arg(fx.path("posterior.toml"))
        .arg("--out")
        .arg(fx.path("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("sampler.walkers = 3"), "{stderr}");
    assert!(!fx.path("out").exists());
}

#[test]
fn the_shipped_sample_reads_back_over_the_shipped_constants() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/posterior.csv"))
        .unwrap();
    let sets = PosteriorSets::from_csv(&text).unwrap();
    assert!(sets.values.len() >= 100);
    let base = PaperConstants::from_toml_str(mudpen_io::paper::CALIBRATED_TOML).unwrap();
    for k in 0..sets.values.len() {
        sets.constants(&base, k).unwrap();
    }
    assert!(sets.model_error.iter().all(|s| *s > 0.0 && *s < 1.0));
}
