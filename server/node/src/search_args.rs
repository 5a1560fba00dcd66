//! What `identify` and `tune` share on the command line: where a Nelder–Mead search keeps its
//! checkpoint and its result, how many flights run at once, and its progress bar.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Debug, Args)]
pub struct SearchArgs {
    /// Save the search here after every iteration; rerunning with the same file continues it.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Write the result as a scenario `[controller]` TOML fragment.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Flights at once (default: one per core). The result does not depend on it.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Print the outcome, with every iteration's record, as JSON.
    #[arg(long)]
    pub json: bool,
}

impl SearchArgs {
    /// A bar over the search's `max_iter` iterations; hidden under `--json`.
    pub fn progress_bar(&self, max_iter: u64) -> Result<ProgressBar> {
        let bar = if self.json { ProgressBar::hidden() } else { ProgressBar::new(max_iter) };
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] iteration {pos}/{len}  {msg}")
                .context("progress bar template")?
                .progress_chars("=> "),
        );
        Ok(bar)
    }
}
