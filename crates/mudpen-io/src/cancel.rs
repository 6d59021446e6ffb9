//! Cooperative cancellation of the long commands, for hosts that must stop them.
//!
//! A [`Cancel`] is a shared flag. The host keeps one clone and hands the other to a long run
//! (an ensemble, a sensitivity study, the paper's studies); the run looks at the flag between
//! units of work (a sample, a study) and stops with [`Cancelled`] once it is set.
//! Work already written stays valid: an interrupted ensemble keeps every finished sample, and
//! `--resume` continues from them.
//!
//! The CLI never sets the flag (a `Ctrl-C` ends the process, and the atomic writes leave no
//! half-written file). The Python package sets it when `Ctrl-C` raises `KeyboardInterrupt`, so
//! the worker thread stops instead of running on in the background.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A shared cancellation flag; clones share it. The default is a flag nobody sets.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

/// The error a run stops with when its [`Cancel`] was set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted (the run was cancelled)")]
pub struct Cancelled;

impl Cancel {
    /// A flag that is not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the flag: every run holding a clone stops at its next check.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether the flag is set.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once the flag is set; for `?` between units of work.
    pub fn check(&self) -> Result<(), Cancelled> {
        if self.is_cancelled() {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_share_the_flag() {
        let host = Cancel::new();
        let run = host.clone();
        assert_eq!(run.check(), Ok(()));
        host.cancel();
        assert!(run.is_cancelled());
        assert_eq!(run.check(), Err(Cancelled));
        assert!(
            Cancel::default().check().is_ok(),
            "a fresh flag is independent"
        );
    }
}
