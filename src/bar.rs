//! The terminal progress bar of the `mudpen` binary: an indicatif bar behind the library's
//! [`ProgressView`], installed once at start-up ([`install`]).

use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use mudpen_io::progress::{install_view, rate, ProgressView};

/// An indicatif bar on stderr.
struct Bar(ProgressBar);

impl ProgressView for Bar {
    fn set_position(&self, pos: u64) {
        self.0.set_position(pos);
    }

    fn resume_at(&self, pos: u64) {
        self.0.set_position(pos);
        self.0.reset_eta();
    }

    fn inc(&self, n: u64) {
        self.0.inc(n);
    }

    fn set_message(&self, msg: String) {
        self.0.set_message(msg);
    }

    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

/// A bar for `len` items of `unit` under `label`: elapsed time, counts, the rate to three
/// significant digits ([`rate`]; indicatif's own `{per_sec}` prints "1.2549/s"), the eta and
/// the message. Its clock ticks between items, which can take long (a bore sample, a study).
fn make(label: &str, unit: &str, len: u64) -> Box<dyn ProgressView> {
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    let template = format!(
        "{{prefix}} {{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{rate}}, eta {{eta}})  {{msg}}"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        let unit = unit.to_string();
        bar.set_style(
            style
                .with_key(
                    "rate",
                    move |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{}", rate(s.per_sec(), &unit));
                    },
                )
                .progress_chars("=> "),
        );
    }
    bar.set_prefix(label.to_string());
    bar.enable_steady_tick(Duration::from_millis(500));
    Box::new(Bar(bar))
}

/// Installs the bar as the library's progress view on a terminal.
pub fn install() {
    install_view(make);
}
