//! The run's progress on the terminal.

use std::io::IsTerminal as _;
use std::time::Instant;

/// A progress bar on a terminal, a plain line at each quarter otherwise.
pub(super) struct Progress {
    pub(super) bar: Option<indicatif::ProgressBar>,
    pub(super) steps: u64,
    pub(super) enabled: bool,
    pub(super) start: Instant,
    pub(super) next_line: std::cell::Cell<u64>,
}

impl Progress {
    pub(super) fn new(enabled: bool, steps: u64) -> Self {
        let bar = (enabled && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(steps + 1);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            steps,
            enabled,
            start: Instant::now(),
            next_line: std::cell::Cell::new(steps / 4),
        }
    }

    pub(super) fn step(&self, k: u64) {
        if !self.enabled {
            return;
        }
        match &self.bar {
            Some(bar) if k.is_multiple_of(256) => bar.set_position(k + 1),
            Some(_) => {}
            None if k >= self.next_line.get() && k > 0 && k < self.steps => {
                self.next_line.set(k + (self.steps / 4).max(1));
                let rate = k as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
                eprintln!("step {k}/{} ({rate:.0} steps/s)", self.steps);
            }
            None => {}
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
