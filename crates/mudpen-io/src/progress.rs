//! Progress of the long operations (`paper`, `calibrate`, `ensemble`), through a front end's
//! view on a terminal or as log lines.
//!
//! The library draws no bars itself: a front end that can (the `mudpen` binary, with
//! indicatif) installs a [`ViewFactory`] once with [`install_view`], and on a terminal
//! [`Progress`] reports through the [`ProgressView`] it makes. When stderr is not a terminal
//! (a batch job, a pipe, CI), or no view is installed, a bar would draw nothing until the end,
//! so it prints a plain log line instead, at most every [`Progress::DEFAULT_INTERVAL`] (the
//! `MUDPEN_PROGRESS_INTERVAL_S` environment variable overrides it):
//!
//! ```text
//! mudpen ensemble: 41000/100000 samples (41.0 %), 2480 samples/s, elapsed 16.5 s, eta 24 s
//! ```
//!
//! A run shorter than one interval prints nothing. Rates are given to three significant
//! digits ([`rate`]; the binary's bar uses it too). A bar's hidden draw target has no periodic
//! fallback, so the log mode is written here; it is a few lines.

use std::io::{IsTerminal, Write};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// What a front end draws progress on (a terminal bar). Called from several threads.
pub trait ProgressView: Send + Sync {
    /// Sets the number of items done.
    fn set_position(&self, pos: u64);
    /// Sets the number of items done before this run started; the rate counts only the rest.
    fn resume_at(&self, pos: u64);
    /// Adds `n` items done.
    fn inc(&self, n: u64);
    /// Sets the text shown after the counts.
    fn set_message(&self, msg: String);
    /// Ends the report (clears the bar).
    fn finish(&self);
}

/// Makes a view for `len` items of `unit` under `label`.
pub type ViewFactory = fn(label: &str, unit: &str, len: u64) -> Box<dyn ProgressView>;

static VIEW: OnceLock<ViewFactory> = OnceLock::new();

/// Installs the front end's view, used by every later [`Progress::new`] when stderr is a
/// terminal. The first installation wins; returns whether this one did.
pub fn install_view(factory: ViewFactory) -> bool {
    VIEW.set(factory).is_ok()
}

/// A progress reporter: a bar on a terminal, log lines elsewhere, or nothing. Shared by
/// reference between threads (`&Progress` is `Send`).
pub struct Progress {
    inner: Inner,
}

enum Inner {
    Off,
    View(Box<dyn ProgressView>),
    Log(Mutex<LogState>),
}

struct LogState {
    label: String,
    unit: String,
    len: u64,
    pos: u64,
    /// Items done before this run (a resume's kept rows): not counted in the rate.
    base: u64,
    message: String,
    started: Instant,
    last: Instant,
    interval: Duration,
    printed: bool,
    sink: Box<dyn Write + Send>,
}

impl Progress {
    /// The least time between two log lines when stderr is not a terminal.
    pub const DEFAULT_INTERVAL: Duration = Duration::from_secs(5);

    /// A reporter for `len` items of `unit` (e.g. "samples") under `label` (e.g. "mudpen
    /// ensemble"). With `enabled` false it reports nothing; otherwise the installed view when
    /// stderr is a terminal (see [`install_view`]), log lines to stderr when it is not.
    pub fn new(enabled: bool, label: &str, unit: &str, len: u64) -> Self {
        if !enabled {
            return Self { inner: Inner::Off };
        }
        if let (true, Some(make)) = (std::io::stderr().is_terminal(), VIEW.get()) {
            return Self {
                inner: Inner::View(make(label, unit, len)),
            };
        }
        let interval = std::env::var("MUDPEN_PROGRESS_INTERVAL_S")
            .ok()
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map_or(Self::DEFAULT_INTERVAL, Duration::from_secs_f64);
        Self::log(label, unit, len, interval, Box::new(std::io::stderr()))
    }

    /// A reporter that writes log lines to `sink`, at most one per `interval` (and a last one
    /// from [`finish`](Self::finish) if any was written).
    pub fn log(
        label: &str,
        unit: &str,
        len: u64,
        interval: Duration,
        sink: Box<dyn Write + Send>,
    ) -> Self {
        let now = Instant::now();
        Self {
            inner: Inner::Log(Mutex::new(LogState {
                label: label.into(),
                unit: unit.into(),
                len,
                pos: 0,
                base: 0,
                message: String::new(),
                started: now,
                last: now,
                interval,
                printed: false,
                sink,
            })),
        }
    }

    /// Sets the number of items done.
    pub fn set_position(&self, pos: u64) {
        match &self.inner {
            Inner::Off => {}
            Inner::View(b) => b.set_position(pos),
            Inner::Log(m) => {
                if let Ok(mut s) = m.lock() {
                    s.pos = pos;
                    s.maybe_print();
                }
            }
        }
    }

    /// Sets the number of items done before this run started (e.g. the rows a resume keeps):
    /// the position starts there, and the rate and the eta count only the items after it.
    pub fn resume_at(&self, pos: u64) {
        match &self.inner {
            Inner::Off => {}
            Inner::View(b) => b.resume_at(pos),
            Inner::Log(m) => {
                if let Ok(mut s) = m.lock() {
                    s.pos = pos;
                    s.base = pos;
                }
            }
        }
    }

    /// Adds `n` items done.
    pub fn inc(&self, n: u64) {
        match &self.inner {
            Inner::Off => {}
            Inner::View(b) => b.inc(n),
            Inner::Log(m) => {
                if let Ok(mut s) = m.lock() {
                    s.pos = s.pos.saturating_add(n);
                    s.maybe_print();
                }
            }
        }
    }

    /// Sets the text shown after the counts (e.g. the case that finished, the best cost).
    pub fn set_message(&self, msg: impl Into<String>) {
        let msg = msg.into();
        match &self.inner {
            Inner::Off => {}
            Inner::View(b) => b.set_message(msg),
            Inner::Log(m) => {
                if let Ok(mut s) = m.lock() {
                    s.message = msg;
                }
            }
        }
    }

    /// Ends the report: clears the bar, or writes a last log line if any was written.
    pub fn finish(&self) {
        match &self.inner {
            Inner::Off => {}
            Inner::View(b) => b.finish(),
            Inner::Log(m) => {
                if let Ok(mut s) = m.lock() {
                    if s.printed {
                        s.print();
                    }
                }
            }
        }
    }
}

impl LogState {
    fn maybe_print(&mut self) {
        if self.last.elapsed() >= self.interval {
            self.print();
        }
    }

    fn print(&mut self) {
        let elapsed = self.started.elapsed().as_secs_f64();
        let per_s = if elapsed > 0.0 {
            self.pos.saturating_sub(self.base) as f64 / elapsed
        } else {
            0.0
        };
        let line = log_line(
            &self.label,
            &self.unit,
            self.pos,
            self.len,
            elapsed,
            per_s,
            &self.message,
        );
        // progress is best effort: a closed stderr must not fail the run
        let _ = writeln!(self.sink, "{line}");
        let _ = self.sink.flush();
        self.last = Instant::now();
        self.printed = true;
    }
}

/// One log line: `LABEL: POS/LEN UNIT (PCT %), RATE, elapsed E s, eta T s[, MSG]`.
fn log_line(
    label: &str,
    unit: &str,
    pos: u64,
    len: u64,
    elapsed_s: f64,
    per_s: f64,
    message: &str,
) -> String {
    let mut line = format!("{label}: {pos}/{len} {unit}");
    if len > 0 {
        line.push_str(&format!(
            " ({:.1} %)",
            100.0 * pos.min(len) as f64 / len as f64
        ));
    }
    line.push_str(&format!(
        ", {}, elapsed {elapsed_s:.1} s",
        rate(per_s, unit)
    ));
    if per_s > 0.0 && pos < len {
        line.push_str(&format!(", eta {}", duration((len - pos) as f64 / per_s)));
    }
    if !message.is_empty() {
        line.push_str(", ");
        line.push_str(message);
    }
    line
}

/// A rate to three significant digits: `2480 samples/s`, `1.25 cases/s`, `0.0412 samples/s`.
pub fn rate(per_s: f64, unit: &str) -> String {
    if !(per_s.is_finite() && per_s > 0.0) {
        return format!("0 {unit}/s");
    }
    let mag = per_s.log10().floor() as i32;
    let decimals = (2 - mag).max(0) as usize;
    format!("{per_s:.decimals$} {unit}/s")
}

/// A duration in seconds as `42 s`, `3 min 20 s` or `2 h 05 min`.
fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..=99 => format!("{s} s"),
        100..=5999 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A sink the test can read back.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn rates_have_three_significant_digits() {
        assert_eq!(rate(1.254_9, "cases"), "1.25 cases/s");
        assert_eq!(rate(2480.4, "samples"), "2480 samples/s");
        assert_eq!(rate(12.345, "samples"), "12.3 samples/s");
        assert_eq!(rate(0.041_23, "samples"), "0.0412 samples/s");
        assert_eq!(rate(0.0, "samples"), "0 samples/s");
        assert_eq!(rate(f64::NAN, "samples"), "0 samples/s");
    }

    #[test]
    fn durations_read_naturally() {
        assert_eq!(duration(41.6), "42 s");
        assert_eq!(duration(200.0), "3 min 20 s");
        assert_eq!(duration(7500.0), "2 h 05 min");
    }

    #[test]
    fn a_log_line_has_the_count_the_rate_and_the_eta() {
        let l = log_line(
            "mudpen ensemble",
            "samples",
            41_000,
            100_000,
            16.5,
            2480.0,
            "",
        );
        assert_eq!(
            l,
            "mudpen ensemble: 41000/100000 samples (41.0 %), 2480 samples/s, elapsed 16.5 s, \
             eta 24 s"
        );
        let done = log_line("mudpen paper", "cases", 19, 19, 2.0, 9.5, "F/area=0.05");
        assert_eq!(
            done,
            "mudpen paper: 19/19 cases (100.0 %), 9.50 cases/s, elapsed 2.0 s, F/area=0.05"
        );
    }

    #[test]
    fn log_mode_prints_every_interval_and_a_last_line() {
        let sink = Shared::default();
        let p = Progress::log("t", "items", 10, Duration::ZERO, Box::new(sink.clone()));
        for _ in 0..10 {
            p.inc(1);
        }
        p.finish();
        let text = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 11, "{text}");
        assert!(lines[0].starts_with("t: 1/10 items (10.0 %)"), "{text}");
        assert!(lines[10].starts_with("t: 10/10 items (100.0 %)"), "{text}");
    }

    #[test]
    fn a_run_shorter_than_the_interval_prints_nothing() {
        let sink = Shared::default();
        let p = Progress::log(
            "t",
            "items",
            3,
            Duration::from_secs(3600),
            Box::new(sink.clone()),
        );
        p.inc(3);
        p.finish();
        assert!(sink.0.lock().unwrap().is_empty());
    }

    #[test]
    fn disabled_progress_is_off_and_is_shareable() {
        fn is_sync<T: Sync>(_: &T) {}
        let p = Progress::new(false, "t", "items", 3);
        is_sync(&p);
        assert!(
            matches!(p.inner, Inner::Off),
            "disabled progress must draw nothing"
        );
        p.inc(1);
        p.set_message("x");
        p.finish();
    }

    /// After a resume the rate counts only this run's items, not the rows kept.
    #[test]
    fn the_rate_after_a_resume_counts_only_this_runs_items() {
        let sink = Shared::default();
        let p = Progress::log("t", "items", 100, Duration::ZERO, Box::new(sink.clone()));
        p.resume_at(90);
        std::thread::sleep(Duration::from_millis(200));
        p.inc(1);
        let text = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert!(text.starts_with("t: 91/100 items (91.0 %), "), "{text}");
        let rate: f64 = text
            .split(", ")
            .nth(1)
            .and_then(|r| r.strip_suffix(" items/s"))
            .and_then(|r| r.parse().ok())
            .unwrap_or_else(|| panic!("no rate in {text}"));
        // one item in at least 0.2 s: at most 5 items/s (91 items would give 455)
        assert!(rate <= 5.0, "the rate counts the kept items: {text}");
    }
}
