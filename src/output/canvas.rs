//! A small RGB raster with lines, arrows and text in an embedded 8x8 bitmap font (font8x8,
//! public domain), so figures render identically everywhere and need no system fonts.

/// The 8x8 bitmap of a character (bit `col` of row byte `row`); '?' outside ASCII.
fn glyph(ch: char) -> [u8; 8] {
    let code = if (ch as u32) < 128 {
        ch as usize
    } else {
        b'?' as usize
    };
    font8x8::legacy::BASIC_LEGACY[code]
}

/// An RGB image, row 0 at the top.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// RGB bytes, row-major.
    pub rgb: Vec<u8>,
}

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Black.
pub const BLACK: Rgb = [0, 0, 0];
/// White.
pub const WHITE: Rgb = [255, 255, 255];

impl Canvas {
    /// A canvas filled with `bg`.
    pub fn new(width: u32, height: u32, bg: Rgb) -> Self {
        let mut rgb = Vec::with_capacity((width * height * 3) as usize);
        for _ in 0..width * height {
            rgb.extend_from_slice(&bg);
        }
        Self { width, height, rgb }
    }

    /// Sets one pixel (ignored outside the canvas).
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = ((y as u32 * self.width + x as u32) * 3) as usize;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fills a rectangle.
    pub fn fill_rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: Rgb) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.put(x, y, c);
            }
        }
    }

    /// The 1 px outline of the rectangle with corner (x, y) and size w x h.
    pub fn outline(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        let (x0, y0, x1, y1) = (x as f64, y as f64, (x + w) as f64, (y + h) as f64);
        self.line(x0, y0, x1, y0, 1, c);
        self.line(x0, y1, x1, y1, 1, c);
        self.line(x0, y0, x0, y1, 1, c);
        self.line(x1, y0, x1, y1, 1, c);
    }

    /// A line of `thickness` px (Bresenham with a square brush).
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, thickness: i64, c: Rgb) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as i64).max(1);
        let r = thickness / 2;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let x = (x0 + t * (x1 - x0)).round() as i64;
            let y = (y0 + t * (y1 - y0)).round() as i64;
            for dy in -r..=(thickness - 1 - r) {
                for dx in -r..=(thickness - 1 - r) {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    /// An arrow from (x, y) of length `len` px along the unit direction (dx, dy) (y down).
    pub fn arrow(&mut self, x: f64, y: f64, dx: f64, dy: f64, len: f64, c: Rgb) {
        let (ex, ey) = (x + dx * len, y + dy * len);
        self.line(x, y, ex, ey, 1, c);
        let head = 0.35 * len;
        for s in [-1.0, 1.0] {
            let (ca, sa) = ((150f64).to_radians().cos(), (150f64).to_radians().sin() * s);
            let hx = dx * ca - dy * sa;
            let hy = dx * sa + dy * ca;
            self.line(ex, ey, ex + hx * head, ey + hy * head, 1, c);
        }
    }

    /// Text with its top-left corner at (x, y), each font pixel drawn as `scale` x `scale`.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: Rgb) {
        let mut cx = x;
        for ch in s.chars() {
            let glyph = glyph(ch);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.fill_rect(cx + col * scale, y + row as i64 * scale, scale, scale, c);
                    }
                }
            }
            cx += 8 * scale;
        }
    }

    /// Width in px of `s` at `scale`.
    pub fn text_width(s: &str, scale: i64) -> i64 {
        s.chars().count() as i64 * 8 * scale
    }

    /// Text rotated 90 degrees counter-clockwise (reading bottom to top), its glyphs' top
    /// edge at column `x`, starting at row `y` (the bottom end of the text).
    pub fn text_vertical(&mut self, x: i64, y: i64, s: &str, scale: i64, c: Rgb) {
        let mut cy = y;
        for ch in s.chars() {
            let glyph = glyph(ch);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8i64 {
                    if bits & (1 << col) != 0 {
                        self.fill_rect(
                            x + row as i64 * scale,
                            cy - (col + 1) * scale,
                            scale,
                            scale,
                            c,
                        );
                    }
                }
            }
            cy -= 8 * scale;
        }
    }

    /// PNG bytes of the canvas.
    pub fn png_bytes(&self) -> Result<Vec<u8>, image::ImageError> {
        let img = image::RgbImage::from_raw(self.width, self.height, self.rgb.clone())
            .expect("canvas buffer has width * height * 3 bytes");
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png)?;
        Ok(out.into_inner())
    }
}

/// The viridis colour map at t in [0, 1] (polynomial fit by M. Zucker, CC0).
pub fn viridis(t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    let c: [[f64; 3]; 7] = [
        [
            0.277_727_327_223_417_7,
            0.005_407_344_544_966_578,
            0.334_099_805_335_306_1,
        ],
        [
            0.105_093_043_108_577_4,
            1.404_613_529_898_575,
            1.384_590_162_594_685,
        ],
        [
            -0.330_861_828_725_556_3,
            0.214_847_559_468_213,
            0.095_095_163_028_236_59,
        ],
        [
            -4.634_230_498_983_486,
            -5.799_100_973_351_585,
            -19.332_440_956_279_87,
        ],
        [
            6.228_269_936_347_081,
            14.179_933_366_805_09,
            56.690_552_600_681_05,
        ],
        [
            4.776_384_997_670_288,
            -13.745_145_377_746_01,
            -65.353_032_633_372_34,
        ],
        [
            -5.435_455_855_934_631,
            4.645_852_612_178_535,
            26.312_435_249_583_2,
        ],
    ];
    let mut out = [0u8; 3];
    for k in 0..3 {
        let mut v = c[6][k];
        for i in (0..6).rev() {
            v = v * t + c[i][k];
        }
        out[k] = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    }
    out
}
