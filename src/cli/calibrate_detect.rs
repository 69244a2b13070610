//! The corners of `magswarm calibrate`: detected in a folder of images (on all cores) or in
//! the rendered views of a synthetic rig, with the model refiner's covariance per corner
//! (`corners.csv`).

use anyhow::bail;

use magswarm::vision::corner_fit::CornerFit;
use magswarm::vision::detect::{detect_corners, CornerMethod, Detection};
use magswarm::vision::render::{render_view, RenderOptions};
use magswarm::vision::rig::{Observations, Rig, SensorId, SyntheticRig};

use super::calibrate::CalibrateArgs;

/// The extensions of the images a folder may hold, in the order one is chosen when a view has
/// several: PNG (lossless) first.
const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// `<sensor>_<view>.png` (or `.jpg`, `.jpeg`) -> (sensor, view).
pub(super) fn image_name(name: &str) -> Option<(SensorId, usize)> {
    let (stem, ext) = name.rsplit_once('.')?;
    if !IMAGE_EXTENSIONS.contains(&ext) {
        return None;
    }
    let (sensor, view) = stem.rsplit_once('_')?;
    Some((SensorId::parse(sensor)?, view.parse().ok()?))
}

/// What became of one image of a folder.
enum ImageResult {
    /// No file.
    Missing,
    /// A file that is not an image: one lost view.
    Unreadable(String),
    /// An image of another size than rig.toml declares: an error (a rescaled or cropped image
    /// would calibrate "fine" with wrong intrinsics).
    WrongSize(String),
    /// The pattern's corners, or why they were not found.
    Detected(Result<Detection, String>),
}

/// Reads one image and detects the pattern in it.
fn detect_image(
    path: &std::path::Path,
    rig: &Rig,
    id: SensorId,
    method: CornerMethod,
) -> ImageResult {
    if !path.exists() {
        return ImageResult::Missing;
    }
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => return ImageResult::Unreadable(e.to_string()),
    };
    let declared = if path.extension().is_some_and(|e| e == "png") {
        image::ImageFormat::Png
    } else {
        image::ImageFormat::Jpeg
    };
    // A JPEG renamed .png: say so (the decoder's "invalid PNG signature" does not), and that
    // JPEG's block compression moves corners (docs/vision.md, "JPEG").
    if declared == image::ImageFormat::Png && bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        return ImageResult::Unreadable(
            "a JPEG file named .png; name it .jpg, or better save the camera's images as PNG \
             (lossless: JPEG's blocks move corners)"
                .into(),
        );
    }
    let img = match image::load_from_memory_with_format(&bytes, declared) {
        Ok(img) => img.to_luma8(),
        Err(e) => return ImageResult::Unreadable(e.to_string()),
    };
    let sensor = rig.sensor(id);
    if (img.width(), img.height()) != (sensor.width, sensor.height) {
        return ImageResult::WrongSize(format!(
            "{}: the image is {} x {} px, but rig.toml declares {} x {} px for {} ([sensors]); \
             give the original, uncropped images or fix rig.toml",
            path.display(),
            img.width(),
            img.height(),
            sensor.width,
            sensor.height,
            id.name()
        ));
    }
    ImageResult::Detected(detect_corners(&img, rig.grid(id), method).map_err(|e| e.to_string()))
}

/// The image of view `v` of sensor `id` in `dir`: the first of `<sensor>_<v>.png`, `.jpg`
/// and `.jpeg` that exists (the `.png` name when none does, for the note that it is missing).
fn view_image(dir: &std::path::Path, id: SensorId, v: usize) -> std::path::PathBuf {
    let named = |ext: &str| dir.join(format!("{}_{v:03}.{ext}", id.name()));
    IMAGE_EXTENSIONS
        .iter()
        .map(|e| named(e))
        .find(|p| p.exists())
        .unwrap_or_else(|| named("png"))
}

/// Detects the pattern in every image of a folder, the images on all cores (each is read
/// and searched on its own; the results are gathered in sensor and view order, so the notes and
/// the observations do not depend on the number of threads); failures are noted and the view
/// skipped.
pub(super) fn detect_folder(
    dir: &std::path::Path,
    rig: &Rig,
    views: usize,
    method: CornerMethod,
    notes: &mut Vec<String>,
    fits: &mut Fits,
) -> anyhow::Result<Observations> {
    use rayon::prelude::*;
    let jobs: Vec<(SensorId, std::path::PathBuf)> = SensorId::ALL
        .into_iter()
        .flat_map(|id| (0..views).map(move |v| (id, view_image(dir, id, v))))
        .collect();
    let results: Vec<ImageResult> = jobs
        .par_iter()
        .map(|(id, path)| detect_image(path, rig, *id, method))
        .collect();
    let mut obs = Observations {
        views,
        ..Default::default()
    };
    for ((id, path), result) in jobs.iter().zip(results) {
        let found = match result {
            ImageResult::Missing => {
                notes.push(format!("{}: no such image; view skipped", path.display()));
                None
            }
            ImageResult::Unreadable(e) => {
                notes.push(format!(
                    "{}: cannot be read as an image ({e}); view skipped",
                    path.display()
                ));
                None
            }
            ImageResult::WrongSize(message) => bail!(message),
            ImageResult::Detected(Ok(d)) => Some(d),
            ImageResult::Detected(Err(e)) => {
                notes.push(format!("{}: {e}; view skipped", path.display()));
                None
            }
        };
        push_detection(&mut obs, fits, *id, found);
    }
    Ok(obs)
}

/// Adds one view's detection (or its absence) to the observations, with the corners'
/// covariances where the refiner measured them.
fn push_detection(obs: &mut Observations, fits: &mut Fits, id: SensorId, found: Option<Detection>) {
    if let Some(d) = &found {
        fits.push((id, obs.of(id).len(), d.fits.clone()));
    }
    let cov = found.as_ref().and_then(|d| {
        let all: Option<Vec<[f64; 3]>> = d.fits.iter().map(|f| f.map(|f| f.covariance)).collect();
        all.filter(|c| !c.is_empty())
    });
    obs.covariance[id as usize].push(cov);
    obs.of_mut(id).push(found.map(|d| d.points));
}

/// The corner fits of every view detected: (sensor, view, fits).
pub(super) type Fits = Vec<(SensorId, usize, Vec<Option<CornerFit>>)>;

/// `corners.csv`: every detected corner with the model refiner's 1-sigma, covariance and fit
/// residual (empty cells where the gradient refiner was used or the fit failed).
pub(super) fn corners_csv(obs: &Observations, fits: &Fits) -> String {
    let mut s = String::from(
        "sensor,view,point,u_px,v_px,sigma_u_px,sigma_v_px,cov_uv_px2,fit_residual_grey,fit_blur_px\n",
    );
    for (id, view, f) in fits {
        let Some(points) = obs.of(*id).get(*view).and_then(|p| p.as_ref()) else {
            continue;
        };
        for (k, p) in points.iter().enumerate() {
            let extra = match f.get(k).copied().flatten() {
                Some(c) => format!(
                    "{:.6},{:.6},{:.3e},{:.3},{:.3}",
                    c.covariance[0].sqrt(),
                    c.covariance[2].sqrt(),
                    c.covariance[1],
                    c.residual,
                    c.blur_px
                ),
                None => ",,,,".into(),
            };
            s += &format!("{},{view},{k},{:.6},{:.6},{extra}\n", id.name(), p.x, p.y);
        }
    }
    s
}

/// A rendered view as its file: name, bytes (PNG, or JPEG of quality `jpeg`) and the image
/// those bytes decode to, which is the one detected.
fn encoded(
    img: image::GrayImage,
    id: SensorId,
    v: usize,
    jpeg: Option<u8>,
) -> anyhow::Result<(String, Vec<u8>, image::GrayImage)> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    let Some(quality) = jpeg else {
        img.write_to(&mut bytes, image::ImageFormat::Png)?;
        return Ok((format!("{}_{v:03}.png", id.name()), bytes.into_inner(), img));
    };
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality).encode_image(&img)?;
    let bytes = bytes.into_inner();
    let decoded = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)?.to_luma8();
    Ok((format!("{}_{v:03}.jpg", id.name()), bytes, decoded))
}

/// Renders every view of a synthetic rig and detects the corners in the images.
pub(super) fn render_and_detect(
    syn: &SyntheticRig,
    args: &CalibrateArgs,
    rendered: &mut Vec<(String, Vec<u8>)>,
    notes: &mut Vec<String>,
    fits: &mut Fits,
) -> anyhow::Result<Observations> {
    for (flag, v) in [
        ("--render-blur", args.render_blur),
        ("--render-noise", args.render_noise),
        ("--render-defocus", args.render_defocus),
    ] {
        if !(v.is_finite() && (0.0..=50.0).contains(&v)) {
            bail!("{flag} must be from 0 to 50, got {v}");
        }
    }
    if !(args.render_illumination.is_finite() && (0.0..=0.9).contains(&args.render_illumination)) {
        bail!(
            "--render-illumination must be from 0 (even) to 0.9 (the far side 10 % as bright), got {}",
            args.render_illumination
        );
    }
    if let Some(q) = args.render_jpeg.filter(|q| !(1..=100).contains(q)) {
        bail!("--render-jpeg is a JPEG quality from 1 to 100, got {q}");
    }
    let opts = RenderOptions {
        seed: args.seed,
        blur_px: args.render_blur,
        noise: args.render_noise,
        illumination: args.render_illumination,
        defocus_px: args.render_defocus,
    };
    let mut obs = Observations {
        views: syn.views.len(),
        ..Default::default()
    };
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let total = 3 * syn.views.len();
    for id in SensorId::ALL {
        for (v, view) in syn.views.iter().enumerate() {
            if terminal {
                eprint!(
                    "\rcalibrate: rendering and detecting image {} of {total}",
                    rendered.len() + 1
                );
            }
            let t = syn.truth.sensor_t_grid(id, view);
            let view_opts = RenderOptions {
                seed: opts.seed ^ (v as u64 * 3 + id as u64),
                ..opts
            };
            let img = render_view(syn.truth.sensor(id), &t, syn.truth.grid(id), &view_opts);
            let (name, bytes, img) = encoded(img, id, v, args.render_jpeg)?;
            let found = match detect_corners(&img, syn.truth.grid(id), args.corners) {
                Ok(d) => Some(d),
                Err(e) => {
                    notes.push(format!("{name}: {e}; view skipped"));
                    None
                }
            };
            push_detection(&mut obs, fits, id, found);
            rendered.push((name, bytes));
        }
    }
    if terminal {
        eprintln!();
    }
    Ok(obs)
}
