//! The default layout, set from code: the 3D view(s) on top, then an error plot and the
//! command plots.
//!
//! rerun 0.36's `Blueprint::send` builds the blueprint's messages in a memory recording that
//! holds a reference to itself, so it is never freed and keeps two threads (measured: a
//! server sending one per handle went from 19 to 79 threads over 30 handles). So each layout
//! is built once, its messages kept, and replayed into every recording that wants it; the
//! cache is bounded, and past it a recording gets no blueprint (the viewer lays it out itself).

use std::collections::HashMap;
use std::sync::{Arc, LazyLock, Mutex};

use anyhow::{Result, anyhow};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, Tabs, TimeSeriesView, Vertical,
};
use rerun::log::LogMsg;

use super::entities;

/// Distinct layouts built at most (each costs rerun's two leaked threads once).
const MAX_LAYOUTS: usize = 32;

type Key = (Option<rerun::ApplicationId>, Vec<String>);
static LAYOUTS: LazyLock<Mutex<HashMap<Key, Arc<Vec<LogMsg>>>>> = LazyLock::new(Mutex::default);

/// Sends the default blueprint for the given scenes (one 3D view each), unless the layout cache
/// is full.
pub fn send(rec: &rerun::RecordingStream, scenes: &[String]) -> Result<()> {
    let app = rec.store_info().map(|i| i.application_id().clone());
    let key = (app.clone(), scenes.to_vec());
    let msgs = {
        let mut layouts = LAYOUTS.lock().unwrap_or_else(|p| p.into_inner());
        match layouts.get(&key) {
            Some(m) => m.clone(),
            None if layouts.len() >= MAX_LAYOUTS => {
                tracing::debug!("{MAX_LAYOUTS} blueprint layouts built already; this recording gets none");
                return Ok(());
            }
            None => {
                let m = Arc::new(capture(app, scenes)?);
                layouts.insert(key, m.clone());
                m
            }
        }
    };
    for msg in msgs.iter() {
        rec.record_msg(msg.clone());
    }
    Ok(())
}

/// The messages `Blueprint::send` records for this layout, captured once.
fn capture(app: Option<rerun::ApplicationId>, scenes: &[String]) -> Result<Vec<LogMsg>> {
    let app = app.unwrap_or_else(|| rerun::ApplicationId::from("quadzen"));
    let (cap, storage) = rerun::RecordingStreamBuilder::new(app)
        .memory()
        .map_err(|e| anyhow!("rerun: a memory recording for the blueprint: {e}"))?;
    layout(scenes).send(&cap, BlueprintActivation::default()).map_err(|e| anyhow!("rerun: the blueprint: {e}"))?;
    cap.flush_blocking().map_err(|e| anyhow!("rerun: flushing the blueprint: {e}"))?;
    let own = cap.store_info().map(|i| i.store_id.clone());
    let msgs = storage.take();
    // The memory sink refers back to `cap`; replacing it lets `cap` be freed.
    cap.set_sink(Box::new(rerun::sink::BufferedSink::new()));
    Ok(msgs.into_iter().filter(|m| Some(m.store_id()) != own.as_ref()).collect())
}

/// The layout: one 3D view per scene on top, its plots below.
fn layout(scenes: &[String]) -> Blueprint {
    let views: Vec<ContainerLike> = scenes
        .iter()
        .map(|s| Spatial3DView::new(format!("3D: {s}")).with_origin(format!("world/{s}")).into())
        .collect();
    let plots: Vec<ContainerLike> = scenes
        .iter()
        .map(|s| {
            let error: ContainerLike = TimeSeriesView::new(format!("|E_p| and per-axis error: {s}"))
                .with_origin(entities::plot_group(s, "error"))
                .into();
            let commands: ContainerLike = Tabs::new([
                TimeSeriesView::new("c_cmd vs c").with_origin(entities::plot_group(s, "thrust")).into(),
                TimeSeriesView::new("w_des vs w").with_origin(entities::plot_group(s, "rates")).into(),
                TimeSeriesView::new("rotor thrusts").with_origin(entities::plot_group(s, "rotors")).into(),
                TimeSeriesView::new("reward").with_origin(entities::plot_group(s, "reward")).into(),
            ])
            .into();
            Horizontal::new([error, commands]).into()
        })
        .collect();
    let top: ContainerLike = Horizontal::new(views).into();
    let bottom: ContainerLike = if plots.len() == 1 {
        plots.into_iter().next().unwrap_or_else(|| Tabs::new([]).into())
    } else {
        Tabs::new(plots).into()
    };
    Blueprint::new(Vertical::new([top, bottom]).with_row_shares([3.0, 2.0]))
}
