//! Tests of the survey error model's propagation ([`super::uncertainty`]) and of the
//! separation factor ([`super::separation`]): Monte Carlo of the survey tool against the
//! propagated covariance, hand cases, the derivatives against central differences of
//! minimum curvature, and the invariants.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::f64::consts::FRAC_PI_2;

use super::error_model::{ErrorModel, GlobalDraw};
use super::separation::{clearance_to_point, separation, separation_profile};
use super::uncertainty::{
    along_bore, covariance_at, cross_covariance_m2, propagate, StationCovariance, UncertaintyError,
};
use super::{estimate, survey_points, SurveyTool};
use crate::bore::{BoreStation, StationKind};
use crate::seed::SplitMix64;
use crate::stats::standard_normal;
use crate::survey::{interpolate, minimum_curvature, Position, Station};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// `n` courses of 1 m from MD 0; `shape` gives (inclination, azimuth) at fraction `f`.
fn survey(n: usize, shape: impl Fn(f64) -> (f64, f64)) -> Vec<Station> {
    (0..=n)
        .map(|k| {
            let (inc_rad, azi_rad) = shape(k as f64 / n as f64);
            Station {
                md_m: k as f64,
                inc_rad,
                azi_rad,
            }
        })
        .collect()
}

/// The three bore shapes of the Monte Carlo: straight, building (60° to 110° of inclination,
/// climbing past horizontal) and turning (0° to 60° of azimuth near horizontal).
fn shapes(n: usize) -> [(&'static str, Vec<Station>); 3] {
    [
        ("straight", survey(n, |_| (deg(80.0), deg(30.0)))),
        ("building", survey(n, |f| (deg(60.0 + 50.0 * f), deg(10.0)))),
        ("turning", survey(n, |f| (deg(85.0), deg(60.0 * f)))),
    ]
}

fn random_model() -> ErrorModel {
    ErrorModel {
        inclination_random_rad: deg(0.3),
        azimuth_random_rad: deg(0.8),
        md_random_m: 0.02,
        ..ErrorModel::zero()
    }
}

fn systematic_model() -> ErrorModel {
    ErrorModel {
        inclination_systematic_rad: deg(0.2),
        azimuth_systematic_rad: deg(0.5),
        md_scale_systematic: 2e-3,
        ..ErrorModel::zero()
    }
}

fn mixed_model() -> ErrorModel {
    ErrorModel {
        azimuth_global_rad: deg(0.3),
        ..random_model()
    }
    .with(&systematic_model())
}

impl ErrorModel {
    /// This model plus `other`'s systematic terms (a test helper).
    fn with(self, other: &ErrorModel) -> Self {
        ErrorModel {
            inclination_systematic_rad: other.inclination_systematic_rad,
            azimuth_systematic_rad: other.azimuth_systematic_rad,
            md_scale_systematic: other.md_scale_systematic,
            ..self
        }
    }
}

fn positions(entry: Vector3<f64>, s: &[Station]) -> Vec<Vector3<f64>> {
    minimum_curvature(Position::from(entry), s)
        .unwrap()
        .into_iter()
        .map(Vector3::from)
        .collect()
}

/// Sample covariances (N − 1) of the estimated positions' errors at the stations `at`, over
/// `draws` measured surveys.
fn sample_cov(
    truth: &[Station],
    model: &ErrorModel,
    draws: usize,
    seed: u64,
    at: &[usize],
) -> Vec<Matrix3<f64>> {
    let nominal = positions(Vector3::zeros(), truth);
    let mut rng = SplitMix64(seed);
    let mut n = || standard_normal(&mut rng);
    let mut errors: Vec<Vec<Vector3<f64>>> = vec![Vec::with_capacity(draws); at.len()];
    for _ in 0..draws {
        let g = GlobalDraw::draw(model, &mut n);
        let p = positions(Vector3::zeros(), &model.measure(truth, &g, &mut n));
        for (e, &k) in errors.iter_mut().zip(at) {
            e.push(p[k] - nominal[k]);
        }
    }
    errors.iter().map(|e| covariance(e, e)).collect()
}

/// The sample cross-covariance (N − 1) of two paired lists of vectors.
fn covariance(x: &[Vector3<f64>], y: &[Vector3<f64>]) -> Matrix3<f64> {
    let n = x.len() as f64;
    let mx = x.iter().sum::<Vector3<f64>>() / n;
    let my = y.iter().sum::<Vector3<f64>>() / n;
    x.iter().zip(y).fold(Matrix3::zeros(), |m, (a, b)| {
        m + (a - mx) * (b - my).transpose()
    }) / (n - 1.0)
}

/// Per-element z-scores of a sample (cross-)covariance `s` against the predicted `p`, with the
/// Wishart variance of a Gaussian sample, `Var S_ij = (P_ij² + P_aa,ii P_bb,jj)/N`
/// (`pa`, `pb` the two variables' own covariances; both `p` for an auto-covariance, whose
/// lower triangle repeats the upper and is skipped). Elements whose predicted variance is
/// zero must be zero in the sample too (to 1e-9 of the scale) and give no score.
fn z_scores(
    s: &Matrix3<f64>,
    p: &Matrix3<f64>,
    (pa, pb): (&Matrix3<f64>, &Matrix3<f64>),
    n: usize,
    out: &mut Vec<f64>,
) {
    let auto = std::ptr::eq(pa, p) && std::ptr::eq(pb, p);
    let scale = pa.trace().max(pb.trace()).max(1e-300);
    for i in 0..3 {
        for j in 0..3 {
            if auto && j < i {
                continue;
            }
            let var = (p[(i, j)].powi(2) + pa[(i, i)] * pb[(j, j)]) / n as f64;
            if var <= (1e-12 * scale).powi(2) {
                assert!(s[(i, j)].abs() < 1e-9 * scale, "{i}{j}: {s} vs {p}");
                continue;
            }
            out.push((s[(i, j)] - p[(i, j)]) / var.sqrt());
        }
    }
}

fn mean_square(z: &[f64]) -> f64 {
    z.iter().map(|x| x * x).sum::<f64>() / z.len() as f64
}

fn max_abs(z: &[f64]) -> f64 {
    z.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The test's verdict on a pool of z-scores from independent runs: max |z| < 4.5 and mean
/// z² < 1.8. Each score is N(0, 1) when the prediction is right; the six of one station are
/// correlated (a systematic-only run has as few as three deviates per draw), so the pooled
/// mean's spread is wider than √(2/count), and 1.8 leaves it room. The verdict is only
/// taken on pools of many independent runs.
fn passes(z: &[f64]) -> bool {
    max_abs(z) < 4.5 && mean_square(z) < 1.8
}

/// The Monte Carlo of the survey tool: 2500 measured surveys per case, drawn by
/// [`ErrorModel::measure`] and positioned by minimum curvature; the sample covariance at
/// stations 3, 12 and 30 of a 30-course bore matches the propagated one element by element
/// within its Wishart sampling error, for random-only, systematic-only and mixed (with a
/// global term) models on straight, building and turning bores. The same samples reject a
/// propagated covariance 15 % too large, so the test has the power to see an error of that
/// size.
#[test]
fn monte_carlo_matches_the_propagated_covariance() {
    let draws = 2500;
    let at = [3usize, 12, 30];
    let mut z = Vec::new();
    let mut z_wrong = Vec::new();
    let models = [
        ("random", random_model()),
        ("systematic", systematic_model()),
        ("mixed", mixed_model()),
    ];
    for (mi, (mname, model)) in models.iter().enumerate() {
        for (bi, (bname, truth)) in shapes(30).iter().enumerate() {
            let covs = propagate(Vector3::zeros(), truth, model).unwrap();
            let mut zc = Vec::new();
            for (si, &k) in at.iter().enumerate() {
                // an independent run per station, so that the stations' scores are independent
                let seed = (100 * mi + 10 * bi + si) as u64;
                let s = &sample_cov(truth, model, draws, seed, &[k])[0];
                let p = covs[k].covariance_m2;
                z_scores(s, &p, (&p, &p), draws, &mut zc);
                let wrong = p * 1.15;
                z_scores(s, &wrong, (&wrong, &wrong), draws, &mut z_wrong);
            }
            assert!(max_abs(&zc) < 4.5, "{mname} on {bname}: {zc:?}");
            z.extend(zc);
        }
    }
    println!(
        "{} scores: mean z² {:.3}, max |z| {:.2}; against a 15 % error: mean z² {:.1}",
        z.len(),
        mean_square(&z),
        max_abs(&z),
        mean_square(&z_wrong)
    );
    assert!(passes(&z), "{z:?}");
    assert_eq!(z.len(), 9 * 3 * 6);
    assert!(!passes(&z_wrong), "the test cannot see a 15 % error");
}

/// Global terms correlate two bores of one job: with one [`GlobalDraw`] per job shared by
/// both bores, the sample cross-covariance of their position errors matches
/// [`cross_covariance_m2`], and each bore's own covariance matches its propagation.
#[test]
fn global_terms_correlate_bores() {
    let model = ErrorModel {
        azimuth_global_rad: deg(0.6),
        inclination_global_rad: deg(0.3),
        md_scale_global: 2e-3,
        ..random_model()
    };
    let [(_, a), _, (_, b)] = shapes(30);
    let (ca, cb) = (
        propagate(Vector3::zeros(), &a, &model).unwrap(),
        propagate(Vector3::zeros(), &b, &model).unwrap(),
    );
    let (pa, pb) = (
        positions(Vector3::zeros(), &a),
        positions(Vector3::zeros(), &b),
    );
    let draws = 2500;
    let mut z = Vec::new();
    for (run, k) in [5usize, 10, 20, 30].into_iter().enumerate() {
        let mut rng = SplitMix64(77 + run as u64);
        let mut n = || standard_normal(&mut rng);
        let (mut ea, mut eb) = (Vec::new(), Vec::new());
        for _ in 0..draws {
            let g = GlobalDraw::draw(&model, &mut n);
            let ma = positions(Vector3::zeros(), &model.measure(&a, &g, &mut n));
            let mb = positions(Vector3::zeros(), &model.measure(&b, &g, &mut n));
            ea.push(ma[k] - pa[k]);
            eb.push(mb[k] - pb[k]);
        }
        let (xa, xb) = (&ca[k].covariance_m2, &cb[k].covariance_m2);
        let cross = cross_covariance_m2(&ca[k], &cb[k]);
        assert!(
            cross.norm() > 0.1 * xa.norm(),
            "the global part matters here"
        );
        z_scores(&covariance(&ea, &eb), &cross, (xa, xb), draws, &mut z);
        z_scores(&covariance(&ea, &ea), xa, (xa, xa), draws, &mut z);
        z_scores(&covariance(&eb, &eb), xb, (xb, xb), draws, &mut z);
    }
    println!(
        "{} scores: mean z² {:.3}, max |z| {:.2}",
        z.len(),
        mean_square(&z),
        max_abs(&z)
    );
    assert!(passes(&z), "{z:?}");
    // a bore's own cross-covariance with itself is its global part
    assert!((cross_covariance_m2(&ca[30], &ca[30]) - ca[30].global_m2).norm() < 1e-15);
}

/// Hand cases on a straight horizontal bore heading north, stations Δ apart, entry exact:
/// an azimuth systematic error σ_A gives a lateral (east) σ of σ_A (L − Δ/2) at distance L
/// (→ L σ_A as Δ → 0), an inclination systematic error a vertical σ of σ_I (L − Δ/2), and a
/// depth scale error ε an along-hole σ of ε L exactly.
#[test]
fn systematic_hand_cases() {
    let north = |n: usize, ds: f64| -> Vec<Station> {
        (0..=n)
            .map(|k| Station {
                md_m: k as f64 * ds,
                inc_rad: FRAC_PI_2,
                azi_rad: 0.0,
            })
            .collect()
    };
    let s = deg(0.5);
    let azi = ErrorModel {
        azimuth_systematic_rad: s,
        ..ErrorModel::zero()
    };
    let inc = ErrorModel {
        inclination_systematic_rad: s,
        ..ErrorModel::zero()
    };
    let scale = ErrorModel {
        md_scale_systematic: 1e-3,
        ..ErrorModel::zero()
    };
    let ca = propagate(Vector3::zeros(), &north(100, 1.0), &azi).unwrap();
    let ci = propagate(Vector3::zeros(), &north(100, 1.0), &inc).unwrap();
    let cs = propagate(Vector3::zeros(), &north(100, 1.0), &scale).unwrap();
    for k in 1..=100 {
        let l = k as f64;
        let want = s * (l - 0.5);
        let [n, e, d] = ca[k].sd_m();
        assert!(
            (e - want).abs() < 1e-12 * want && n < 1e-12 && d < 1e-12,
            "{k}"
        );
        let [n, e, d] = ci[k].sd_m();
        assert!(
            (d - want).abs() < 1e-12 * want && n < 1e-12 && e < 1e-12,
            "{k}"
        );
        let [n, e, d] = cs[k].sd_m();
        assert!(
            (n - 1e-3 * l).abs() < 1e-12 * l && e < 1e-15 && d < 1e-15,
            "{k}"
        );
    }
    // fine stations: 10 m at 1 cm, σ within 0.05 % of L·σ_A
    let fine = propagate(Vector3::zeros(), &north(1000, 0.01), &azi).unwrap();
    let e = fine[1000].sd_m()[1];
    assert!((e / (10.0 * s) - 1.0).abs() < 5.1e-4, "{e}");
}

/// The random part grows like √n at a fixed spacing and the systematic like n: on a
/// straight horizontal bore the lateral variance of an azimuth error at station n is
/// σ²Δ²(n − 3/4) (random: n − 1 full courses and half of the last, in squares) and
/// σ²Δ²(n − 1/2)² (systematic).
#[test]
fn random_grows_as_root_n_and_systematic_as_n() {
    let s = deg(0.5);
    let truth = survey(640, |_| (FRAC_PI_2, 0.0));
    let random = ErrorModel {
        azimuth_random_rad: s,
        ..ErrorModel::zero()
    };
    let sys = ErrorModel {
        azimuth_systematic_rad: s,
        ..ErrorModel::zero()
    };
    let cr = propagate(Vector3::zeros(), &truth, &random).unwrap();
    let cs = propagate(Vector3::zeros(), &truth, &sys).unwrap();
    for n in [10usize, 40, 160, 640] {
        let vr = cr[n].covariance_m2[(1, 1)];
        assert!(
            (vr / (s * s * (n as f64 - 0.75)) - 1.0).abs() < 1e-12,
            "{n}"
        );
        let vs = cs[n].covariance_m2[(1, 1)];
        assert!(
            (vs / (s * (n as f64 - 0.5)).powi(2) - 1.0).abs() < 1e-12,
            "{n}"
        );
    }
    let ratio = |c: &[StationCovariance]| c[640].sd_m()[1] / c[160].sd_m()[1];
    assert!((ratio(&cr) - 2.0).abs() < 0.01, "{}", ratio(&cr));
    assert!((ratio(&cs) - 4.0).abs() < 0.01, "{}", ratio(&cs));
}

/// A curvy survey with every kind of course: curved in both angles, one zero-course kink.
fn curvy(kink: bool) -> Vec<Station> {
    let mut s = survey(24, |f| {
        (deg(70.0 + 30.0 * (3.0 * f).sin()), deg(20.0 + 40.0 * f * f))
    });
    if kink {
        let mut k = s[10];
        k.inc_rad += deg(4.0);
        k.azi_rad -= deg(3.0);
        s.insert(11, k);
    }
    s
}

/// Positions after perturbing the survey by `f` (station index, station) → new station.
fn perturbed(s: &[Station], f: impl Fn(usize, &mut Station)) -> Vec<Vector3<f64>> {
    let mut w = s.to_vec();
    for (j, x) in w.iter_mut().enumerate().skip(1) {
        f(j, x);
    }
    positions(Vector3::zeros(), &w)
}

/// The analytic derivatives against central differences of
/// [`crate::survey::minimum_curvature`]: for each quantity, the random covariance is the sum
/// over stations of the finite-difference Jacobian's outer products, and the systematic one
/// the outer product of the Jacobian of a common shift. The kinked survey checks the angles
/// (an MD shift of one station of a zero course would reverse it).
#[test]
fn derivatives_match_central_differences() {
    let h = 1e-6;
    type Shift = fn(&mut Station, f64, f64);
    let quantities: [(&str, Shift, bool); 4] = [
        ("inc", |s, _, d| s.inc_rad += d, true),
        ("azi", |s, _, d| s.azi_rad += d, true),
        ("md", |s, _, d| s.md_m += d, false),
        ("scale", |s, md0, d| s.md_m += d * (s.md_m - md0), false),
    ];
    for kink in [false, true] {
        let truth = curvy(kink);
        let n = truth.len();
        for (qi, (name, shift, angle)) in quantities.iter().enumerate() {
            if kink && !angle {
                continue;
            }
            let mut random = ErrorModel::zero();
            let mut sys = ErrorModel::zero();
            let key = ["inclination", "azimuth", "md", "md_scale"][qi];
            let unit = if *angle { "_deg" } else { "_m" };
            if qi < 3 {
                random
                    .set("e", &format!("{key}_random{unit}"), 1.0)
                    .unwrap();
            }
            if qi != 2 {
                let k = if qi == 3 {
                    "md_scale_systematic".to_string()
                } else {
                    format!("{key}_systematic{unit}")
                };
                sys.set("e", &k, 1.0).unwrap();
            }
            let per_unit = if *angle { deg(1.0) } else { 1.0 };
            let md0 = truth[0].md_m;
            // systematic: every station shifted together
            let plus = perturbed(&truth, |_, s| shift(s, md0, h * per_unit));
            let minus = perturbed(&truth, |_, s| shift(s, md0, -h * per_unit));
            let cs = propagate(Vector3::zeros(), &truth, &sys).unwrap();
            // random: one station at a time, Σ_j J_j J_jᵀ
            let mut fd_random = vec![Matrix3::zeros(); n];
            for j in 1..n {
                let p = perturbed(&truth, |i, s| {
                    if i == j {
                        shift(s, md0, h * per_unit)
                    }
                });
                let m = perturbed(&truth, |i, s| {
                    if i == j {
                        shift(s, md0, -h * per_unit)
                    }
                });
                for k in j..n {
                    let d = (p[k] - m[k]) / (2.0 * h);
                    fd_random[k] += d * d.transpose();
                }
            }
            let cr = propagate(Vector3::zeros(), &truth, &random).unwrap();
            for k in 0..n {
                let d = (plus[k] - minus[k]) / (2.0 * h);
                if qi != 2 {
                    let fd = d * d.transpose();
                    let err = (cs[k].covariance_m2 - fd).norm();
                    assert!(err < 1e-7 * (1.0 + fd.norm()), "{name} sys {k}: {err}");
                }
                if qi < 3 {
                    let err = (cr[k].covariance_m2 - fd_random[k]).norm();
                    assert!(
                        err < 1e-7 * (1.0 + fd_random[k].norm()),
                        "{name} random {k} (kink {kink}): {err}"
                    );
                }
            }
        }
    }
}

/// The tool's own model gives [`estimate`]'s covariance at the last station (its
/// finite-difference Jacobian of the end position), for the angle terms.
#[test]
fn agrees_with_estimate() {
    let tool = SurveyTool::default();
    for (_, s) in shapes(30) {
        let e = estimate(Vector3::zeros(), &s, &tool).unwrap();
        let c = propagate(Vector3::zeros(), &s, &ErrorModel::from_tool(&tool)).unwrap();
        let last = &c[30].covariance_m2;
        assert!((last - e.position_cov_m2).norm() < 1e-6 * last.norm());
        assert!((c[30].position_m - e.position_m).norm() < 1e-12);
    }
}

/// Invariants on seeded random bores: every covariance symmetric and positive
/// semi-definite, the parts summing to the total; the zero model gives exactly zero; the
/// entry is exact.
#[test]
fn covariances_are_symmetric_psd_and_zero_without_errors() {
    let mut rng = SplitMix64(5);
    let mut n = || standard_normal(&mut rng);
    for _ in 0..20 {
        let (i0, a0, di, da) = (1.0 + 0.3 * n(), 3.0 * n(), 0.05 * n(), 0.05 * n());
        let truth = survey(40, |f| {
            ((i0 + 40.0 * di * f).clamp(0.1, 3.0), a0 + 40.0 * da * f)
        });
        let c = propagate(Vector3::zeros(), &truth, &mixed_model()).unwrap();
        assert_eq!(c[0].covariance_m2, Matrix3::zeros());
        for x in &c {
            let m = &x.covariance_m2;
            assert_eq!(*m, m.transpose());
            let ev = SymmetricEigen::new(*m).eigenvalues;
            assert!(ev.min() >= -1e-12 * m.trace().max(1e-30), "{ev}");
            assert!((x.random_m2 + x.systematic_m2 + x.global_m2 - m).norm() <= 1e-15 * m.norm());
        }
        let zero = propagate(Vector3::zeros(), &truth, &ErrorModel::zero()).unwrap();
        assert!(zero.iter().all(|x| x.covariance_m2 == Matrix3::zeros()));
    }
}

#[test]
fn bad_inputs_are_errors() {
    let truth = survey(5, |_| (1.0, 0.0));
    let bad = ErrorModel {
        md_random_m: f64::NAN,
        ..ErrorModel::default()
    };
    let e = propagate(Vector3::zeros(), &truth, &bad).unwrap_err();
    assert!(matches!(&e, UncertaintyError::Model(p) if p.name == "survey_error.md_random_m"));
    let mut back = truth.clone();
    back[3].md_m = 1.0;
    let e = propagate(Vector3::zeros(), &back, &ErrorModel::default()).unwrap_err();
    assert!(matches!(e, UncertaintyError::Survey(_)));
    let mut rev = truth.clone();
    rev[3].inc_rad = std::f64::consts::PI - 1.0;
    rev[3].azi_rad = std::f64::consts::PI;
    let e = propagate(Vector3::zeros(), &rev, &ErrorModel::default()).unwrap_err();
    assert!(
        matches!(e, UncertaintyError::Reversal { index: 3, .. }),
        "{e}"
    );
    assert!(propagate(Vector3::zeros(), &[], &ErrorModel::default())
        .unwrap()
        .is_empty());
}

/// Between stations: the station itself at its MD, the mean of the two covariances midway,
/// the position on the minimum-curvature arc, and clamping outside the survey.
#[test]
fn interpolation_between_stations() {
    let truth = curvy(true);
    let c = propagate(Vector3::zeros(), &truth, &mixed_model()).unwrap();
    assert_eq!(covariance_at(&c, truth[5].md_m).unwrap(), c[5]);
    let mid = covariance_at(&c, 5.5).unwrap();
    let mean = (c[5].covariance_m2 + c[6].covariance_m2) / 2.0;
    assert!((mid.covariance_m2 - mean).norm() < 1e-15 * mean.norm());
    let (p, s) = interpolate(
        (&truth[5], &Position::from(c[5].position_m)),
        &truth[6],
        5.5,
    );
    assert!((mid.position_m - Vector3::from(p)).norm() < 1e-12);
    assert_eq!(mid.station, s);
    // the kink: two stations at MD 10, the later one is returned
    assert_eq!(covariance_at(&c, 10.0).unwrap(), c[11]);
    assert_eq!(covariance_at(&c, -3.0).unwrap(), c[0]);
    assert_eq!(covariance_at(&c, 99.0).unwrap(), *c.last().unwrap());
    assert_eq!(covariance_at(&c, f64::NAN).unwrap(), c[0]);
    assert_eq!(covariance_at(&[], 1.0), None);
}

/// A dense simulated bore (0.25 m stations): [`along_bore`] gives one covariance per bore
/// station, the bore's positions, and at the tool's survey stations exactly the propagated
/// survey's covariances.
#[test]
fn along_a_bore() {
    let dense = survey(160, |f| (deg(70.0 + 25.0 * f), deg(15.0 * f)))
        .into_iter()
        .map(|s| Station {
            md_m: s.md_m * 0.25,
            ..s
        })
        .collect::<Vec<_>>();
    let pos = positions(Vector3::new(1.0, 2.0, 3.0), &dense);
    let bore: Vec<BoreStation> = dense
        .iter()
        .zip(&pos)
        .enumerate()
        .map(|(i, (s, p))| {
            let t = crate::survey::tangent(s.inc_rad, s.azi_rad);
            BoreStation {
                md_m: s.md_m,
                position_m: *p,
                tangent: t,
                axis: t,
                stage: 0,
                toolface_rad: None,
                kind: if i == 0 {
                    StationKind::Entry
                } else {
                    StationKind::Drill
                },
            }
        })
        .collect();
    let tool = SurveyTool::default();
    let model = mixed_model();
    let along = along_bore(&bore, &tool, &model).unwrap();
    assert_eq!(along.len(), bore.len());
    let points = survey_points(&bore, &tool);
    assert_eq!(points.len(), 41);
    let survey = propagate(bore[0].position_m, &points, &model).unwrap();
    for (i, b) in bore.iter().enumerate() {
        assert_eq!(along[i].position_m, b.position_m);
        if i % 4 == 0 {
            let c = &survey[i / 4];
            assert!(
                (along[i].covariance_m2 - c.covariance_m2).norm() <= 1e-15 * c.covariance_m2.norm()
            );
        }
    }
    assert!(along_bore(&[], &tool, &model).unwrap().is_empty());
}

/// A bore heading north (`east_m` offset, depth `tvd_m`) or east (`north_m` offset), 100 m
/// at 1 m, propagated from its entry.
fn line(entry: Vector3<f64>, azi: f64, model: &ErrorModel) -> Vec<StationCovariance> {
    propagate(entry, &survey(100, |_| (FRAC_PI_2, azi)), model).unwrap()
}

/// Hand cases of the separation factor. Bore A runs north at depth 5; bore B runs east at
/// depth 3, crossing over A's station 50. The closest approach is 2 m, vertical, between the
/// two 50th stations, where each bore's vertical σ is σ_I · 49.5 (the azimuth errors are
/// horizontal and do not enter): SF = 2 / (2·2·σ_I·49.5). A fixed point 3 m under A's
/// station 50 has SF = 3 / (2·σ_I·49.5). Two parallel bores 10 m apart are closest at
/// their exact entries (SF = ∞) and have their least SF at the far end. Bores that meet
/// have SF 0.
#[test]
fn separation_factor_hand_cases() {
    let si = deg(0.2);
    let model = ErrorModel {
        inclination_systematic_rad: si,
        azimuth_systematic_rad: deg(0.5),
        ..ErrorModel::zero()
    };
    let a = line(Vector3::new(0.0, 0.0, 5.0), 0.0, &model);
    let b = line(Vector3::new(50.0, -50.0, 3.0), FRAC_PI_2, &model);
    let sep = separation(&a, &b).unwrap();
    let c = sep.closest;
    assert!((c.distance_m - 2.0).abs() < 1e-9);
    assert!((c.a.point_m - Vector3::new(50.0, 0.0, 5.0)).norm() < 1e-9);
    assert!((c.b.point_m - Vector3::new(50.0, 0.0, 3.0)).norm() < 1e-9);
    assert!((c.a.md_m - 50.0).abs() < 1e-9 && (c.b.md_m - 50.0).abs() < 1e-9);
    assert!((c.direction - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    let r = 2.0 * si * 49.5;
    assert!((c.a.radius_m - r).abs() < 1e-9 * r && (c.b.radius_m - r).abs() < 1e-9 * r);
    assert!((c.separation_factor - 2.0 / (2.0 * r)).abs() < 1e-9);
    assert!(sep.least_factor.separation_factor <= c.separation_factor);

    let p = clearance_to_point(&a, &Vector3::new(50.0, 0.0, 8.0))
        .unwrap()
        .closest;
    assert!((p.distance_m - 3.0).abs() < 1e-9 && p.b.radius_m == 0.0);
    assert!((p.separation_factor - 3.0 / r).abs() < 1e-9);

    let par = separation(&a, &line(Vector3::new(0.0, 10.0, 5.0), 0.0, &model)).unwrap();
    assert_eq!(par.closest.separation_factor, f64::INFINITY);
    assert_eq!(par.closest.a.segment, 0);
    let rl = 2.0 * deg(0.5) * 99.5;
    assert!((par.least_factor.separation_factor - 10.0 / (2.0 * rl)).abs() < 1e-9);
    assert_eq!(par.least_factor.a.segment, 99);

    let meet = separation(&a, &line(Vector3::new(50.0, -50.0, 5.0), FRAC_PI_2, &model)).unwrap();
    assert!(meet.closest.distance_m < 1e-9 && meet.closest.separation_factor == 0.0);
    assert!(!meet.closest.separation_factor.is_nan());

    let prof = separation_profile(&a, &b);
    assert_eq!(prof.len(), 100);
    let least = prof
        .iter()
        .map(|x| x.distance_m)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(least, c.distance_m);
    assert!(prof.iter().all(|x| x.b.segment < 100));
    assert_eq!(separation(&a, &[]), None);
}
