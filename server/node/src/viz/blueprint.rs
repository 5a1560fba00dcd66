//! The default layout, set from code: the 3D view(s) on top, then an error plot and the
//! command plots.

use anyhow::{Result, anyhow};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, Tabs, TimeSeriesView, Vertical,
};

use super::entities;

/// Sends the default blueprint for the given scenes (one 3D view each).
pub fn send(rec: &rerun::RecordingStream, scenes: &[String]) -> Result<()> {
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
        .send(rec, BlueprintActivation::default())
        .map_err(|e| anyhow!("rerun: sending the blueprint: {e}"))
}
