//! Drawing on the pictures every stage writes (landmarks.png, the episode
//! pictures, histograms, heat maps, training curves): clipped pixels, discs,
//! lines, PNG bytes. Labels use [`crate::font`].

use image::{ImageEncoder, Rgb, RgbImage};

/// One pixel, ignored outside the picture.
pub fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

/// A filled disc of radius `r` pixels.
pub fn disc(img: &mut RgbImage, x: i64, y: i64, r: i64, c: [u8; 3]) {
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r {
                put(img, x + dx, y + dy, c);
            }
        }
    }
}

/// A 3-pixel-wide line between pixel centres (discs of radius 1 along it).
pub fn line(img: &mut RgbImage, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
    let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
    for k in 0..=n {
        let x = a.0 + (b.0 - a.0) * k / n;
        let y = a.1 + (b.1 - a.1) * k / n;
        disc(img, x, y, 1, c);
    }
}

/// A 2-pixel-wide line between points in pixel units (a plotted curve:
/// each point rounded, drawn with its right and lower neighbours).
pub fn plot_line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let x = (a.0 + s * (b.0 - a.0)).round() as i64;
        let y = (a.1 + s * (b.1 - a.1)).round() as i64;
        for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
            put(img, x + dx, y + dy, c);
        }
    }
}

/// A picture as PNG bytes.
pub fn png_bytes(img: &RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )
        .expect("PNG encoding into memory");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_by_hand_and_clipped() {
        let mut img = RgbImage::new(9, 9);
        disc(&mut img, 4, 4, 2, [255, 0, 0]);
        // r = 2: 13 pixels (|dx|,|dy| with dx² + dy² ≤ 4).
        assert_eq!(img.pixels().filter(|p| p.0 == [255, 0, 0]).count(), 13);
        line(&mut img, (-5, 0), (20, 0), [0, 255, 0]);
        // Rows 0 and 1 (radius 1 about row 0), every column, clipped.
        assert_eq!(img.pixels().filter(|p| p.0 == [0, 255, 0]).count(), 18);
        let mut img = RgbImage::new(4, 4);
        plot_line(&mut img, (0.0, 0.0), (2.0, 0.0), [1, 2, 3]);
        // Points (0,0), (1,0), (2,0) and their right and lower neighbours.
        assert_eq!(img.pixels().filter(|p| p.0 == [1, 2, 3]).count(), 7);
        let png = png_bytes(&img);
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
}
