//! A software renderer for gymnasium's `rgb_array` mode: a pure function from a
//! [`Scene`](crate::render::Scene) to RGB8 pixels, no I/O.
//!
//! A frame shows a ground grid on z = 0, the reference path, the current reference point, the
//! vehicle's trail, and the vehicle itself: the X of its arms in 3D with a rotor disc at each
//! end, front arms red and rear arms dark so the heading reads, its shadow on the ground and a
//! drop line to it for depth. Sizes are in pixels of a 480-pixel frame and scale with it.
//!
//! [`render`](crate::render::render) draws straight into the caller's `out`, so once that has
//! held a frame of the same size no frame-sized buffer is allocated again; only a few small
//! lists of projected segments are.

mod camera;
mod draw;
mod error;
mod frame;
mod scene;
mod trail;

pub use camera::Camera;
pub use error::RenderError;
pub use scene::Scene;
pub use trail::{TRAIL_CAPACITY, Trail};

use camera::View;
use draw::Canvas;

/// The smallest side of a frame, pixels.
pub const MIN_SIDE: u32 = 16;
/// The largest side of a frame, pixels: sizes arrive from the network, and 1024 x 1024 is the
/// most one frame may cost.
pub const MAX_SIDE: u32 = 1024;

/// Draws `scene` from `camera` into `out` as `width * height * 3` bytes of row-major RGB
/// (top row first).
///
/// `out` is resized, never replaced, so its allocation is reused from frame to frame. It is
/// left untouched on error.
///
/// # Errors
///
/// [`RenderError::Size`] when a side lies outside [`MIN_SIDE`, `MAX_SIDE`], and
/// [`RenderError::NonFinite`] when the scene holds a NaN or an infinity.
pub fn render(
    scene: &Scene<'_>,
    camera: Camera,
    width: u32,
    height: u32,
    out: &mut Vec<u8>,
) -> Result<(), RenderError> {
    let sides = MIN_SIDE..=MAX_SIDE;
    if !sides.contains(&width) || !sides.contains(&height) {
        return Err(RenderError::Size { width, height });
    }
    scene.validate()?;
    let view = match camera {
        Camera::Chase => View::chase(&scene.p, width, height),
        Camera::Fixed => View::fixed(scene.path, &scene.p_ref, width, height),
    };
    frame::draw_rgb(out, width, height, scene::BACKGROUND, |pixmap| scene.draw(&mut Canvas::new(pixmap, view), camera))
        .ok_or(RenderError::Size { width, height })
}

#[cfg(test)]
mod tests;

/// A frame of background only: the clear and the RGB packing every frame pays, so benchmarks
/// can read a frame's cost against its floor.
///
/// # Errors
///
/// [`RenderError::Size`] as for [`render`].
pub fn blank(width: u32, height: u32, out: &mut Vec<u8>) -> Result<(), RenderError> {
    let sides = MIN_SIDE..=MAX_SIDE;
    if !sides.contains(&width) || !sides.contains(&height) {
        return Err(RenderError::Size { width, height });
    }
    frame::draw_rgb(out, width, height, scene::BACKGROUND, |_| ()).ok_or(RenderError::Size { width, height })
}
