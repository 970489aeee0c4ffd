//! What the commands write to the terminal: lines on standard output, progress bars on
//! standard error.

use crate::failure::Failure;
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Mutex;
use uplift_model::model::Stage;

/// Writes a line to standard output, reporting (rather than panicking on) a closed pipe.
pub fn say(text: &str) -> Result<(), Failure> {
    use std::io::Write;
    writeln!(std::io::stdout().lock(), "{text}")?;
    Ok(())
}

/// One progress bar per fitting stage, on standard error.
pub struct StageBars {
    current: Mutex<Option<(Stage, ProgressBar)>>,
}

impl StageBars {
    /// No bar until the first update.
    pub fn new() -> StageBars {
        StageBars {
            current: Mutex::new(None),
        }
    }

    /// Moves the bar of `stage` to `done` of `total`, starting a new bar when the stage changes.
    pub fn update(&self, stage: Stage, done: usize, total: usize) {
        let Ok(mut cur) = self.current.lock() else {
            return;
        };
        if cur.as_ref().map(|c| c.0) != Some(stage) {
            if let Some((_, b)) = cur.take() {
                b.finish();
            }
            let label = match stage {
                Stage::Base => "base grid   ",
                Stage::Constraints => "constraints ",
                Stage::Tree => "tree        ",
            };
            let bar = ProgressBar::new(total as u64);
            let style = ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            bar.set_style(style);
            bar.set_prefix(label);
            *cur = Some((stage, bar));
        }
        if let Some((_, b)) = cur.as_ref() {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    }

    /// Finishes the last bar.
    pub fn finish(&self) {
        if let Ok(mut cur) = self.current.lock() {
            if let Some((_, b)) = cur.take() {
                b.finish();
            }
        }
    }
}
