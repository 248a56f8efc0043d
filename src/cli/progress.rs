//! A progress line on standard error for long work, shown only on a terminal and only
//! once the work has taken longer than a moment.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Draws `label [#####     ] 42%` on stderr, at most ten times a second.
pub struct ProgressLine {
    label: &'static str,
    started: Instant,
    last: Option<Instant>,
    enabled: bool,
    drawn: bool,
}

impl ProgressLine {
    /// A progress line for `label`.
    pub fn new(label: &'static str) -> Self {
        ProgressLine {
            label,
            started: Instant::now(),
            last: None,
            enabled: std::io::stderr().is_terminal(),
            drawn: false,
        }
    }

    /// Report `done` of `total` of the work called `label` (the line is relabelled when
    /// the work moves on to another stage).
    pub fn update_as(&mut self, label: &'static str, done: u64, total: u64) {
        if label != self.label {
            self.finish();
            self.label = label;
            self.last = None;
        }
        self.update(done, total);
    }

    /// Report `done` of `total`.
    pub fn update(&mut self, done: u64, total: u64) {
        if !self.enabled || self.started.elapsed() < Duration::from_millis(300) {
            return;
        }
        if self
            .last
            .is_some_and(|t| t.elapsed() < Duration::from_millis(100))
        {
            return;
        }
        self.last = Some(Instant::now());
        let fraction = if total == 0 {
            1.0
        } else {
            (done as f64 / total as f64).min(1.0)
        };
        let filled = (fraction * 30.0).round() as usize;
        eprint!(
            "\r{} [{}{}] {:3.0}%",
            self.label,
            "#".repeat(filled),
            " ".repeat(30 - filled),
            fraction * 100.0
        );
        let _ = std::io::stderr().flush();
        self.drawn = true;
    }

    /// Clear the line.
    pub fn finish(&mut self) {
        if self.drawn {
            eprint!("\r{}\r", " ".repeat(self.label.len() + 40));
            let _ = std::io::stderr().flush();
            self.drawn = false;
        }
    }
}
