//! Synthetic images of the calibration patterns: chessboards seen through a sensor model
//! (distortion included), integrated exactly over each pixel's area, blurred and with noise,
//! as a lab's images would be. Pixel (i, j) is centred on the sensor coordinates (i, j). The chessboard has (cols + 1) x (rows + 1) squares whose inner corners are
//! the grid's points; the square at the grid origin's outer diagonal is black.

use glam::{DAffine3, DVec2, DVec3};

use super::camera::Sensor;
use super::rig::PlanarGrid;
use rayon::prelude::*;

use crate::rng::SplitMix64;

/// How images are rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Gaussian blur, px (0 = none).
    pub blur_px: f64,
    /// Gaussian noise, grey levels (of 255).
    pub noise: f64,
    /// Uneven illumination: the image's brightness falls linearly by this fraction from one
    /// side of the image to the other (0 = even), in a direction drawn from the seed.
    pub illumination: f64,
    /// Defocus: the blur grows linearly across the image from `blur_px` to `blur_px +
    /// defocus_px`, along a direction drawn from the seed (0 = the same blur everywhere). A
    /// board tilted against the focal plane, as a microscope's shallow depth of field sees it,
    /// is sharp along one line and blurred in proportion to the distance from it.
    pub defocus_px: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            blur_px: 0.8,
            noise: 2.0,
            illumination: 0.0,
            defocus_px: 0.0,
            seed: 1,
        }
    }
}

const BLACK: f64 = 30.0;
const WHITE: f64 = 225.0;
const BACKGROUND: f64 = 128.0;

/// The grey level of pattern-plane point (x, y) (m) of a chessboard for `grid`.
pub fn chessboard_level(grid: &PlanarGrid, x: f64, y: f64) -> f64 {
    let i = (x / grid.pitch + 1.0).floor();
    let j = (y / grid.pitch + 1.0).floor();
    let (ni, nj) = ((grid.cols + 1) as f64, (grid.rows + 1) as f64);
    if i < 0.0 || j < 0.0 || i >= ni || j >= nj {
        // A white margin of one square, then background.
        if i >= -1.0 && j >= -1.0 && i < ni + 1.0 && j < nj + 1.0 {
            return WHITE;
        }
        return BACKGROUND;
    }
    if (i as i64 + j as i64) % 2 == 0 {
        BLACK
    } else {
        WHITE
    }
}

/// Sub-cells per pixel side of the rendering: the scene is integrated exactly over cells of
/// 1/4 px, blurred on that grid and summed into pixels.
const FINE: usize = 4;

/// Renders what `sensor` sees of the chessboard of `grid` at pose `sensor_t_grid`.
///
/// As optics and a sensor make an image: the scene blurred (the optics' Gaussian), then
/// integrated over each pixel's area, then noised and quantised. The scene's mean over every
/// cell of a grid `FINE` times finer than the pixels is exact (each cell's footprint clipped
/// against the squares), the blur is applied on that grid and the cells summed into pixels.
/// Why not coarser: point samples, or exact pixel means blurred at the pixel scale, misplace an
/// edge by a periodic function of its sub-pixel position (an edge 0.3 px from a pixel centre
/// drawn as if 0.54 px away with one point sample per pixel, 0.16 px with 3 x 3), which moved
/// rendered corners by 0.05-0.07 px RMS with 3 x 3 samples and 0.012-0.016 px with exact pixel
/// means, more than the detectors' own errors; the error falls as the square of the cell
/// (docs/vision.md, "The renderer").
pub fn render_view(
    sensor: &Sensor,
    sensor_t_grid: &DAffine3,
    grid: &PlanarGrid,
    opts: &RenderOptions,
) -> image::GrayImage {
    let img = if opts.defocus_px > 0.0 {
        render_defocused(sensor, sensor_t_grid, grid, opts)
    } else {
        render_clean(sensor, sensor_t_grid, grid, opts.blur_px)
    };
    add_noise(&img, sensor.width, sensor.height, opts)
}

/// The blur levels of a defocused image are at most this far apart, px: each pixel
/// interpolates linearly between the two levels around its own blur.
const DEFOCUS_STEP_PX: f64 = 0.25;

/// Mixed into a view's seed for the direction of its defocus, so that the noise (and the
/// illumination's direction) drawn from the seed itself stay as without defocus.
const DEFOCUS_SEED: u64 = 0xDEF0_C05E_D0F0_C05E;

/// The noise-free image of a view whose blur grows across it ([`RenderOptions::defocus_px`]):
/// the exact cell means blurred at levels from `blur_px` to `blur_px + defocus_px`, and each
/// pixel between the two levels around its own blur.
pub fn render_defocused(
    sensor: &Sensor,
    sensor_t_grid: &DAffine3,
    grid: &PlanarGrid,
    opts: &RenderOptions,
) -> Vec<f64> {
    let (w, h) = (sensor.width as usize, sensor.height as usize);
    let s = FINE;
    let fine = cell_means(sensor, sensor_t_grid, grid, s);
    let steps = (opts.defocus_px / DEFOCUS_STEP_PX).ceil().max(1.0) as usize;
    let levels: Vec<Vec<f64>> = (0..=steps)
        .map(|k| {
            let blur = opts.blur_px + opts.defocus_px * k as f64 / steps as f64;
            blur_and_bin(&fine, w, h, s, blur * s as f64)
        })
        .collect();
    let ramp = Ramp::drawn(
        sensor.width,
        sensor.height,
        &mut SplitMix64::new(opts.seed ^ DEFOCUS_SEED),
    );
    (0..w * h)
        .map(|i| {
            let f = ramp.fraction(i) * steps as f64;
            let k = (f.floor() as usize).min(steps - 1);
            let t = f - k as f64;
            levels[k][i] * (1.0 - t) + levels[k + 1][i] * t
        })
        .collect()
}

/// A linear ramp across an image in a drawn direction: 0 at the image's first corner along
/// it, 1 at the last.
struct Ramp {
    dir: DVec2,
    lo: f64,
    span: f64,
    width: usize,
}

impl Ramp {
    /// A ramp of an image of `width x height` px in a direction drawn from `rng`.
    fn drawn(width: u32, height: u32, rng: &mut SplitMix64) -> Self {
        let angle = 2.0 * std::f64::consts::PI * rng.unit();
        Self::along(width, height, angle)
    }

    /// A ramp at `angle` (rad from the image's x axis).
    fn along(width: u32, height: u32, angle: f64) -> Self {
        let (w, h) = (width as f64, height as f64);
        let dir = DVec2::new(angle.cos(), angle.sin());
        let span = (w * dir.x.abs() + h * dir.y.abs()).max(1.0);
        let lo = [0.0, w]
            .iter()
            .flat_map(|x| [0.0, h].map(|y| DVec2::new(*x, y).dot(dir)))
            .fold(f64::INFINITY, f64::min);
        Self {
            dir,
            lo,
            span,
            width: width as usize,
        }
    }

    /// The ramp at pixel `i` (row major), from 0 to 1.
    fn fraction(&self, i: usize) -> f64 {
        let p = DVec2::new((i % self.width) as f64, (i / self.width) as f64);
        ((p.dot(self.dir) - self.lo) / self.span).clamp(0.0, 1.0)
    }
}

/// The noise-free image of [`render_view`] before quantisation (grey levels, row major), for
/// drawing many noisy images of one view ([`add_noise`]).
pub fn render_clean(
    sensor: &Sensor,
    sensor_t_grid: &DAffine3,
    grid: &PlanarGrid,
    blur_px: f64,
) -> Vec<f64> {
    let (w, h) = (sensor.width as usize, sensor.height as usize);
    let s = FINE;
    let fine = cell_means(sensor, sensor_t_grid, grid, s);
    blur_and_bin(&fine, w, h, s, blur_px * s as f64)
}

/// A noise-free image with Gaussian noise of `opts.noise` grey levels (seeded by `opts.seed`)
/// added, quantised to 8 bits.
pub fn add_noise(img: &[f64], width: u32, height: u32, opts: &RenderOptions) -> image::GrayImage {
    let mut rng = SplitMix64::new(opts.seed);
    // The ramp's direction is drawn only when there is a ramp: an even image's noise is then
    // the same as without the option.
    let ramp = if opts.illumination != 0.0 {
        Ramp::drawn(width, height, &mut rng)
    } else {
        Ramp::along(width, height, 0.0)
    };
    let bytes: Vec<u8> = img
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let gain = 1.0 - opts.illumination * ramp.fraction(i);
            (v * gain + opts.noise * rng.normal())
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect();
    image::GrayImage::from_raw(width, height, bytes).expect("buffer matches size")
}

/// Where the ray through sensor coordinates `p` meets the pattern's plane, in its frame (m);
/// `None` where it does not (behind the sensor or parallel).
fn on_plane(sensor: &Sensor, grid_t_sensor: &DAffine3, p: DVec2) -> Option<DVec2> {
    let origin = grid_t_sensor.translation;
    let n = sensor.normalised(p);
    let dir = grid_t_sensor.transform_vector3(DVec3::new(n.x, n.y, 1.0));
    if dir.z.abs() < 1e-15 {
        return None;
    }
    let t = -origin.z / dir.z;
    (t > 0.0).then(|| (origin + dir * t).truncate())
}

/// The exact mean grey level over every cell of a grid `s` times finer than the pixels, row
/// major ((w s) x (h s)): each cell's footprint on the pattern's plane (a quadrilateral)
/// clipped against the pattern's squares. The pixels' corners are traced through the lens;
/// the cells' corners within a pixel are interpolated bilinearly between them (over one pixel
/// the lens and perspective bend the footprint by ~1e-4 px).
fn cell_means(sensor: &Sensor, sensor_t_grid: &DAffine3, grid: &PlanarGrid, s: usize) -> Vec<f64> {
    let (w, h) = (sensor.width as usize, sensor.height as usize);
    let inv = sensor_t_grid.inverse();
    // The pixels' corners, (w + 1) x (h + 1), at half-integer sensor coordinates.
    let corners: Vec<Option<DVec2>> = (0..(w + 1) * (h + 1))
        .into_par_iter()
        .map(|i| {
            let p = DVec2::new((i % (w + 1)) as f64 - 0.5, (i / (w + 1)) as f64 - 0.5);
            on_plane(sensor, &inv, p)
        })
        .collect();
    let mut fine = vec![BACKGROUND; w * s * h * s];
    fine.par_chunks_mut(w * s)
        .enumerate()
        .for_each(|(fy, row)| {
            let (y, sy) = (fy / s, fy % s);
            for x in 0..w {
                let c = |dx: usize, dy: usize| corners[(y + dy) * (w + 1) + x + dx];
                let (Some(a), Some(b), Some(c), Some(d)) = (c(0, 0), c(1, 0), c(1, 1), c(0, 1))
                else {
                    continue;
                };
                // Bilinear position of the fraction (u, v) of the pixel.
                let at = |u: f64, v: f64| {
                    (a * (1.0 - u) + b * u) * (1.0 - v) + (d * (1.0 - u) + c * u) * v
                };
                let cells = &mut row[x * s..x * s + s];
                if let Some(level) = single_square(grid, [a, b, c, d]) {
                    cells.fill(level);
                    continue;
                }
                let (v0, v1) = (sy as f64 / s as f64, (sy + 1) as f64 / s as f64);
                for (sx, cell) in cells.iter_mut().enumerate() {
                    let (u0, u1) = (sx as f64 / s as f64, (sx + 1) as f64 / s as f64);
                    *cell = footprint_mean(grid, [at(u0, v0), at(u1, v0), at(u1, v1), at(u0, v1)]);
                }
            }
        });
    fine
}

/// The index of the pattern's square (row or column, from -1 at the margin) holding
/// pattern-plane coordinate `v` (m).
fn square_index(grid: &PlanarGrid, v: f64) -> f64 {
    (v / grid.pitch + 1.0).floor()
}

/// The grey level of square (i, j), from its centre.
fn square_level(grid: &PlanarGrid, i: f64, j: f64) -> f64 {
    chessboard_level(grid, (i - 0.5) * grid.pitch, (j - 0.5) * grid.pitch)
}

/// The index range of the squares the bounding box of `q` spans: (i0, i1, j0, j1).
fn squares_spanned(grid: &PlanarGrid, q: &[DVec2; 4]) -> (f64, f64, f64, f64) {
    let (lo, hi) = q.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let c = |v: f64| square_index(grid, v);
    (c(lo.x), c(hi.x), c(lo.y), c(hi.y))
}

/// The level of the square holding all of the quadrilateral `q`, if one does.
fn single_square(grid: &PlanarGrid, q: [DVec2; 4]) -> Option<f64> {
    let (i0, i1, j0, j1) = squares_spanned(grid, &q);
    (i0 == i1 && j0 == j1).then(|| square_level(grid, i0, j0))
}

/// The mean grey level of the pattern over the quadrilateral `q` (pattern-plane metres).
fn footprint_mean(grid: &PlanarGrid, q: [DVec2; 4]) -> f64 {
    let (i0, i1, j0, j1) = squares_spanned(grid, &q);
    let level = |i: f64, j: f64| square_level(grid, i, j);
    if i0 == i1 && j0 == j1 {
        return level(i0, j0);
    }
    let total = polygon_area(&q);
    if total <= 0.0 {
        return level(i0, j0);
    }
    let mut acc = 0.0;
    let mut j = j0;
    while j <= j1 {
        let mut i = i0;
        while i <= i1 {
            let rect = [
                (i - 1.0) * grid.pitch,
                i * grid.pitch,
                (j - 1.0) * grid.pitch,
                j * grid.pitch,
            ];
            acc += polygon_area(&clip_to_rect(&q, rect)) * level(i, j);
            i += 1.0;
        }
        j += 1.0;
    }
    acc / total
}

/// `poly` clipped to the rectangle `[x0, x1, y0, y1]` (Sutherland-Hodgman; `poly` convex).
fn clip_to_rect(poly: &[DVec2], rect: [f64; 4]) -> Vec<DVec2> {
    let mut out: Vec<DVec2> = poly.to_vec();
    // Each edge as (axis, bound, keep the side below the bound?).
    for (axis, bound, below) in [
        (0, rect[0], false),
        (0, rect[1], true),
        (1, rect[2], false),
        (1, rect[3], true),
    ] {
        let inside = |p: DVec2| {
            let v = if axis == 0 { p.x } else { p.y };
            if below {
                v <= bound
            } else {
                v >= bound
            }
        };
        let input = std::mem::take(&mut out);
        for (k, &cur) in input.iter().enumerate() {
            let prev = input[(k + input.len() - 1) % input.len()];
            let (ci, pi) = (inside(cur), inside(prev));
            if ci != pi {
                let (a, b) = if axis == 0 {
                    (prev.x, cur.x)
                } else {
                    (prev.y, cur.y)
                };
                let t = (bound - a) / (b - a);
                out.push(prev + (cur - prev) * t);
            }
            if ci {
                out.push(cur);
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// The unsigned area of a simple polygon (shoelace).
fn polygon_area(p: &[DVec2]) -> f64 {
    let n = p.len();
    if n < 3 {
        return 0.0;
    }
    0.5 * (0..n)
        .map(|k| p[k].perp_dot(p[(k + 1) % n]))
        .sum::<f64>()
        .abs()
}

/// The fine image (`(w s) x (h s)`) blurred by a Gaussian of `sigma` fine cells and summed
/// into `w x h` pixels: in each direction one pass with the blur kernel and the pixel's box
/// combined (`c_m = sum_j k_(m - j)`, evaluated at the pixels only), the same sums as blurring
/// the fine grid and then binning it, in a fifth of the work. Edges clamped. The kernel spans
/// 4 sigma: at 3 the Gaussian's missing tails (0.27 % of its mass) left edges 0.5 grey levels
/// off their closed form 3 sigma away.
fn blur_and_bin(fine: &[f64], w: usize, h: usize, s: usize, sigma: f64) -> Vec<f64> {
    binned_blur(fine, w, h, s, &gaussian_kernel(sigma, 4.0))
}

/// The normalised Gaussian of standard deviation `sigma` (samples) over `span` sigma each
/// side; `[1]` for no blur.
fn gaussian_kernel(sigma: f64, span: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return vec![1.0];
    }
    let r = (span * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.iter().map(|v| v / sum).collect()
}

/// `fine` convolved with the odd-length kernel `k` and binned by `s` in each direction.
fn binned_blur(fine: &[f64], w: usize, h: usize, s: usize, k: &[f64]) -> Vec<f64> {
    let r = (k.len() / 2) as i64;
    let c: Vec<f64> = (0..k.len() + s - 1)
        .map(|m| {
            (0..s)
                .filter_map(|j| m.checked_sub(j).and_then(|i| k.get(i)))
                .sum::<f64>()
                / s as f64
        })
        .collect();
    let (fw, fh) = (w * s, h * s);
    // Along x: fh rows of w pixels.
    let mut tmp = vec![0.0; w * fh];
    tmp.par_chunks_mut(w).enumerate().for_each(|(fy, row)| {
        let src = &fine[fy * fw..fy * fw + fw];
        for (px, out) in row.iter_mut().enumerate() {
            let x0 = (px * s) as i64 - r;
            *out = c
                .iter()
                .enumerate()
                .map(|(m, cm)| cm * src[(x0 + m as i64).clamp(0, fw as i64 - 1) as usize])
                .sum();
        }
    });
    // Along y: h rows of pixels, each from the fine rows its kernel spans.
    let mut img = vec![0.0; w * h];
    img.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
        let y0 = (py * s) as i64 - r;
        for (m, cm) in c.iter().enumerate() {
            let fy = (y0 + m as i64).clamp(0, fh as i64 - 1) as usize;
            for (o, v) in row.iter_mut().zip(&tmp[fy * w..fy * w + w]) {
                *o += cm * v;
            }
        }
    });
    img
}

/// Separable Gaussian blur with standard deviation `sigma` px (edges clamped; the kernel
/// spans 3 sigma, as the detector's smoothing was measured with).
pub fn gaussian_blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    binned_blur(img, w, h, 1, &gaussian_kernel(sigma, 3.0))
}
