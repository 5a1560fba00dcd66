//! Errors from drawing a frame.

use super::{MAX_SIDE, MIN_SIDE};

/// A frame that could not be drawn. The request's sizes and the scene come from outside (the
/// network, a flight that may have diverged), so both are checked before any pixel is touched.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RenderError {
    /// A side outside [`MIN_SIDE`, `MAX_SIDE`]: `MAX_SIDE` bounds the memory and time one frame
    /// may cost.
    #[error("frame size {width} x {height}: each side must lie in [{MIN_SIDE}, {MAX_SIDE}] pixels")]
    Size {
        /// Requested width, pixels.
        width: u32,
        /// Requested height, pixels.
        height: u32,
    },
    /// A NaN or infinite number in the scene, as a diverged flight leaves.
    #[error("the scene's {what} is not finite")]
    NonFinite {
        /// Which part of the scene: `position`, `attitude`, `reference point`, `path` or
        /// `arm geometry`.
        what: &'static str,
    },
}
