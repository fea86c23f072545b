//! Progress on stderr: a bar with ETA when stderr is a terminal, plain lines every 10 %
//! otherwise, so logs from `--auto` and CI stay readable.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// Reports `(step, done, total)` updates for one command.
pub struct Reporter {
    command: &'static str,
    bar: Option<ProgressBar>,
    step: &'static str,
    last_decile: u64,
}

impl Reporter {
    #[must_use]
    pub fn new(command: &'static str) -> Self {
        Self {
            command,
            bar: None,
            step: "",
            last_decile: u64::MAX,
        }
    }

    pub fn update(&mut self, step: &'static str, done: u64, total: u64) {
        if step != self.step {
            if let Some(b) = self.bar.take() {
                b.finish_and_clear();
            }
            self.step = step;
            self.last_decile = u64::MAX;
            if std::io::stderr().is_terminal() {
                let b = ProgressBar::new(total);
                b.set_style(
                    ProgressStyle::with_template(
                        "{prefix:>8} {msg:<8} [{bar:30}] {pos}/{len} ETA {eta}",
                    )
                    .expect("the template is valid")
                    .progress_chars("=> "),
                );
                b.set_prefix(self.command);
                b.set_message(step);
                self.bar = Some(b);
            }
        }
        if let Some(b) = &self.bar {
            b.set_position(done);
        } else {
            let decile = done * 10 / total.max(1);
            if decile != self.last_decile {
                self.last_decile = decile;
                eprintln!(
                    "sumie {}: {step} {}% ({done}/{total})",
                    self.command,
                    decile * 10
                );
            }
        }
    }

    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
