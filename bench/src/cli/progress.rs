//! Progress bars for the stages (indicatif), hidden without a terminal.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use mac_bench::{Observer, StageProgress};

/// Progress bars with indicatif; notes go above the bars (or to stderr without a terminal).
pub struct Bars {
    multi: MultiProgress,
    quiet: bool,
}

pub struct Bar(ProgressBar);

impl StageProgress for Bar {
    fn set(&self, done: u64) {
        self.0.set_position(done);
    }
    fn message(&self, msg: &str) {
        self.0.set_message(msg.to_string());
    }
    fn finish(&self, summary: &str) {
        self.0.finish_with_message(summary.to_string());
    }
}

impl Observer for Bars {
    fn stage(&self, label: &str, total: u64) -> Box<dyn StageProgress + '_> {
        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            self.multi.add(ProgressBar::new(total))
        };
        let style = ProgressStyle::with_template(
            "{prefix:32} [{bar:30}] {human_pos}/{human_len} {elapsed_precise} (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        bar.enable_steady_tick(Duration::from_millis(500));
        Box::new(Bar(bar))
    }

    fn note(&self, line: &str) {
        if self.multi.is_hidden() || self.quiet {
            eprintln!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }
}

/// The observer of a command: bars on a terminal, plain notes otherwise (or with `quiet`).
pub fn observer(quiet: bool) -> Bars {
    let multi = MultiProgress::new();
    if !std::io::stderr().is_terminal() {
        multi.set_draw_target(ProgressDrawTarget::hidden());
    }
    Bars { multi, quiet }
}
