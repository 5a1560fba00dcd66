//! `quadzen identify`: CLI front of `quadzen-identify` (being written).

use anyhow::Result;
use clap::Args;

#[derive(Debug, Args)]
pub struct IdentifyArgs {}

pub fn run(_args: &IdentifyArgs) -> Result<()> {
    anyhow::bail!("quadzen identify is not built yet")
}
