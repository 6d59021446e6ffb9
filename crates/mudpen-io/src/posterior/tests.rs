use super::start::{pilot_moments, pilot_seed};
use super::*;
use crate::calibrate::CalibrationConfig;
use crate::calibrate::Group;
use crate::config::{from_toml_str, PaperConstants};
use crate::studies::ReferenceData;
use mudpen_core::mcmc::{run_ensemble, walker_rng, StretchSettings};
use mudpen_core::mcmc::{run_stretch, DEFAULT_STRETCH};
use mudpen_core::stats::cholesky_lower;
use mudpen_core::stats::quantile;
use mudpen_core::stats::{integrated_time, split_rhat};
use rand::Rng;
use std::path::Path;
use std::sync::atomic::Ordering;

fn config(error: &str) -> PosteriorConfig {
    let cal = CalibrationConfig::from_toml_str(
        "start = \"s.toml\"\nstudies = [\"D\"]\n[optimizer]\nmethod = \"nelder-mead\"\n\
         [[parameter]]\nkey = \"k3_n_m\"\nmin = 1000.0\nmax = 100000.0\nscale = \"log\"\n",
        PaperConstants::reference(),
    )
    .unwrap();
    let t: PosteriorToml = from_toml_str(&format!(
        "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
         iterations = 20\nsets = 5\n{error}"
    ))
    .unwrap();
    t.to_config(cal, PaperConstants::reference()).unwrap()
}

#[test]
fn the_logit_jacobian_is_the_derivative_of_the_logistic() {
    for z in [-5.0, -0.7, 0.0, 0.3, 4.0] {
        let h = 1e-6;
        let fd = (logistic(z + h) - logistic(z - h)) / (2.0 * h);
        let j = logit_log_jacobian(z).exp();
        assert!((fd - j).abs() < 1e-6 * j, "z {z}: {fd} vs {j}");
        assert!((logit(logistic(z)) - z).abs() < 1e-9, "z {z}");
    }
    // Far out, where a difference of u near 1 cancels: u(1 − u) = e^(−|z|)/(1 + e^(−|z|))².
    for z in [-30.0, 25.0, 300.0] {
        let e = f64::exp(-f64::abs(z));
        let exact = e.ln() - 2.0 * e.ln_1p();
        assert!((logit_log_jacobian(z) - exact).abs() < 1e-12, "z {z}");
    }
    // No overflow far out: a finite Jacobian, u on the closed cube.
    assert!(logit_log_jacobian(1e4).is_finite() && logit_log_jacobian(-1e4).is_finite());
    assert_eq!((logistic(-1e4), logistic(1e4)), (0.0, 1.0));
}

/// A posterior piled against a bound of its box, and a flat one (the prior alone, as n5 and
/// n_ks are in the shipped posterior), sampled in logit coordinates with stretch and DE
/// moves, then mapped back: u₀ is a truncated exponential of scale λ = 0.05 (mean ≈ λ, its
/// mode on the bound u₀ = 0), u₁ uniform on [0, 1].
#[test]
fn logit_coordinates_recover_a_posterior_piled_at_a_bound() {
    let lambda = 0.05;
    let log_unit = |u: &[f64]| {
        if u.iter().all(|x| (0.0..=1.0).contains(x)) {
            -u[0] / lambda
        } else {
            f64::NEG_INFINITY
        }
    };
    let lp = |z: &[f64]| in_logit_coordinates(&log_unit, z);
    let burn = 1000;
    for (seed, de_fraction) in [(1, 0.0), (2, 0.5)] {
        let start: Vec<Vec<f64>> = (0..16)
            .map(|k| {
                let mut rng = walker_rng(seed, k, u64::MAX);
                vec![
                    logit(0.4 + 0.02 * rng.random::<f64>()),
                    logit(0.5 + 0.02 * rng.random::<f64>()),
                ]
            })
            .collect();
        let s = StretchSettings {
            iterations: 8000,
            stretch: DEFAULT_STRETCH,
            de_fraction,
            snooker_fraction: 0.0,
            seed,
        };
        let mut chain = run_stretch(&lp, &start, &s, &|_, _| {}).unwrap();
        logit_chain_to_unit(&mut chain);
        assert!(chain.positions.iter().all(|u| (0.0..=1.0).contains(u)));
        // The stored density is the unit cube's again.
        let p = chain.position(100, 3).to_vec();
        assert!((chain.log_prob_at(100, 3) - log_unit(&p)).abs() < 1e-9);
        let n = (chain.walkers * (chain.iterations - burn)) as f64;
        // (mean, sd, p05, p95) of each marginal.
        let exact = [
            (
                lambda,
                lambda,
                -lambda * 0.95f64.ln(),
                -lambda * 0.05f64.ln(),
            ),
            (0.5, (1.0f64 / 12.0).sqrt(), 0.05, 0.95),
        ];
        for (i, (mean, sd, p05, p95)) in exact.into_iter().enumerate() {
            let x: Vec<f64> = (0..chain.walkers)
                .flat_map(|w| chain.trace(w, i, burn))
                .collect();
            let (tau, reliable) = integrated_time(&chain.traces(i, burn));
            assert!(reliable, "seed {seed} coordinate {i}: tau {tau}");
            let rhat = split_rhat(&chain.traces(i, burn));
            assert!((rhat - 1.0).abs() < 0.02, "R-hat {rhat}");
            let se = sd * (tau / n).sqrt();
            let m = x.iter().sum::<f64>() / n;
            assert!(
                (m - mean).abs() < 4.0 * se,
                "seed {seed} mean[{i}] {m} vs {mean} (se {se})"
            );
            // A quantile's MC error is about √(q (1 − q) τ / N) / density there; allow
            // 5 of them in probability: F(p̂) within 5 √(q (1 − q) τ / N) of q.
            for (q, exact_q) in [(0.05, p05), (0.95, p95)] {
                let got = quantile(&x, q);
                let cdf = |v: f64| {
                    if i == 0 {
                        1.0 - (-v / lambda).exp()
                    } else {
                        v
                    }
                };
                let tol = 5.0 * (q * (1.0 - q) * tau / n).sqrt();
                assert!(
                    (cdf(got) - q).abs() < tol,
                    "seed {seed} q{q}[{i}] {got} vs {exact_q} (tol {tol} in probability)"
                );
            }
        }
    }
}

#[test]
fn the_cholesky_factor_rebuilds_its_matrix() {
    let a = vec![
        vec![4.0, 1.2, -0.8],
        vec![1.2, 2.0, 0.3],
        vec![-0.8, 0.3, 1.5],
    ];
    let l = cholesky_lower(&a).unwrap();
    for i in 0..3 {
        for j in 0..3 {
            let llt: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
            assert!((llt - a[i][j]).abs() < 1e-12, "{i} {j}: {llt}");
            if j > i {
                assert_eq!(l[i][j], 0.0);
            }
        }
    }
    // Not positive definite: None.
    assert!(cholesky_lower(&[vec![1.0, 2.0], vec![2.0, 1.0]]).is_none());
    assert!(cholesky_lower(&[vec![f64::NAN]]).is_none());
}

#[test]
fn the_likelihood_is_the_stated_error_model() {
    let cfg = config("");
    assert_eq!(cfg.dim(), 2);
    assert_eq!(cfg.coordinate_names(), ["k3_n_m", MODEL_ERROR_COLUMN]);
    // σ's unit coordinate is log-uniform over [0.005, 0.5]: its middle is 0.05.
    let (v, s) = cfg.values_at(&[0.5, 0.5]);
    assert!(
        (v[0] - 1e4).abs() < 1e-6 && (s - 0.05).abs() < 1e-12,
        "{v:?} {s}"
    );
    assert!((cfg.sigma_unit(0.05).unwrap() - 0.5).abs() < 1e-12);
    let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
    assert_eq!(post.records(), 18);
    // Hand calculation on the first two records of D (x = 0.112 m, z = 0.065 m): model
    // values 10 % high, σ = 0.05.
    let t = &post.targets;
    assert_eq!((t[0].record.paper, t[1].record.paper), (0.112, 0.065));
    assert!((t[0].round_var - 1e-6 / 12.0).abs() < 1e-20);
    let mut model: Vec<f64> = t.iter().map(|t| t.record.paper).collect();
    model[0] *= 1.1;
    model[1] *= 1.1;
    let expect: f64 = t
        .iter()
        .zip(&model)
        .map(|(t, m)| {
            let v = (0.05 * t.record.paper).powi(2) + t.round_var;
            -0.5 * ((m - t.record.paper).powi(2) / v + v.ln())
        })
        .sum();
    let l = post.log_likelihood(&model, 0.05);
    assert!((l - expect).abs() < 1e-9 * expect.abs());
    // Both 10 % misses: r²/v ≈ (0.1/0.05)² = 4 each, less the rounding's share.
    let exact: Vec<f64> = t.iter().map(|t| t.record.paper).collect();
    let d = post.log_likelihood(&exact, 0.05) - l;
    assert!(d > 3.8 && d < 4.0, "{d}");
    // Outside the prior: −∞.
    assert_eq!(post.log_posterior(&[1.2, 0.5]), f64::NEG_INFINITY);
    assert_eq!(post.log_posterior(&[0.5, -0.1]), f64::NEG_INFINITY);
    assert!(post.log_posterior(&[0.5, 0.5]).is_finite());
}

/// Early rejection: the log-density that stops once it is proven below the floor gives the
/// exact value above the floor, −∞ only below it, and the same chain as the exact one,
/// while simulating fewer stages. Study D's three cases, k3 and σ sampled.
#[test]
fn early_rejection_changes_nothing_but_the_work() {
    let cfg = config("[error]\nmodel_error_min = 0.02\nmodel_error_max = 0.3\n");
    let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
    assert_eq!(post.order.len(), 3);
    for u in [[0.3, 0.4], [0.55, 0.2], [0.8, 0.7], [0.05, 0.9]] {
        let exact = post.log_posterior(&u);
        assert!(exact.is_finite(), "{u:?}");
        for floor in [exact - 50.0, exact - 1.0, exact - 1e-6] {
            assert_eq!(post.log_posterior_above(&u, floor), exact, "{u:?} {floor}");
        }
        // Far above the value: stopped (after fewer than the three cases, or after the
        // last one, which the bound then equals).
        let above = post.log_posterior_above(&u, exact + 1e3);
        assert_eq!(above, f64::NEG_INFINITY, "{u:?}");
    }
    let start: Vec<Vec<f64>> = (0..6)
        .map(|k| vec![0.5 + 0.02 * k as f64, 0.45 - 0.015 * k as f64])
        .collect();
    let s = StretchSettings {
        iterations: 60,
        stretch: 2.0,
        de_fraction: 0.5,
        snooker_fraction: 0.0,
        seed: 7,
    };
    let before = post.stages.load(Ordering::Relaxed);
    let a = run_stretch(&|x| post.log_density(x), &start, &s, &|_, _| {}).unwrap();
    let mid = post.stages.load(Ordering::Relaxed);
    let stopped = post.stopped.load(Ordering::Relaxed);
    let b = run_ensemble(
        &|x, floor| post.log_density_above(x, floor),
        &start,
        &s,
        &|_, _| {},
    )
    .unwrap();
    let after = post.stages.load(Ordering::Relaxed);
    assert_eq!(a, b);
    assert!(post.stopped.load(Ordering::Relaxed) > stopped);
    assert!(
        after - mid < mid - before,
        "{} stages with early rejection, {} without",
        after - mid,
        mid - before
    );
}

/// `sampler.linear`: the map from a parameter's linear coordinate to its log-scale unit
/// coordinate, its inverse and its log-Jacobian, and the log-density it gives.
#[test]
fn linear_coordinates_are_a_change_of_variables() {
    let cfg = config("linear = [\"k3_n_m\"]\n");
    assert_eq!(cfg.linear, [true]);
    let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
    for s0 in [0.0, 0.01, 0.2, 0.73, 1.0] {
        let (u, j) = post.linear_to_unit(&[s0, 0.4]);
        // k3 = 1000 + s (99 000) N/m; u its log-scale coordinate on [1e3, 1e5].
        let x = 1000.0 + s0 * 99_000.0;
        assert!(
            (u[0] - (x / 1000.0).log10() / 2.0).abs() < 1e-12,
            "{s0}: {u:?}"
        );
        assert_eq!(u[1], 0.4);
        let back = post.unit_to_linear(u.clone());
        assert!(
            (back[0] - s0).abs() < 1e-12 && back[1] == 0.4,
            "{s0}: {back:?}"
        );
        if s0 > 0.0 && s0 < 1.0 {
            let h = 1e-7;
            let fd = (post.linear_to_unit(&[s0 + h, 0.4]).0[0]
                - post.linear_to_unit(&[s0 - h, 0.4]).0[0])
                / (2.0 * h);
            assert!((fd.ln() - j).abs() < 1e-6, "{s0}: {fd} vs {}", j.exp());
            let lp = post.log_density(&[s0, 0.4]);
            assert!((lp - (post.log_posterior(&u) + j)).abs() < 1e-9 * lp.abs());
        }
    }
    assert_eq!(post.log_density(&[1.01, 0.4]), f64::NEG_INFINITY);
    // Only fitted log-scale parameters, each once.
    let cal = CalibrationConfig::from_toml_str(
        "start = \"s.toml\"\nstudies = [\"D\"]\n[optimizer]\nmethod = \"nelder-mead\"\n\
         [[parameter]]\nkey = \"n4\"\nmin = 0.0\nmax = 2.0\n",
        PaperConstants::reference(),
    )
    .unwrap();
    for (list, needle) in [
        ("[\"n4\"]", "linear scale already"),
        ("[\"k4\"]", "not a fitted parameter"),
    ] {
        let t: PosteriorToml = from_toml_str(&format!(
            "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
             linear = {list}\n"
        ))
        .unwrap();
        let e = t
            .to_config(cal.clone(), PaperConstants::reference())
            .unwrap_err()
            .to_string();
        assert!(e.contains("sampler.linear") && e.contains(needle), "{e}");
    }
    let t: PosteriorToml = from_toml_str(
        "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
         linear = [\"k3_n_m\", \"k3_n_m\"]\n",
    )
    .unwrap();
    let k3 = config("").calibration;
    let e = t.to_config(k3, PaperConstants::reference()).unwrap_err();
    assert!(e.to_string().contains("listed twice"), "{e}");
}

#[test]
fn a_fixed_model_error_is_not_sampled() {
    let cfg = config("[error]\nmodel_error = 0.1\nrounding = false\n");
    assert_eq!(cfg.dim(), 1);
    assert_eq!(cfg.values_at(&[0.0]).1, 0.1);
    let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
    assert!(post.targets.iter().all(|t| t.round_var == 0.0));
}

#[test]
fn bands_and_printed_units() {
    let b = Band::of(&(0..=100).map(f64::from).collect::<Vec<_>>());
    assert_eq!((b.p05, b.p50, b.p95), (5.0, 50.0, 95.0));
    assert!(b.contains(5.0) && !b.contains(95.5));
    assert_eq!(printed_unit(1225.0), 1.0);
    assert!((printed_unit(0.13) - 0.01).abs() < 1e-15);
    assert!((printed_unit(3.3) - 0.1).abs() < 1e-12);
}

#[test]
fn sets_csv_round_trips() {
    let names = vec!["k3_n_m".to_string(), "group_abc.k3_n_m".to_string()];
    let rows = vec![
        KeptSet {
            iteration: 3,
            walker: 1,
            log_posterior: -1.5,
            values: vec![20_000.0, 7000.0],
            model_error: 0.04,
        },
        KeptSet {
            iteration: 4,
            walker: 0,
            log_posterior: -1.25,
            values: vec![30_000.0, 6000.0],
            model_error: 0.06,
        },
    ];
    let text = String::from_utf8(sets_csv(&names, &rows).unwrap()).unwrap();
    let sets = PosteriorSets::from_csv(&text).unwrap();
    assert_eq!(
        sets.parameters,
        [
            ("k3_n_m".to_string(), Group::Main),
            ("k3_n_m".to_string(), Group::Abc)
        ]
    );
    assert_eq!(sets.model_error, [0.04, 0.06]);
    let pc = sets.constants(&PaperConstants::reference(), 1).unwrap();
    assert_eq!(pc.bit.k3_n_m, 30_000.0);
    assert_eq!(pc.group_abc, Some(("k3_n_m".into(), 6000.0)));
    let mut other = PaperConstants::reference();
    other.group_abc = Some(("c2_n_rad2".into(), 1.0));
    assert!(sets.constants(&other, 0).is_err());
    assert!(PosteriorSets::from_csv("iteration,walker,k4\n").is_err());
    assert!(PosteriorSets::from_csv("k3_n_m,model_error_rel\n").is_err());
    assert!(PosteriorSets::from_csv("k3_n_m,model_error_rel\nnan,0.1\n").is_err());
}

/// Measures what `nalgebra::Cholesky` would do to the shipped posterior: the shipped
/// pilot's covariance (`data/posterior.toml`: 32 walkers, 2000 iterations) factored by
/// [`cholesky_lower`] and by nalgebra. The factors agree to rounding; the count of entries
/// that differ in some bit is printed (measured: 44 of the 91 entries of the 13 × 13
/// factor). Any difference moves every walker's dispersed start, hence the whole chain and
/// `data/posterior.csv`, which is why the hand factor stays. Ignored: the pilot takes
/// about 10 s in the dev profile.
/// `cargo test -p mudpen-io --lib shipped_pilot -- --ignored --nocapture`.
#[test]
#[ignore]
fn the_shipped_pilots_factor_against_nalgebras() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/posterior.toml");
    let loaded = load_posterior(&root, None).unwrap();
    let cfg = &loaded.config;
    let post = Posterior::new(cfg, &loaded.reference).unwrap();
    let settings = StretchSettings {
        iterations: cfg.pilot,
        stretch: cfg.stretch,
        de_fraction: cfg.de_fraction,
        snooker_fraction: cfg.snooker_fraction,
        seed: pilot_seed(cfg.seed),
    };
    let lp = |x: &[f64], floor: f64| post.log_density_above(x, floor);
    let start = post.start_points().unwrap();
    let pilot = run_ensemble(&lp, &start, &settings, &|_, _| {}).unwrap();
    let (_, cov) = pilot_moments(&pilot);
    let d = cov.len();
    let ours = cholesky_lower(&cov).unwrap();
    let m = nalgebra::DMatrix::from_fn(d, d, |i, j| cov[i.max(j)][i.min(j)]);
    let theirs = nalgebra::Cholesky::new(m).unwrap().l();
    let mut differ = 0;
    for i in 0..d {
        for j in 0..=i {
            let e = (ours[i][j] - theirs[(i, j)]).abs();
            assert!(e <= 1e-10 * cov[i][i].sqrt(), "L[{i}][{j}]: {e}");
            differ += usize::from(ours[i][j].to_bits() != theirs[(i, j)].to_bits());
        }
    }
    println!(
        "shipped pilot ({d} x {d}): {differ} of {} entries of L differ from nalgebra's",
        d * (d + 1) / 2
    );
}
