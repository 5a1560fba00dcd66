//! Drag-coefficient identification (paper §VI). Being written.
