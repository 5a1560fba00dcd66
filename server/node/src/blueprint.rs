//! `quadzen blueprint`: the default layout of some scenes, written to an .rrd file. A client
//! that merges several servers' recordings into one (the Python comparison) adds this file
//! last, so the layout showing every scene wins; it never restates the layout itself.

use std::path::PathBuf;

use anyhow::{Result, anyhow};
use clap::Args;

use crate::viz;

#[derive(Debug, Args)]
pub struct BlueprintArgs {
    /// A scene (scenario name) to show; repeat for several, in the order of their views.
    #[arg(long = "scene", required = true, value_name = "NAME")]
    pub scenes: Vec<String>,
    /// The .rrd file to write.
    #[arg(long, value_name = "PATH.rrd")]
    pub out: PathBuf,
    /// The rerun application the layout applies to: a viewer applies a blueprint to the
    /// recordings of its application only.
    #[arg(long, default_value = viz::SERVE_APPLICATION)]
    pub application_id: String,
    /// The recording id to write under (the id of the recordings it lays out).
    #[arg(long)]
    pub recording_id: Option<String>,
}

pub fn exec(args: &BlueprintArgs) -> Result<()> {
    if args.out.extension().is_none_or(|e| e != "rrd") {
        return Err(anyhow!("--out {}: the blueprint must be a .rrd file", args.out.display()));
    }
    let app = rerun::ApplicationId::try_new(args.application_id.clone())
        .map_err(|e| anyhow!("--application-id {:?}: {e}", args.application_id))?;
    let mut builder = rerun::RecordingStreamBuilder::new(app);
    if let Some(id) = &args.recording_id {
        builder = builder.recording_id(id.clone());
    }
    let rec = builder.save(&args.out).map_err(|e| anyhow!("cannot write {}: {e}", args.out.display()))?;
    viz::send_blueprint(&rec, &args.scenes)?;
    rec.flush_blocking().map_err(|e| anyhow!("rerun: flushing {}: {e}", args.out.display()))?;
    Ok(())
}
