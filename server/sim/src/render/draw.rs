//! Rasterising projected lines and dots into the frame.
//!
//! The vehicle and the reference marker, a few short anti-aliased shapes, go through
//! tiny-skia. The long lines (grid, path, trail: thousands of segments) are drawn crisp by a
//! plain line stepper here instead: tiny-skia's anti-aliased strokes and hairlines pass every
//! pixel through its blending pipeline, at several hundred instructions a pixel, and even its
//! aliased hairlines cost several hundred a segment. On the benchmark's scene (a 2,048-point
//! trail, a 500-point path) that made a 480-pixel frame 5 to 7 ms; with the stepper it is
//! about 1 ms, half of it clearing and packing the pixels.

use tiny_skia::{ColorU8, Paint, PathBuilder, PixmapMut, PremultipliedColorU8, Stroke, Transform};

use super::camera::View;
use crate::frames::Vec3;

/// How a stroke is rasterised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pen {
    /// Aliased, whole pixels: for the lines of many segments.
    Crisp,
    /// Anti-aliased, by tiny-skia: for the vehicle's few short lines, which carry its attitude.
    Smooth,
}

/// An RGB colour. Every colour is drawn opaque, so the frame never holds partial alpha.
pub(crate) type Rgb = [u8; 3];

/// Added to pixel coordinates before truncating them (see `crisp_line`).
const BIAS: usize = 1024;

/// A projected segment, pixels.
type Segment = [[f32; 2]; 2];

/// A frame being drawn: the pixels, the camera, and the segments gathered for the next
/// stroke. Gathering lets one tiny-skia call stroke a whole polyline with proper joints.
pub(crate) struct Canvas<'a> {
    pixmap: PixmapMut<'a>,
    view: View,
    /// The rectangle segments are clipped to, pixels: the frame plus room for the widest
    /// stroke, so that clipping never shows. Both rasterisers get only coordinates of the
    /// frame's order this way, however far off a projected point lands.
    clip: [f64; 4],
    segments: Vec<Segment>,
    /// Stroke widths are given for a 480-pixel frame and scaled by this.
    scale: f32,
}

impl<'a> Canvas<'a> {
    /// A canvas over `pixmap` seen through `view`.
    pub(crate) fn new(pixmap: PixmapMut<'a>, view: View) -> Self {
        let (w, h) = (f64::from(pixmap.width()), f64::from(pixmap.height()));
        let scale = (w.min(h) / 480.0) as f32;
        let pad = 16.0;
        Self { pixmap, view, clip: [-pad, -pad, w + pad, h + pad], segments: Vec::new(), scale }
    }

    /// Adds the visible part of the world segment `a`-`b` to the current stroke.
    pub(crate) fn segment(&mut self, a: &Vec3, b: &Vec3) {
        let Some([pa, pb]) = self.view.segment(a, b) else { return };
        let Some([pa, pb]) = clip(pa, pb, &self.clip) else { return };
        self.segments.push([[pa[0] as f32, pa[1] as f32], [pb[0] as f32, pb[1] as f32]]);
    }

    /// Adds a world polyline to the current stroke.
    pub(crate) fn polyline<'p>(&mut self, points: impl IntoIterator<Item = &'p Vec3>) {
        let mut points = points.into_iter();
        let Some(mut last) = points.next() else { return };
        for p in points {
            self.segment(last, p);
            last = p;
        }
    }

    /// Strokes what was gathered since the last stroke in `pen`, `width` pixels wide at 480
    /// pixels and at least one pixel wide.
    pub(crate) fn stroke(&mut self, rgb: Rgb, width: f32, pen: Pen) {
        let width = (width * self.scale).max(1.0);
        match pen {
            Pen::Crisp => {
                let colour = ColorU8::from_rgba(rgb[0], rgb[1], rgb[2], 255).premultiply();
                let (w, h) = (self.pixmap.width() as usize, self.pixmap.height() as usize);
                let across = width.round() as usize;
                let pixels = self.pixmap.pixels_mut();
                for &[a, b] in &self.segments {
                    crisp_line(pixels, [w, h], a, b, across, colour);
                }
            }
            Pen::Smooth => {
                let mut builder = PathBuilder::with_capacity(2 * self.segments.len(), 2 * self.segments.len());
                let mut pen = None;
                for &[a, b] in &self.segments {
                    // Consecutive segments of a polyline share their joint exactly unless one
                    // was cut, since the same point projects to the same pixel.
                    if pen != Some(a) {
                        builder.move_to(a[0], a[1]);
                    }
                    builder.line_to(b[0], b[1]);
                    pen = Some(b);
                }
                if let Some(path) = builder.finish() {
                    let stroke = Stroke { width, ..Stroke::default() };
                    self.pixmap.stroke_path(&path, &paint(rgb), &stroke, Transform::identity(), None);
                }
            }
        }
        self.segments.clear();
    }

    /// A ring of `radius` pixels (at 480 pixels) around a world point, whatever its depth,
    /// anti-aliased.
    pub(crate) fn ring(&mut self, at: &Vec3, rgb: Rgb, radius: f32, width: f32) {
        let Some([u, v]) = self.view.project(at) else { return };
        let [x0, y0, x1, y1] = self.clip;
        if !(x0..=x1).contains(&u) || !(y0..=y1).contains(&v) {
            return;
        }
        let Some(path) = PathBuilder::from_circle(u as f32, v as f32, (radius * self.scale).max(1.5)) else { return };
        let stroke = Stroke { width: (width * self.scale).max(1.0), ..Stroke::default() };
        self.pixmap.stroke_path(&path, &paint(rgb), &stroke, Transform::identity(), None);
    }
}

/// Draws `a`-`b` (pixels, near the frame) `across` whole pixels thick: one step a pixel
/// along the longer axis, `across` pixels laid along the other at each step. Pixels off the
/// `size[0]` x `size[1]` frame are skipped.
fn crisp_line(
    pixels: &mut [PremultipliedColorU8],
    size: [usize; 2],
    a: [f32; 2],
    b: [f32; 2],
    across: usize,
    colour: PremultipliedColorU8,
) {
    let d = [b[0] - a[0], b[1] - a[1]];
    let steps = d[0].abs().max(d[1].abs()).ceil().max(1.0);
    let step = [d[0] / steps, d[1] / steps];
    let x_major = d[0].abs() >= d[1].abs();
    // Centres the band on the line.
    let back = 0.5 * (across as f32 - 1.0);
    let start = if x_major { [a[0], a[1] - back] } else { [a[0] - back, a[1]] };
    // Shifted so that truncation is floor: f32::floor is a library call on baseline x86-64, and
    // was a third of the cost. Coordinates arrive clipped to a few pixels around the frame,
    // far inside the bias; anything beyond it saturates and is skipped as off the frame.
    let (w, h) = (size[0], size[1]);
    for s in 0..=(steps as u32) {
        let s = s as f32;
        let x = (start[0] + s * step[0] + BIAS as f32) as usize;
        let y = (start[1] + s * step[1] + BIAS as f32) as usize;
        for k in 0..across {
            let (x, y) = if x_major { (x, y.saturating_add(k)) } else { (x.saturating_add(k), y) };
            let (x, y) = (x.wrapping_sub(BIAS), y.wrapping_sub(BIAS));
            if x < w && y < h {
                pixels[y * w + x] = colour;
            }
        }
    }
}

fn paint(rgb: Rgb) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(rgb[0], rgb[1], rgb[2], 255);
    paint
}

/// The part of the segment `a`-`b` inside the rectangle `[x0, y0, x1, y1]` (Liang-Barsky), or
/// `None` when none is, or when a coordinate is not finite.
fn clip(a: [f64; 2], b: [f64; 2], rect: &[f64; 4]) -> Option<[[f64; 2]; 2]> {
    if !(a.iter().chain(&b).all(|x| x.is_finite())) {
        return None;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    // Each pair: the rate at which the segment leaves through a side, and its room to that side.
    for (rate, room) in
        [(-d[0], a[0] - rect[0]), (d[0], rect[2] - a[0]), (-d[1], a[1] - rect[1]), (d[1], rect[3] - a[1])]
    {
        if rate == 0.0 {
            if room < 0.0 {
                return None;
            }
        } else {
            let t = room / rate;
            if rate < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| [a[0] + t * d[0], a[1] + t * d[1]];
    // Keep an endpoint exactly when it is not cut, so that polyline joints still match.
    Some([if t0 == 0.0 { a } else { at(t0) }, if t1 == 1.0 { b } else { at(t1) }])
}

#[cfg(test)]
mod tests {
    use super::*;

    const RECT: [f64; 4] = [0.0, 0.0, 100.0, 50.0];

    #[test]
    fn clipping_keeps_inside_parts_and_drops_outside_ones() {
        assert_eq!(clip([10.0, 10.0], [20.0, 30.0], &RECT), Some([[10.0, 10.0], [20.0, 30.0]]));
        assert_eq!(clip([-100.0, 25.0], [200.0, 25.0], &RECT), Some([[0.0, 25.0], [100.0, 25.0]]));
        // Passes beside the corner without entering.
        assert_eq!(clip([90.0, -20.0], [120.0, 10.0], &RECT), None);
        assert_eq!(clip([-5.0, 60.0], [-5.0, -60.0], &RECT), None);
        let [a, b] = clip([50.0, 25.0], [1e30, 1e30], &RECT).expect("starts inside");
        assert_eq!(a, [50.0, 25.0]);
        assert!(b[0] <= 100.0 + 1e-9 && b[1] <= 50.0 + 1e-9, "{b:?}");
        assert_eq!(clip([f64::NAN, 0.0], [1.0, 1.0], &RECT), None);
        assert_eq!(clip([0.0, 0.0], [f64::INFINITY, 1.0], &RECT), None);
    }

    /// The pixels a crisp line sets on a 10 x 6 frame, as `#` rows.
    fn crisp(a: [f32; 2], b: [f32; 2], across: usize) -> Vec<String> {
        let (on, off) = (ColorU8::from_rgba(0, 0, 0, 255).premultiply(), PremultipliedColorU8::TRANSPARENT);
        let mut pixels = vec![off; 60];
        crisp_line(&mut pixels, [10, 6], a, b, across, on);
        pixels.chunks(10).map(|row| row.iter().map(|&p| if p == on { '#' } else { '.' }).collect()).collect()
    }

    #[test]
    fn crisp_lines_cover_their_pixels_at_their_width_and_stay_on_the_frame() {
        assert_eq!(
            crisp([1.5, 1.5], [7.5, 1.5], 1),
            ["..........", ".#######..", "..........", "..........", "..........", ".........."]
        );
        // Two pixels wide, centred: rows 1 and 2 for a line along y = 2.
        assert_eq!(crisp([0.5, 2.0], [3.5, 2.0], 2)[1..3], ["####......", "####......"]);
        // Steep: one pixel per row, none skipped.
        assert_eq!(
            crisp([2.5, 0.5], [4.5, 5.5], 1),
            ["..#.......", "..#.......", "...#......", "...#......", "....#.....", "....#....."]
        );
        // Running off every side, from beyond the frame: only the frame's pixels are set.
        assert_eq!(
            crisp([-5.0, -5.0], [15.0, 15.0], 1),
            ["#.........", ".#........", "..#.......", "...#......", "....#.....", ".....#...."]
        );
        assert_eq!(crisp([12.0, 1.0], [20.0, 1.0], 3), vec![".........."; 6]);
    }
}
