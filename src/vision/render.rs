//! Synthetic images of the calibration patterns: chessboards seen through a sensor model
//! (distortion included), anti-aliased by supersampling, blurred and with noise, as a lab's
//! images would be. Pixel (i, j) is centred on the sensor coordinates (i, j). The chessboard has (cols + 1) x (rows + 1) squares whose inner corners are
//! the grid's points; the square at the grid origin's outer diagonal is black.

use glam::{DAffine3, DVec2, DVec3};

use super::camera::Sensor;
use super::rig::PlanarGrid;
use rayon::prelude::*;

use crate::rng::SplitMix64;

/// How images are rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Supersamples per pixel side.
    pub supersample: usize,
    /// Gaussian blur, px (0 = none).
    pub blur_px: f64,
    /// Gaussian noise, grey levels (of 255).
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            supersample: 3,
            blur_px: 0.8,
            noise: 2.0,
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

/// Renders what `sensor` sees of the chessboard of `grid` at pose `sensor_t_grid`.
pub fn render_view(
    sensor: &Sensor,
    sensor_t_grid: &DAffine3,
    grid: &PlanarGrid,
    opts: &RenderOptions,
) -> image::GrayImage {
    let (w, h) = (sensor.width as usize, sensor.height as usize);
    let inv = sensor_t_grid.inverse();
    let origin = inv.transform_point3(DVec3::ZERO);
    let s = opts.supersample.max(1);
    let mut img = vec![0.0f64; w * h];
    img.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
        for (px, out) in row.iter_mut().enumerate() {
            let mut acc = 0.0;
            for sy in 0..s {
                for sx in 0..s {
                    // Pixel (px, py) is centred on the integer coordinates (OpenCV's convention).
                    let p = DVec2::new(
                        px as f64 - 0.5 + (sx as f64 + 0.5) / s as f64,
                        py as f64 - 0.5 + (sy as f64 + 0.5) / s as f64,
                    );
                    let n = sensor.normalised(p);
                    let dir = inv.transform_vector3(DVec3::new(n.x, n.y, 1.0));
                    let t = if dir.z.abs() > 1e-15 {
                        -origin.z / dir.z
                    } else {
                        -1.0
                    };
                    acc += if t > 0.0 {
                        let q = origin + dir * t;
                        chessboard_level(grid, q.x, q.y)
                    } else {
                        BACKGROUND
                    };
                }
            }
            *out = acc / (s * s) as f64;
        }
    });
    if opts.blur_px > 0.0 {
        img = gaussian_blur(&img, w, h, opts.blur_px);
    }
    let mut rng = SplitMix64::new(opts.seed);
    let bytes: Vec<u8> = img
        .iter()
        .map(|v| (v + opts.noise * rng.normal()).round().clamp(0.0, 255.0) as u8)
        .collect();
    image::GrayImage::from_raw(w as u32, h as u32, bytes).expect("buffer matches size")
}

/// Separable Gaussian blur with standard deviation `sigma` px (edges clamped).
pub fn gaussian_blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / sum).collect();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut a = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let xx = (x as i64 + t as i64 - r).clamp(0, w as i64 - 1) as usize;
                a += kv * img[y * w + xx];
            }
            tmp[y * w + x] = a;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut a = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let yy = (y as i64 + t as i64 - r).clamp(0, h as i64 - 1) as usize;
                a += kv * tmp[yy * w + x];
            }
            out[y * w + x] = a;
        }
    }
    out
}
