//! Kill tests: `mudpen ensemble` killed with SIGKILL at random moments loses no finished
//! sample and leaves no half-written file, and `--resume` completes the run byte for byte.
//!
//! Each trial runs the CLI with its progress log on stderr at every step
//! (`MUDPEN_PROGRESS_INTERVAL_S=0`): the writer counts a sample done only after its row is
//! written, so the last count printed before the kill is a lower bound of the samples that
//! must be on disk. After the kill:
//! - `ensemble.json` is whole JSON and `summary.json` does not exist;
//! - every complete line of `samples.csv` is the uninterrupted run's line, in order, and so is
//!   every complete line of `samples.pending.csv` (only a final line may be cut);
//! - the samples on disk are at least the count printed;
//! - a rerun without `--resume` is refused with exit code 2, naming `--resume` and `--force`;
//! - `--resume` keeps exactly the samples on disk, computes the rest, and ends with the
//!   uninterrupted run's `samples.csv` and `summary.json`, byte for byte.
//!
//! The kill moments come from a seeded generator (`MUDPEN_KILL_SEED` overrides the seed).
#![cfg(unix)]

use std::collections::BTreeSet;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_mudpen");

fn mudpen(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args).env("MUDPEN_PROGRESS_INTERVAL_S", "0");
    c
}

/// A small xorshift generator for the kill moments: reproducible, seeded.
struct Moments(u64);

impl Moments {
    fn new() -> Self {
        let seed = std::env::var("MUDPEN_KILL_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0x5EED_u64);
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// A uniform number in [a, b).
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        a + (b - a) * (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Runs an ensemble to completion; returns its wall time.
fn run_complete(args: &[&str], out: &Path) -> Duration {
    let t0 = Instant::now();
    let o = mudpen(args)
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    t0.elapsed()
}

/// The complete lines of a file (a cut final line dropped); a missing file has none.
fn complete_lines(path: &Path) -> Vec<String> {
    let text = match std::fs::read(path) {
        Ok(b) => String::from_utf8(b).expect("UTF-8"),
        Err(_) => return Vec::new(),
    };
    let end = text.rfind('\n').map_or(0, |i| i + 1);
    text[..end].lines().map(str::to_owned).collect()
}

/// The last `K/N samples` count in the progress log.
fn last_count(stderr: &str) -> u64 {
    stderr
        .lines()
        .rev()
        .filter_map(|l| l.strip_prefix("mudpen ensemble: "))
        .find_map(|l| l.split('/').next()?.parse().ok())
        .unwrap_or(0)
}

/// One trial: kill the run after `after`, check the files, resume, compare with `reference`.
fn trial(args: &[&str], reference: &Path, out: &Path, after: Duration) {
    let _ = std::fs::remove_dir_all(out);
    let mut child = mudpen(args)
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    std::thread::sleep(after);
    let finished_first = child.try_wait().unwrap().is_some();
    let _ = child.kill(); // SIGKILL
    child.wait().unwrap();
    let printed = last_count(&reader.join().unwrap());
    if finished_first {
        eprintln!("finished before the kill at {after:?}");
        return; // the run beat the kill: nothing to check here
    }

    if out.join("summary.json").exists() {
        // the run finished before the kill, which then hit its shutdown: it is complete
        for f in ["samples.csv", "summary.json"] {
            assert!(
                std::fs::read(out.join(f)).unwrap() == std::fs::read(reference.join(f)).unwrap()
            );
        }
        return;
    }
    let Ok(manifest) = std::fs::read_to_string(out.join("ensemble.json")) else {
        // killed while preparing (a bore's nominal plan): nothing was written
        assert!(!out.join("samples.csv").exists());
        return;
    };
    serde_json::from_str::<serde_json::Value>(&manifest).expect("ensemble.json is whole JSON");
    let want = complete_lines(&reference.join("samples.csv"));
    let rows = complete_lines(&out.join("samples.csv"));
    if rows.is_empty() {
        assert_eq!(printed, 0);
        return; // killed before the header was written: a resume starts afresh
    }
    assert_eq!(
        rows[..],
        want[..rows.len()],
        "samples.csv is not the run's prefix"
    );
    let mut on_disk: BTreeSet<u64> = (0..rows.len() as u64 - 1).collect();
    for line in complete_lines(&out.join("samples.pending.csv")) {
        let k: u64 = line.split(',').next().unwrap().parse().unwrap();
        assert_eq!(line, want[k as usize + 1], "pending row {k} differs");
        on_disk.insert(k);
    }
    let kept = on_disk.len() as u64;
    eprintln!(
        "killed after {after:?}: {printed} reported done, {} in samples.csv, {kept} on disk",
        rows.len() - 1
    );
    assert!(
        kept >= printed,
        "killed after {after:?}: {printed} samples were reported done, {kept} are on disk"
    );

    // an unfinished run is never overwritten silently (a folder with no sample yet holds
    // nothing to lose, and is not refused)
    if kept > 0 {
        let o = mudpen(args)
            .args(["--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{kept} samples on disk");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("--resume") && e.contains("--force"), "{e}");
    }

    let o = mudpen(args)
        .args(["--resume", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = String::from_utf8_lossy(&o.stdout);
    let total = want.len() as u64 - 1;
    let expect = format!(
        "({} computed, {kept} kept from the earlier run",
        total - kept
    );
    assert!(report.contains(&expect), "expected {expect:?} in {report}");
    for f in ["samples.csv", "summary.json"] {
        assert!(
            std::fs::read(out.join(f)).unwrap() == std::fs::read(reference.join(f)).unwrap(),
            "{f} differs from the uninterrupted run (killed after {after:?})"
        );
    }
    assert!(!out.join("samples.pending.csv").exists());
}

/// `trials` kills at moments drawn uniformly in `window` × the uninterrupted run's time.
fn kill_at_random_moments(args: &[&str], trials: usize, window: (f64, f64)) {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference");
    let t = run_complete(args, &reference);
    let mut moments = Moments::new();
    for i in 0..trials {
        let after = t.mul_f64(moments.uniform(window.0, window.1));
        trial(
            args,
            &reference,
            &dir.path().join(format!("trial-{i}")),
            after,
        );
    }
}

#[test]
fn a_killed_stage_ensemble_loses_no_finished_sample() {
    kill_at_random_moments(
        &[
            "ensemble",
            "examples/ensemble-stage.toml",
            "--samples",
            "20000",
            "--seed",
            "3",
            "--threads",
            "2",
        ],
        4,
        (0.05, 0.9),
    );
}

#[test]
fn a_killed_bore_ensemble_loses_no_finished_sample() {
    kill_at_random_moments(
        &[
            "ensemble",
            "examples/ensemble-bore.toml",
            "--samples",
            "4",
            "--seed",
            "1",
            "--threads",
            "2",
        ],
        2,
        (0.2, 0.75),
    );
}
