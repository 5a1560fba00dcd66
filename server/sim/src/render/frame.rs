//! The pixel buffer: tiny-skia draws RGBA into the caller's vector, which is then packed down
//! to RGB in place.
//!
//! Drawing into `out` itself, rather than into a pixmap of its own, means no frame-sized buffer
//! is allocated once `out` has grown to `width * height * 4` bytes: the same vector serves as
//! the RGBA canvas and then holds the RGB result.

use tiny_skia::{Color, PixmapMut};

use super::draw::Rgb;

/// Fills `out` with a `width` x `height` frame of `background`, lets `draw` paint on it, and
/// leaves `out` holding `width * height * 3` bytes of row-major RGB. Returns `None` only for a
/// size tiny-skia refuses, which the caller's bounds already exclude.
pub(crate) fn draw_rgb(
    out: &mut Vec<u8>,
    width: u32,
    height: u32,
    background: Rgb,
    draw: impl FnOnce(PixmapMut<'_>),
) -> Option<()> {
    let pixels = width as usize * height as usize;
    out.resize(4 * pixels, 0);
    let mut pixmap = PixmapMut::from_bytes(out, width, height)?;
    pixmap.fill(Color::from_rgba8(background[0], background[1], background[2], 255));
    draw(pixmap);
    rgba_to_rgb_in_place(out, pixels);
    Some(())
}

/// Packs the first `pixels` RGBA pixels of `buf` to RGB at its start and truncates it.
///
/// Every colour is drawn opaque on an opaque background, so tiny-skia's premultiplied values
/// equal the straight ones and dropping alpha is the whole conversion.
///
/// Block `i` (four pixels) is read from bytes `16 i..` and written to `12 i..`. Blocks
/// `i0..i1` can be packed as one run, with the read and the write in disjoint halves of the
/// buffer, as long as `12 i1 <= 16 i0`: so runs grow by a third each, forty-odd of them for a
/// frame, and inside a run the compiler sees two separate slices and no bounds checks.
pub(crate) fn rgba_to_rgb_in_place(buf: &mut Vec<u8>, pixels: usize) {
    let blocks = pixels / 4;
    let mut i0 = 0;
    while i0 < blocks {
        let i1 = (i0 + i0 / 3).min(blocks);
        if i1 == i0 {
            // The first blocks overlap what they write: copy each out first.
            let mut px = [0u8; 16];
            px.copy_from_slice(&buf[16 * i0..16 * i0 + 16]);
            pack_block(&px, &mut buf[12 * i0..12 * i0 + 12]);
            i0 += 1;
            continue;
        }
        let (head, tail) = buf.split_at_mut(16 * i0);
        for (d, s) in head[12 * i0..12 * i1].chunks_exact_mut(12).zip(tail[..16 * (i1 - i0)].chunks_exact(16)) {
            pack_block(s, d);
        }
        i0 = i1;
    }
    for i in 4 * blocks..pixels {
        buf.copy_within(4 * i..4 * i + 3, 3 * i);
    }
    buf.truncate(3 * pixels);
}

/// Four RGBA pixels (16 bytes) to four RGB pixels (12 bytes). Plain byte copies measured
/// faster here than shifting the block as one `u128`.
#[inline(always)]
fn pack_block(src: &[u8], dst: &mut [u8]) {
    for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(4)) {
        d.copy_from_slice(&s[..3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_drops_alpha_and_keeps_every_channel_in_order() {
        // Sizes with and without a tail of pixels past whole blocks, and enough blocks for many
        // runs; the bytes number the pixel and the channel, so any slip shows.
        for pixels in [1, 4, 7, 16, 77, 1000, 4099] {
            let rgba = |i: usize, c: usize| (i * 7 + c) as u8;
            let mut buf: Vec<u8> = (0..pixels).flat_map(|i| (0..4).map(move |c| rgba(i, c))).collect();
            rgba_to_rgb_in_place(&mut buf, pixels);
            let want: Vec<u8> = (0..pixels).flat_map(|i| (0..3).map(move |c| rgba(i, c))).collect();
            assert_eq!(buf, want, "{pixels} pixels");
        }
    }
}
