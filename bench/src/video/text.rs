//! Captions on frames: lines of an 8 × 8 bitmap font (the public-domain font of the `font8x8`
//! crate), white on a darkened band along the frame's top edge.

use font8x8::legacy::BASIC_LEGACY;

/// Writes `lines` at the top left of the `width × height` RGB frame `rgb`, scaled so that a
/// line is about 1/22 of the frame's height; characters beyond the frame's width are cut.
pub fn caption(rgb: &mut [u8], width: usize, height: usize, lines: &[&str]) {
    let scale = (height / 180).max(1);
    let glyph = 8 * scale;
    let pad = 2 * scale;
    let band = (lines.len() * (glyph + pad) + pad).min(height);
    for px in rgb[..band * width * 3].iter_mut() {
        *px /= 2;
    }
    for (row, line) in lines.iter().enumerate() {
        let y0 = pad + row * (glyph + pad);
        for (col, ch) in line.chars().enumerate() {
            let x0 = pad + col * glyph;
            if x0 + glyph > width {
                break;
            }
            let code = if ch.is_ascii() {
                ch as usize
            } else {
                usize::from(b'?')
            };
            let bits = BASIC_LEGACY[code];
            for (gy, bits_row) in bits.iter().enumerate() {
                for gx in 0..8 {
                    if bits_row >> gx & 1 == 0 {
                        continue;
                    }
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let (x, y) = (x0 + gx * scale + dx, y0 + gy * scale + dy);
                            if y < height {
                                let i = (y * width + x) * 3;
                                rgb[i..i + 3].fill(255);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_caption_lights_pixels_in_its_band_only() {
        let (w, h) = (64, 40);
        let mut rgb = vec![100u8; w * h * 3];
        caption(&mut rgb, w, h, &["A1"]);
        let lit = rgb.chunks(3).filter(|p| p == &[255, 255, 255]).count();
        assert!(lit > 10, "{lit} pixels lit");
        // Band: 2 + 8 + 2 rows at scale 1; below it the frame is untouched.
        assert!(rgb[12 * w * 3..].iter().all(|&v| v == 100));
        assert!(rgb[..12 * w * 3].iter().all(|&v| v == 50 || v == 255));
        // A character beyond the width is cut, not wrapped or out of bounds.
        caption(&mut rgb, w, h, &["0123456789"]);
    }
}
