//! Tests of the ensemble and merge commands.

use super::store::{Layout, Manifest};
use super::summary::{summarise_with, BLOCK_BYTES};
use super::*;
use mudpen_core::ensemble::sample_seed;
use mudpen_core::stats::{standard_normal, unit_f64, Moments};
use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn normal_draws_have_the_right_moments() {
    let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(3, 0));
    let mut m = Moments::default();
    for _ in 0..200_000 {
        m.push(standard_normal(&mut rng));
    }
    assert!(m.mean().unwrap().abs() < 0.01);
    assert!((m.sd().unwrap() - 1.0).abs() < 0.01);
}

#[test]
fn sanitized_errors_are_one_field() {
    assert_eq!(sanitize("a, \"b\"\nc"), "a; 'b' c");
    assert_eq!(sanitize(""), "error");
}

/// The summary passes cut the file into blocks: with blocks of a few rows, at 1 and 3
/// threads, the summary is the same bytes, and its counts, extremes and quantiles equal
/// those of one block (the mean and sd to rounding: the blocks are merged pairwise).
#[test]
fn summary_blocks_do_not_depend_on_threads() {
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout {
        kind: "stage".into(),
        inputs: vec!["bit.k3_n_m".into()],
        closed_loop: false,
        learning: false,
        oracle: false,
        wires: vec![],
    };
    let m = Manifest {
        format: FORMAT.into(),
        kind: "stage".into(),
        title: None,
        seed: 1,
        samples: 3000,
        shard: None,
        first_sample: 0,
        end_sample: 3000,
        fingerprint: "0".into(),
        inputs: layout.inputs.clone(),
        closed_loop: false,
        learning: false,
        oracle: false,
        wires: vec![],
        columns: layout.columns(),
        context: serde_json::json!({}),
    };
    std::fs::write(dir.path().join(MANIFEST_JSON), m.bytes().unwrap()).unwrap();
    let mut text = format!("{}\n", layout.header());
    let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(9, 9));
    for i in 0..3000u64 {
        let mut row = i.to_string();
        push_num(&mut row, 1e4 * (1.0 + unit_f64(rng.next_u64())));
        for (k, _) in STAGE_OUTCOMES.iter().enumerate() {
            row.push(',');
            if k != 9 || i % 3 != 0 {
                push_bare(&mut row, standard_normal(&mut rng).exp());
            }
        }
        row.push_str(if i % 7 == 0 {
            ",time_limit,"
        } else {
            ",equilibrium,"
        });
        if i % 11 == 5 {
            row.push_str("boom");
        }
        text.push_str(&row);
        text.push('\n');
    }
    std::fs::write(dir.path().join(SAMPLES_CSV), &text).unwrap();
    let run = |threads: usize, block: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| summarise_with(dir.path(), block)).unwrap();
        std::fs::read(dir.path().join(SUMMARY_JSON)).unwrap()
    };
    let small = run(1, 2000);
    assert_eq!(small, run(3, 2000));
    let one: serde_json::Value = serde_json::from_slice(&run(2, BLOCK_BYTES)).unwrap();
    let small: serde_json::Value = serde_json::from_slice(&small).unwrap();
    assert_eq!(small["failed"], 273);
    assert_eq!(small["first_failure"]["sample"], 5);
    assert_eq!(small["end_reason"], one["end_reason"]);
    for (k, a) in small["outcomes"].as_object().unwrap() {
        let b = &one["outcomes"][k];
        for q in ["count", "min", "max", "p05", "p25", "p50", "p75", "p95"] {
            assert_eq!(a[q], b[q], "{k} {q}");
        }
        for q in ["mean", "sd"] {
            let (x, y) = (a[q].as_f64().unwrap(), b[q].as_f64().unwrap());
            assert!((x - y).abs() <= 1e-12 * y.abs(), "{k} {q}: {x} vs {y}");
        }
    }
    // a shuffled row is caught wherever the cut falls
    let bad = text.replacen("\n1500,", "\n1499,", 1);
    std::fs::write(dir.path().join(SAMPLES_CSV), bad).unwrap();
    assert!(summarise_with(dir.path(), 2000).is_err());
    assert!(summarise_with(dir.path(), BLOCK_BYTES).is_err());
}

#[test]
fn fnv_reference_values() {
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
}

/// A job ensemble's summary from a synthetic `samples.csv` whose counts are known: P(all) per
/// policy with the Wilson interval, each wire's rate, the mean re-drills, and McNemar's test
/// on the discordant samples; with blocks of a few rows, the same bytes on 1 and 3 threads.
#[test]
fn the_job_summary_counts_what_the_rows_say() {
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout {
        kind: "job".into(),
        inputs: vec!["seabed.layers[0].cohesion_pa".into()],
        closed_loop: true,
        learning: true,
        oracle: true,
        wires: vec!["a".into(), "b".into()],
    };
    let n = 40u64;
    let m = Manifest {
        format: FORMAT.into(),
        kind: "job".into(),
        title: None,
        seed: 1,
        samples: n,
        shard: None,
        first_sample: 0,
        end_sample: n,
        fingerprint: "0".into(),
        inputs: layout.inputs.clone(),
        closed_loop: true,
        learning: true,
        oracle: true,
        wires: layout.wires.clone(),
        columns: layout.columns(),
        context: serde_json::json!({}),
    };
    std::fs::write(dir.path().join(MANIFEST_JSON), m.bytes().unwrap()).unwrap();
    // sample i: wire a always threads; b threads closed when i % 4 != 0 and with learning
    // when i % 5 != 0; the oracle threads both; closed re-drills i % 3
    let mut text = format!("{}\n", layout.header());
    let (mut closed_only, mut learn_only, mut redrills) = (0u64, 0u64, 0u64);
    for i in 0..n {
        let (cb, lb) = (i % 4 != 0, i % 5 != 0);
        closed_only += u64::from(cb && !lb);
        learn_only += u64::from(lb && !cb);
        redrills += i % 3;
        let f = |b: bool| u8::from(b);
        text += &format!(
            "{i},{},{},{},{},1,{},{},{},0,1,{},1,2,1,1,\n",
            15000 + i,
            f(cb),
            1 + f(cb),
            i % 3,
            f(cb),
            f(lb),
            1 + f(lb),
            f(lb)
        );
    }
    std::fs::write(dir.path().join(SAMPLES_CSV), &text).unwrap();
    let (s, failed) = summarise_with(dir.path(), BLOCK_BYTES).unwrap();
    assert_eq!(failed, 0);
    let closed = &s["closed_loop"];
    assert_eq!(closed["successes"], 30, "{closed}");
    assert_eq!(s["closed_loop_learning"]["successes"], 32);
    assert_eq!(s["oracle"]["successes"], 40);
    assert!(s.get("open_loop").is_none());
    let job = &s["job"];
    assert_eq!(job["wires"]["a"]["closed"]["successes"], 40);
    assert_eq!(job["wires"]["b"]["learn"]["successes"], 32);
    let mean = job["expected_redrills"]["closed"].as_f64().unwrap();
    assert!((mean - redrills as f64 / n as f64).abs() < 1e-12);
    let p = &job["learning_across_wires"];
    assert_eq!(p["closed_only"], closed_only);
    assert_eq!(p["learn_only"], learn_only);
    let want = mudpen_core::stats::mcnemar_exact_p(closed_only, learn_only);
    assert_eq!(p["mcnemar_p"].as_f64().unwrap(), want);
    let at = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| summarise_with(dir.path(), 64)).unwrap();
        std::fs::read(dir.path().join(SUMMARY_JSON)).unwrap()
    };
    assert!(at(1) == at(3), "the summary depends on the thread count");
}
