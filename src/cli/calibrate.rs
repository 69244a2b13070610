//! `magswarm calibrate`: the hybrid vision calibration of section 3 from detected point lists
//! (or a synthetic rig with known truth), with the Table 1 analogue as a report.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;

use magswarm::plot::{Figure, Panel, Swatch};

/// Colours of the two microscopes' residuals.
const MIC1: [u8; 3] = [30, 60, 220];
const MIC2: [u8; 3] = [210, 30, 30];
use magswarm::output::write_atomic;
use magswarm::vision::calibrate::{calibrate, microscope_residuals, Calibration};
use magswarm::vision::detect::CornerMethod;

use super::calibrate_detect::{corners_csv, detect_folder, image_name, render_and_detect, Fits};
use magswarm::vision::files::{
    calibration_toml, observations_csv, parse_observations, parse_rig, parse_synthetic, rig_toml,
    synthetic_toml,
};
use magswarm::vision::report::{report, ReportInput};
use magswarm::vision::report_precision::uncertainty_toml;
use magswarm::vision::rig::{Observations, Rig, SensorId, SyntheticRig};

/// Arguments of `magswarm calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// A folder with `rig.toml` (patterns, link, image sizes) and `observations.csv`
    /// (`sensor,view,point,u,v`).
    #[arg(long, conflicts_with = "synthetic")]
    pub points: Option<PathBuf>,
    /// A folder with `rig.toml` and images `<sensor>_<view>.png` or `.jpg` (sensor camera, mic1, mic2;
    /// view 000, 001, ...) of the chessboards; corners are detected, failed views skipped.
    #[arg(long, conflicts_with_all = ["points", "synthetic"])]
    pub images: Option<PathBuf>,
    /// Calibrate a synthetic rig with known truth (the paper's case) and report every
    /// parameter's error.
    #[arg(long)]
    pub synthetic: bool,
    /// With --synthetic: render the views as images (blur and noise: --render-blur,
    /// --render-noise) into OUT/images and calibrate from the corners detected in them.
    #[arg(long, requires = "synthetic")]
    pub render: bool,
    /// With --synthetic: the rig's truth and views from this file (as written to
    /// OUT/synthetic.toml) instead of the built-in paper configuration.
    #[arg(long, requires = "synthetic")]
    pub spec: Option<PathBuf>,
    /// Views of the linked pattern (synthetic).
    #[arg(long, default_value_t = 20)]
    pub views: usize,
    /// Gaussian pixel noise of the detected points, px (synthetic).
    #[arg(long, default_value_t = 0.3)]
    pub noise_px: f64,
    /// How corners are refined: `model` (a fit of the blurred junction to the image, with a
    /// covariance per corner that weights the bundle adjustment) or `gradient` (OpenCV
    /// cornerSubPix's condition; unweighted).
    #[arg(long, default_value = "model")]
    pub corners: CornerMethod,
    /// With --render: the optics' Gaussian blur, px.
    #[arg(long, default_value_t = 0.8, requires = "render")]
    pub render_blur: f64,
    /// With --render: the image noise, grey levels (of 255).
    #[arg(long, default_value_t = 2.0, requires = "render")]
    pub render_noise: f64,
    /// With --render: uneven illumination, the fraction by which the brightness falls across
    /// each image (0 = even; the direction drawn per image).
    #[arg(long, default_value_t = 0.0, requires = "render")]
    pub render_illumination: f64,
    /// With --render: defocus, px: the blur grows linearly across each image from
    /// --render-blur to --render-blur plus this (a board tilted against a shallow depth of
    /// field; the direction drawn per image).
    #[arg(long, default_value_t = 0.0, requires = "render")]
    pub render_defocus: f64,
    /// With --render: write the views as JPEG of this quality (1-100) instead of PNG, and
    /// detect the corners in the decoded JPEG, as a camera that saves JPEG would give them.
    #[arg(long, requires = "render")]
    pub render_jpeg: Option<u8>,
    /// Seed of the synthetic poses and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The output folder and the figures' formats.
    #[command(flatten)]
    pub output: super::args::OutputArgs,
}

fn residual_plot(title: &str, res: &[(glam::DVec2, [u8; 3])]) -> Figure {
    let mut r: Vec<f64> = res.iter().map(|(d, _)| d.x.abs().max(d.y.abs())).collect();
    r.sort_by(f64::total_cmp);
    let lim = r.get(r.len() * 99 / 100).copied().unwrap_or(1.0).max(1e-6) * 1.1;
    let outside = r.iter().filter(|v| **v > lim).count();
    let mut panel = Panel {
        u_range: [-lim, lim],
        v_range: [-lim, lim],
        u_label: "du (px)".into(),
        v_label: "dv (px)".into(),
        title: title.into(),
        dots: res.iter().map(|(d, c)| (d.x, d.y, *c)).collect(),
        dot_size: 4,
        axis_factor: 1.0,
        width: 420,
        ..Panel::default()
    };
    panel.legend(Swatch::Dots(MIC1), "microscope 1");
    panel.legend(Swatch::Dots(MIC2), "microscope 2");
    if outside > 0 {
        panel.legend(
            Swatch::Dots([255, 255, 255]),
            format!("{outside} of {} beyond the axes, not drawn", res.len()),
        );
    }
    panel.into()
}

/// The calibration's inputs, however they were given.
struct Inputs {
    /// The pattern geometry.
    pattern: Rig,
    /// Observed (or detected) points.
    obs: Observations,
    /// The synthetic truth, if any.
    truth: Option<SyntheticRig>,
    /// Images rendered for `--synthetic --render`, as (file name, PNG or JPEG bytes).
    rendered: Vec<(String, Vec<u8>)>,
    /// Skipped images and views.
    notes: Vec<String>,
    /// The corner fits of detected views.
    fits: Fits,
}

/// Reads `DIR/rig.toml`.
fn read_rig(dir: &std::path::Path) -> anyhow::Result<Rig> {
    let rp = dir.join("rig.toml");
    let text =
        std::fs::read_to_string(&rp).with_context(|| format!("cannot read {}", rp.display()))?;
    parse_rig(&text, &rp.display().to_string()).with_context(|| format!("in {}", rp.display()))
}

/// `--images DIR`: rig.toml and chessboard images, corners detected.
fn from_images(dir: &std::path::Path, method: CornerMethod) -> anyhow::Result<Inputs> {
    let rig = read_rig(dir)?;
    let rp = dir.join("rig.toml");
    for (id, key) in [
        (SensorId::Camera, "pattern.big"),
        (SensorId::Mic1, "pattern.small"),
    ] {
        let g = rig.grid(id);
        if (g.cols + g.rows) % 2 == 0 {
            bail!(
                "{}: {key} has cols = {} and rows = {} (corners); detection needs cols + rows \
                 odd, so that a half turn of the board is not ambiguous",
                rp.display(),
                g.cols,
                g.rows
            );
        }
    }
    let mut views = 0;
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if let Some((_, v)) = image_name(&name) {
            views = views.max(v + 1);
        }
    }
    if views == 0 {
        bail!(
            "{}: no images named <sensor>_<view>.png or .jpg (e.g. camera_000.png, mic1_000.png)",
            dir.display()
        );
    }
    let mut notes = Vec::new();
    let mut fits = Fits::new();
    let obs = detect_folder(dir, &rig, views, method, &mut notes, &mut fits)?;
    Ok(Inputs {
        pattern: rig,
        obs,
        truth: None,
        rendered: Vec::new(),
        notes,
        fits,
    })
}

/// `--points DIR`: rig.toml and observations.csv.
fn from_points(dir: &std::path::Path) -> anyhow::Result<Inputs> {
    let rig = read_rig(dir)?;
    let op = dir.join("observations.csv");
    let text =
        std::fs::read_to_string(&op).with_context(|| format!("cannot read {}", op.display()))?;
    let obs = parse_observations(&text, &op.display().to_string(), &rig)?;
    Ok(Inputs {
        pattern: rig,
        obs,
        truth: None,
        rendered: Vec::new(),
        notes: Vec::new(),
        fits: Fits::new(),
    })
}

/// `--synthetic`: the paper's rig (or `--spec`), observed with noise or rendered and detected.
fn synthetic(args: &CalibrateArgs) -> anyhow::Result<Inputs> {
    if args.views < 3 || args.views > 1000 {
        bail!("--views must be from 3 to 1000, got {}", args.views);
    }
    if !(args.noise_px.is_finite() && args.noise_px >= 0.0) {
        bail!(
            "--noise-px must be a non-negative number of pixels, got {}",
            args.noise_px
        );
    }
    let syn = match &args.spec {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            parse_synthetic(&text, &path.display().to_string())?
        }
        None => SyntheticRig::paper(args.views, args.seed),
    };
    let mut notes = Vec::new();
    let mut rendered = Vec::new();
    let mut fits = Fits::new();
    let obs = if args.render {
        render_and_detect(&syn, args, &mut rendered, &mut notes, &mut fits)?
    } else {
        syn.observe(args.noise_px, args.seed)
    };
    Ok(Inputs {
        pattern: syn.truth.clone(),
        obs,
        truth: Some(syn),
        rendered,
        notes,
        fits,
    })
}

/// The residual plots before and after bundle adjustment.
fn residual_plots(
    cal: &Calibration,
    obs: &Observations,
    formats: &super::figure_out::Formats,
) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let mut files = Vec::new();
    for (when, rig, views) in [
        ("before", &cal.initial, &cal.views_initial),
        ("after", &cal.adjusted, &cal.views_adjusted),
    ] {
        let mut pts = Vec::new();
        for (id, col) in [(SensorId::Mic1, MIC1), (SensorId::Mic2, MIC2)] {
            pts.extend(
                microscope_residuals(rig, id, views, obs)
                    .into_iter()
                    .map(|d| (d, col)),
            );
        }
        let title = format!("Microscope reprojection residuals {when} bundle adjustment");
        let fig = residual_plot(&title, &pts);
        for &f in &formats.0 {
            files.push((
                format!("residuals_{when}.{}", f.extension()),
                fig.encode(f)?,
            ));
        }
    }
    Ok(files)
}

/// The data files of a calibration: the result with its 1-sigma, the corners, and for a
/// synthetic rig its truth, the exact corners and the inputs.
fn data_files(
    args: &CalibrateArgs,
    cal: &Calibration,
    pattern: &Rig,
    obs: &Observations,
    truth: Option<&SyntheticRig>,
    fits: &Fits,
) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = vec![(
        "calibration.toml".into(),
        (calibration_toml(&cal.adjusted) + "\n" + &uncertainty_toml(cal)).into_bytes(),
    )];
    if !fits.is_empty() {
        files.push(("corners.csv".into(), corners_csv(obs, fits).into_bytes()));
    }
    if args.images.is_some() {
        // The detected points, in the format of `--points`.
        files.push((
            "observations.csv".into(),
            observations_csv(obs).into_bytes(),
        ));
    }
    if let Some(syn) = truth {
        // The exact projections of every grid point, for checking a detector.
        let exact = syn.observe(0.0, args.seed);
        files.push((
            "true_corners.csv".into(),
            observations_csv(&exact).into_bytes(),
        ));
        files.push(("true_poses.csv".into(), true_poses_csv(syn).into_bytes()));
        files.push(("synthetic.toml".into(), synthetic_toml(syn).into_bytes()));
        files.push(("rig.toml".into(), rig_toml(pattern).into_bytes()));
        files.push((
            "observations.csv".into(),
            observations_csv(obs).into_bytes(),
        ));
        files.push(("truth.toml".into(), calibration_toml(pattern).into_bytes()));
    }
    files
}

/// `true_poses.csv`: every view's true pose of its grid in each sensor's frame
/// (`sensor_T_grid`: a unit quaternion x, y, z, w and a translation, m), so that another
/// renderer can draw the views, those whose board leaves the image included.
fn true_poses_csv(syn: &SyntheticRig) -> String {
    let mut s = String::from("sensor,view,qx,qy,qz,qw,tx_m,ty_m,tz_m\n");
    for id in SensorId::ALL {
        for (v, view) in syn.views.iter().enumerate() {
            let pose = syn.truth.sensor_t_grid(id, view);
            let q = glam::DQuat::from_mat3(&pose.matrix3).normalize();
            let p = pose.translation;
            s += &format!(
                "{},{v},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
                id.name(),
                q.x,
                q.y,
                q.z,
                q.w,
                p.x,
                p.y,
                p.z
            );
        }
    }
    s
}

/// The report's sentence on where the points came from; for rendered images, a note of how
/// they were drawn and refined first among the notes.
fn provenance(args: &CalibrateArgs, synthetic: bool, notes: &mut Vec<String>) -> String {
    let provenance = match (synthetic, args.render) {
        (true, false) => format!(
            " Synthetic rig, seed {}, Gaussian pixel noise {} px on the points.",
            args.seed, args.noise_px
        ),
        (true, true) => format!(
            " Synthetic rig, seed {}, points detected in rendered images.",
            args.seed
        ),
        (false, _) => String::new(),
    };
    if args.render {
        notes.insert(
            0,
            format!(
                "Points detected in rendered images (blur {} px{}, noise {} grey levels{}; \
                 corners refined by the {} method), not drawn with --noise-px.",
                args.render_blur,
                if args.render_defocus > 0.0 {
                    format!(" growing by {} px across each image", args.render_defocus)
                } else {
                    String::new()
                },
                args.render_noise,
                args.render_jpeg
                    .map(|q| format!(", saved as JPEG of quality {q}"))
                    .unwrap_or_default(),
                args.corners
            ),
        );
    }
    provenance
}

/// Runs `calibrate`.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let inputs = match (&args.points, &args.images, args.synthetic) {
        (None, Some(dir), false) => from_images(dir, args.corners)?,
        (Some(dir), None, false) => from_points(dir)?,
        (None, None, true) => synthetic(args)?,
        _ => bail!("give one of --points DIR (rig.toml + observations.csv), --images DIR (rig.toml + PNG) or --synthetic"),
    };
    let Inputs {
        pattern,
        obs,
        truth,
        rendered,
        mut notes,
        fits,
    } = inputs;
    // Every image or view that was dropped is said on the terminal (and, for a run that
    // succeeds, in report.md too).
    for n in &notes {
        log::info!("{n}");
    }
    let t_cal = Instant::now();
    let cal: Calibration = match calibrate(&pattern, &obs) {
        Ok(c) => c,
        Err(e) => {
            let mut err = anyhow::Error::from(e);
            if args.synthetic && args.noise_px > 5.0 {
                err = err.context(format!(
                    "--noise-px {} is far above what a corner detector delivers (about 0.1-1 px); \
                     at that noise the views carry no usable geometry",
                    args.noise_px
                ));
            }
            return Err(err);
        }
    };
    let cal_s = t_cal.elapsed().as_secs_f64();
    let input_list = input_files(args.points.as_ref().or(args.images.as_ref()));
    let input_list: Vec<&std::path::Path> = input_list.iter().map(PathBuf::as_path).collect();
    let mut staged = super::staged_out(&args.output.out, &input_list)?;
    let mut files = data_files(args, &cal, &pattern, &obs, truth.as_ref(), &fits);
    let provenance = provenance(args, truth.is_some(), &mut notes);
    let report = report(&ReportInput {
        calibration: &cal,
        observations: &obs,
        pattern: &pattern,
        truth: truth.as_ref(),
        provenance,
        notes: &notes,
        calibration_seconds: cal_s,
    });
    files.push(("report.md".into(), report.markdown.clone().into_bytes()));
    files.push((
        "report.json".into(),
        serde_json::to_string_pretty(&report.json)?.into_bytes(),
    ));
    let t_fig = Instant::now();
    files.extend(residual_plots(&cal, &obs, &args.output.format)?);
    let fig_s = t_fig.elapsed().as_secs_f64();
    let manifest = serde_json::json!({
        "magswarm_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "input": args.points.as_ref().or(args.images.as_ref()).map(|p| p.display().to_string()).unwrap_or_else(|| format!("synthetic rig, seed {}", args.seed)),
        "backend": "cpu", "precision": "f64", "corners": args.corners.to_string(),
        "files": files.iter().map(|f| f.0.clone()).chain(["manifest.json".to_string()]).collect::<Vec<_>>(),
        "timings_s": {"calibration": cal_s, "figures": fig_s, "total": t0.elapsed().as_secs_f64()},
    });
    files.push((
        "manifest.json".into(),
        serde_json::to_string_pretty(&manifest)?.into_bytes(),
    ));
    for (name, bytes) in &files {
        let path = staged.file(name);
        write_atomic(&path, |w| w.write_all(bytes))?;
    }
    if !rendered.is_empty() {
        let dir = staged.file("images");
        std::fs::create_dir_all(&dir)?;
        for (name, bytes) in &rendered {
            write_atomic(&dir.join(name), |w| w.write_all(bytes))?;
        }
    }
    super::commit(staged)?;
    print!("{}", report.markdown);
    eprintln!(
        "calibrate: {} views ({}) in {cal_s:.2} s -> {}",
        obs.views,
        magswarm::vision::report::views_used(obs.views, &cal),
        args.output.out.display()
    );
    Ok(())
}

/// The files of an input folder (`--points`, `--images`), which no output may replace.
fn input_files(dir: Option<&PathBuf>) -> Vec<PathBuf> {
    dir.and_then(|d| std::fs::read_dir(d).ok())
        .map(|entries| entries.flatten().map(|e| e.path()).collect())
        .unwrap_or_default()
}
