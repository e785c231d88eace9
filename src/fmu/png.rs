//! `model.png`: a top and bottom view of the plate with its sheets, drawn pixel by pixel and
//! written as an RGB PNG (zlib via flate2).

use crate::spec::{ModelDefinition, Surface};
use std::io::Write;

/// An RGB image.
pub struct Image {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Row-major RGB.
    pub pixels: Vec<[u8; 3]>,
}

impl Image {
    fn new(width: usize, height: usize, bg: [u8; 3]) -> Self {
        Image {
            width,
            height,
            pixels: vec![bg; width * height],
        }
    }
    fn rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3], outline: Option<[u8; 3]>) {
        let (xa, xb) = (x0.min(x1).round() as i64, x0.max(x1).round() as i64);
        let (ya, yb) = (y0.min(y1).round() as i64, y0.max(y1).round() as i64);
        for y in ya.max(0)..yb.min(self.height as i64) {
            for x in xa.max(0)..xb.min(self.width as i64) {
                let edge = x == xa || x == xb - 1 || y == ya || y == yb - 1;
                let col = match outline {
                    Some(o) if edge => o,
                    _ => c,
                };
                self.pixels[y as usize * self.width + x as usize] = col;
            }
        }
    }

    /// Encode as PNG.
    pub fn to_png(&self) -> Vec<u8> {
        fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
            out.extend((data.len() as u32).to_be_bytes());
            let mut crc = crc32fast::Hasher::new();
            crc.update(kind);
            crc.update(data);
            out.extend(kind);
            out.extend(data);
            out.extend(crc.finalize().to_be_bytes());
        }
        let mut raw = Vec::with_capacity(self.height * (1 + 3 * self.width));
        for row in self.pixels.chunks(self.width) {
            raw.push(0);
            for p in row {
                raw.extend(p);
            }
        }
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&raw).expect("in-memory write");
        let idat = z.finish().expect("in-memory write");
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut ihdr = Vec::new();
        ihdr.extend((self.width as u32).to_be_bytes());
        ihdr.extend((self.height as u32).to_be_bytes());
        ihdr.extend([8, 2, 0, 0, 0]);
        chunk(&mut out, b"IHDR", &ihdr);
        chunk(&mut out, b"IDAT", &idat);
        chunk(&mut out, b"IEND", &[]);
        out
    }
}

const PALETTE: [[u8; 3]; 6] = [
    [214, 96, 77],
    [67, 147, 195],
    [120, 180, 90],
    [230, 170, 60],
    [150, 110, 190],
    [90, 190, 190],
];

/// Draw the plate (length along x, span along y) twice: top face above, bottom face below.
/// The clamp is the dark bar on the left, the shaker position a red tick.
pub fn draw(def: &ModelDefinition) -> Image {
    let (w, h) = (640usize, 320usize);
    let mut img = Image::new(w, h, [255, 255, 255]);
    let l = def.substrate.length;
    let b = def.substrate.width;
    let margin = 24.0;
    let sx = (w as f64 - 2.0 * margin) / l;
    let panel_h = (h as f64 - 3.0 * margin) / 2.0;
    let sy = (panel_h / b).min(sx);
    for (panel, surface) in [(0, Surface::Top), (1, Surface::Bottom)] {
        let top = margin + panel as f64 * (panel_h + margin);
        let cy = top + panel_h / 2.0;
        let y = |yy: f64| cy - yy * sy;
        img.rect(
            margin - 8.0,
            y(b / 2.0) - 6.0,
            margin,
            y(-b / 2.0) + 6.0,
            [40, 40, 40],
            None,
        );
        img.rect(
            margin,
            y(b / 2.0),
            margin + l * sx,
            y(-b / 2.0),
            [200, 200, 205],
            Some([90, 90, 95]),
        );
        for (i, s) in def.sheets.iter().enumerate() {
            if s.surface != surface {
                continue;
            }
            let x0 = margin + s.x_start * sx;
            let x1 = margin + (s.x_start + s.length) * sx;
            let y0 = y(s.y_center + s.width / 2.0);
            let y1 = y(s.y_center - s.width / 2.0);
            img.rect(
                x0,
                y0,
                x1,
                y1,
                PALETTE[i % PALETTE.len()],
                Some([30, 30, 30]),
            );
        }
        let xf = margin + def.shaker.position * sx;
        img.rect(
            xf - 1.0,
            y(b / 2.0) - 8.0,
            xf + 1.0,
            y(-b / 2.0) + 8.0,
            [200, 0, 0],
            None,
        );
    }
    img
}
