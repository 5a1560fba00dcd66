//! The vehicle drawn in its body frame: body, four arms, rotor discs and body axes (static).

use anyhow::{Result, anyhow};
use quadzen_sim::VehicleParams;

/// Six-inch propellers: 0.076 m radius.
const PROP_RADIUS: f32 = 0.076;

pub fn log(rec: &rerun::RecordingStream, vehicle_path: &str, v: &VehicleParams, color: [u8; 3]) -> Result<()> {
    let (lx, ly) = (v.arm_x as f32, v.arm_y as f32);
    let rotors = [[lx, ly, 0.0], [-lx, ly, 0.0], [-lx, -ly, 0.0], [lx, -ly, 0.0]];
    let c = rerun::Color::from_rgb(color[0], color[1], color[2]);
    let err = |e: rerun::RecordingStreamError| anyhow!("logging the vehicle model: {e}");
    rec.log_static(
        format!("{vehicle_path}/body"),
        &rerun::Boxes3D::from_half_sizes([[0.06, 0.035, 0.015]]).with_colors([c]),
    )
    .map_err(err)?;
    rec.log_static(
        format!("{vehicle_path}/arms"),
        &rerun::LineStrips3D::new(rotors.iter().map(|r| vec![[0.0, 0.0, 0.0], *r]))
            .with_colors([c])
            .with_radii([0.006]),
    )
    .map_err(err)?;
    rec.log_static(
        format!("{vehicle_path}/rotors"),
        &rerun::Ellipsoids3D::from_centers_and_half_sizes(rotors, [[PROP_RADIUS, PROP_RADIUS, 0.004]; 4])
            .with_colors([rerun::Color::from_unmultiplied_rgba(color[0], color[1], color[2], 110)]),
    )
    .map_err(err)?;
    rec.log_static(
        format!("{vehicle_path}/axes"),
        &rerun::Arrows3D::from_vectors([[0.15, 0.0, 0.0], [0.0, 0.15, 0.0], [0.0, 0.0, 0.15]]).with_colors([
            rerun::Color::from_rgb(230, 40, 40),
            rerun::Color::from_rgb(40, 200, 40),
            rerun::Color::from_rgb(40, 90, 230),
        ]),
    )
    .map_err(err)?;
    Ok(())
}
