#!/usr/bin/env python3
"""magswarm's calibration against OpenCV's on the same rendered images.

For each (blur, noise) condition: magswarm renders a synthetic rig with known truth
(`calibrate --synthetic --render`), then on the same images
- corner accuracy: RMS distance to the exact projections (true_corners.csv) of magswarm's model
  corners, its gradient corners (`calibrate --images --corners gradient`) and OpenCV's
  `findChessboardCornersSB` (flags EXHAUSTIVE | ACCURACY);
- calibration: OpenCV's corners given to magswarm's bundle adjustment (`calibrate --points`),
  beside magswarm's own, every parameter's error against the truth. The same adjustment on both
  sides, so the difference is the corners (the adjustment itself matched scipy's on OpenCV's
  corners to every printed digit);
- time: the detection of all images, magswarm (`calibrate --images`, all cores, calibration
  included) and OpenCV SB (one image after another, OpenCV's own threads).

OpenCV's corners are put in magswarm's order by matching each to the nearest exact projection
(an ordering, not an accuracy, question; a view where OpenCV finds no board counts as lost).

With `--renderer independent` the images are drawn again by tools/render_independent.py (another
method, other grey levels) from the same truth, so that neither detector is judged on
magswarm's own renderer.

Usage: tools/compare_opencv.py [--magswarm target/release/magswarm] [--views 12] [--seeds 3]
       [--conditions 0.8:2,1.5:2,0.5:2,0.8:5] [--renderer magswarm|independent] [--out DIR]
       [--json FILE]
Needs numpy, scipy and opencv-python-headless (PyPI) in the Python that runs it.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from render_independent import distort, undistort, read_corners as read_points, render_folder  # noqa: E402

try:
    import cv2
except ImportError:
    sys.exit("compare_opencv.py needs opencv-python-headless: pip install opencv-python-headless numpy")

SENSORS = ["camera", "mic1", "mic2"]


def run(cmd):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{p.stderr}")
    return time.perf_counter() - t


def rms(found, exact):
    d = [(found[k][p][0] - exact[k][p][0]) ** 2 + (found[k][p][1] - exact[k][p][1]) ** 2
         for k in found for p in found[k]]
    return math.sqrt(sum(d) / len(d)) if d else float("nan")


def opencv_corners(images, rig, exact, views):
    """OpenCV SB's corners of every image, in magswarm's order; and the detection time."""
    found, lost, seconds = {}, 0, 0.0
    for s in SENSORS:
        g = rig["pattern"]["big" if s == "camera" else "small"]
        size = (g["cols"], g["rows"])
        for v in range(views):
            name = next(f"{s}_{v:03d}.{e}" for e in ("png", "jpg")
                        if os.path.exists(os.path.join(images, f"{s}_{v:03d}.{e}")))
            img = cv2.imread(os.path.join(images, name), cv2.IMREAD_GRAYSCALE)
            t = time.perf_counter()
            ok, c = cv2.findChessboardCornersSB(
                img, size, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
            seconds += time.perf_counter() - t
            if not ok:
                lost += 1
                continue
            c = c.reshape(-1, 2)
            ex = exact[(s, v)]
            order = {}
            for p, (u, w) in ex.items():
                i = int(np.argmin((c[:, 0] - u) ** 2 + (c[:, 1] - w) ** 2))
                order[p] = (float(c[i, 0]), float(c[i, 1]))
            found[(s, v)] = order
    return found, lost, seconds


def write_points(path, pts):
    with open(path, "w") as f:
        f.write("sensor,view,point,u,v\n")
        for (s, v) in sorted(pts, key=lambda k: (SENSORS.index(k[0]), k[1])):
            for p in sorted(pts[(s, v)]):
                u, w = pts[(s, v)][p]
                f.write(f"{s},{v},{p},{u!r},{w!r}\n")


def quat_angle_deg(a, b):
    dot = abs(sum(x * y for x, y in zip(a, b)))
    return math.degrees(2 * math.acos(min(1.0, dot)))


def load_pair(cal_path, truth_path):
    """A calibration.toml and the truth.toml it is judged against."""
    with open(cal_path, "rb") as f, open(truth_path, "rb") as g:
        return tomllib.load(f), tomllib.load(g)


def errors(cal_path, truth_path):
    """Every parameter's error against the truth."""
    cal, tru = load_pair(cal_path, truth_path)
    out = {}
    for s in SENSORS:
        c, t = cal[s], tru[s]
        out[f"{s} fx (rel)"] = c["fx"] / t["fx"] - 1
        out[f"{s} fy (rel)"] = c["fy"] / t["fy"] - 1
        if s == "camera":
            out[f"{s} cx (px)"] = c["cx"] - t["cx"]
            out[f"{s} cy (px)"] = c["cy"] - t["cy"]
        # The distortion terms the calibration estimated (its `distortion` list; a file
        # without one has the defaults: the camera's four, a microscope's k1).
        default = ["k1", "k2", "p1", "p2"] if s == "camera" else ["k1"]
        for k in c.get("distortion", default):
            out[f"{s} {k}"] = c[k] - t.get(k, 0.0)
    for fr in ["cam_T_mic1", "cam_T_mic2"]:
        c, t = cal["frames"][fr], tru["frames"][fr]
        out[f"{fr} rotation (deg)"] = quat_angle_deg(
            c["orientation"]["quaternion"], t["orientation"]["quaternion"])
        out[f"{fr} translation (um)"] = 1e6 * math.dist(c["position"], t["position"])
    return out


def map_errors(cal_path, truth_path):
    """Per sensor, the largest distance over the image (a 33 x 33 lattice, edges included)
    between where the calibrated and the true sensor put the same ray: intrinsics and
    distortion together, computed with the second renderer's own model code."""
    cal, tru = load_pair(cal_path, truth_path)
    out = {}
    for s in SENSORS:
        c, t = cal[s], tru[s]
        u, v = np.meshgrid(np.linspace(0, t["width"], 33), np.linspace(0, t["height"], 33))
        u, v = u.ravel(), v.ravel()
        x, y = undistort(t, u, v)
        xd, yd = distort(c, x, y)
        out[s] = float(np.max(np.hypot(c["fx"] * xd + c["cx"] - u, c["fy"] * yd + c["cy"] - v)))
    return out


def condition(args, blur, noise, light, jpeg, defocus, seed, root):
    d = os.path.join(root, f"blur{blur}_noise{noise}_light{light}_jpeg{jpeg}_defocus{defocus}_seed{seed}")
    m = os.path.join(d, "magswarm")
    spec = ["--spec", args.spec] if args.spec else []
    run([args.magswarm, "calibrate", "--synthetic", "--render", "--views", str(args.views),
         "--render-blur", str(blur), "--render-noise", str(noise),
         "--render-illumination", str(light), "--seed", str(seed), "--out", m, "-q"] + spec
        + (["--render-jpeg", str(jpeg)] if jpeg else [])
        + (["--render-defocus", str(defocus)] if defocus else []))
    images = os.path.join(m, "images")
    if args.renderer == "independent":
        render_folder(m, blur, noise, seed, light, jpeg=jpeg, defocus=defocus,
                      log=lambda s: print(s, file=sys.stderr))
    views = len([f for f in os.listdir(images) if f.startswith("camera_")])
    with open(os.path.join(m, "rig.toml"), "rb") as f:
        rig = tomllib.load(f)
    subprocess.run(["cp", os.path.join(m, "rig.toml"), images], check=True)
    exact = read_points(os.path.join(m, "true_corners.csv"))
    t_model = run([args.magswarm, "calibrate", "--images", images, "--out",
                   os.path.join(d, "model_images"), "-q"])
    # magswarm's corners and calibration: those of the synthetic run itself on its own renders
    # (the same pixels as the images it wrote), those of `calibrate --images` on redrawn ones.
    mine = m if args.renderer == "magswarm" else os.path.join(d, "model_images")
    model = read_points(os.path.join(mine, "observations.csv"))
    run([args.magswarm, "calibrate", "--images", images, "--corners", "gradient", "--out",
         os.path.join(d, "gradient"), "-q"])
    gradient = read_points(os.path.join(d, "gradient", "observations.csv")) \
        if os.path.exists(os.path.join(d, "gradient", "observations.csv")) else None
    cv, lost, t_cv = opencv_corners(images, rig, exact, views)
    def adjust(points, name):
        """magswarm's bundle adjustment of `points` (calibrate --points) into d/name."""
        pts = os.path.join(d, name + "_points")
        os.makedirs(pts, exist_ok=True)
        subprocess.run(["cp", os.path.join(m, "rig.toml"), pts], check=True)
        write_points(os.path.join(pts, "observations.csv"), points)
        run([args.magswarm, "calibrate", "--points", pts, "--out", os.path.join(d, name), "-q"])
        return os.path.join(d, name)

    adjust(cv, "opencv")
    # OpenCV as a careful user would have it: a view with any corner more than 1 px from its
    # exact projection (a mis-found board) dropped, by an oracle that knows the truth. With none
    # mis-found that adjustment is the one just run, and it is reused.
    misfound = [k for k in cv if max(math.dist(cv[k][p], exact[k][p]) for p in cv[k]) > 1.0]
    cleaned = os.path.join(d, "opencv")
    if misfound:
        cleaned = adjust({k: cv[k] for k in cv if k not in misfound}, "opencv_clean")
    truth = os.path.join(m, "truth.toml")  # the renders', whichever renderer drew them
    rep = lambda p: json.load(open(os.path.join(p, "report.json")))["rms_px_after_ba"]
    return {
        "blur_px": blur, "noise": noise, "illumination": light, "jpeg_quality": jpeg, "defocus_px": defocus,
        "views": views,
        "seed": seed,
        "corner_rms_px": {"model": rms(model, exact),
                          "gradient": rms(gradient, exact) if gradient else None,
                          "opencv_sb": rms(cv, exact)},
        "views_lost": {"magswarm": 3 * views - len(model), "opencv_sb": lost,
                       "opencv_sb_misfound": len(misfound)},
        "seconds": {"magswarm_images": t_model, "opencv_sb_detection": t_cv},
        "renderer": args.renderer,
        "rms_after_ba_px": {"magswarm": rep(mine), "opencv_corners": rep(os.path.join(d, "opencv")),
                            "opencv_clean": rep(cleaned)},
        "map_px": {"magswarm": map_errors(os.path.join(mine, "calibration.toml"), truth),
                   "opencv_clean": map_errors(os.path.join(cleaned, "calibration.toml"), truth)},
        "errors": {"magswarm": errors(os.path.join(mine, "calibration.toml"), truth),
                   "opencv_corners": errors(os.path.join(d, "opencv", "calibration.toml"), truth),
                   "opencv_clean": errors(os.path.join(cleaned, "calibration.toml"), truth)},
    }


def pooled(runs, get):
    """The root mean square over runs (seeds) of a value."""
    v = [get(r) for r in runs]
    v = [x for x in v if x is not None]
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else None


# A run's imaging conditions beyond blur and noise, for the table and for the sections: the
# format of each (illumination fall-off, JPEG quality, growing defocus), left out when unset.
CONDITION_KEYS = ("illumination", "jpeg_quality", "defocus_px")
SHORT_CONDITIONS = (", light -{:.0%}", ", JPEG {}", ", defocus +{} px")
LONG_CONDITIONS = (", illumination falling {:.0%} across", ", saved as JPEG of quality {}",
                   ", blur growing by {} px across")


def conditions(r0, forms):
    return "".join(f.format(r0[k]) for f, k in zip(forms, CONDITION_KEYS) if r0.get(k))


def table(results):
    """Per condition, over its seeds: corner RMS, lost views and times, then every
    parameter's RMS error against the truth."""
    lines = ["| condition | corners: model | gradient | OpenCV SB | views lost (magswarm / OpenCV) "
             "| OpenCV views mis-found | time: magswarm --images / OpenCV SB detection |",
             "|---|---|---|---|---|---|---|"]
    for runs in results:
        r0 = runs[0]
        f = lambda k: pooled(runs, lambda r: r["corner_rms_px"][k])
        g = f"{f('gradient'):.4f}" if f("gradient") is not None else "-"
        lost = [sum(r["views_lost"][k] for r in runs) for k in ("magswarm", "opencv_sb")]
        secs = [sum(r["seconds"][k] for r in runs) for k in ("magswarm_images", "opencv_sb_detection")]
        light = conditions(r0, SHORT_CONDITIONS)
        lines.append(f"| blur {r0['blur_px']} px, noise {r0['noise']}{light} | {f('model'):.4f} | {g} | "
                     f"{f('opencv_sb'):.4f} | {lost[0]} / {lost[1]} | "
                     f"{sum(r['views_lost']['opencv_sb_misfound'] for r in runs)} | "
                     f"{secs[0]:.1f} s / {secs[1]:.1f} s |")
    lines.append("")
    for runs in results:
        r0 = runs[0]
        light = conditions(r0, LONG_CONDITIONS)
        lines.append(f"Blur {r0['blur_px']} px, noise {r0['noise']} grey levels{light}, {len(runs)} seed(s): "
                     f"RMS error against the truth over the seeds, magswarm's corners / OpenCV SB's "
                     f"corners, and OpenCV's with its mis-found views dropped (the same bundle "
                     f"adjustment); closer: magswarm's against the better of OpenCV's two\n")
        lines.append("| parameter | magswarm | OpenCV SB corners | OpenCV SB, mis-found dropped | closer |\n"
                     "|---|---|---|---|---|")
        for k in r0["errors"]["magswarm"]:
            em = pooled(runs, lambda r: r["errors"]["magswarm"][k])
            ec = pooled(runs, lambda r: r["errors"]["opencv_corners"][k])
            ek = pooled(runs, lambda r: r["errors"]["opencv_clean"][k])
            lines.append(f"| {k} | {em:.3g} | {ec:.3g} | {ek:.3g} | "
                         f"{'magswarm' if em <= min(ec, ek) else 'OpenCV'} |")
        for sn in SENSORS:
            mm = pooled(runs, lambda r: r["map_px"]["magswarm"][sn])
            mc = pooled(runs, lambda r: r["map_px"]["opencv_clean"][sn])
            lines.append(f"| {sn} map, largest error over the image (px; not counted) | {mm:.3g} | - | "
                         f"{mc:.3g} | {'magswarm' if mm <= mc else 'OpenCV'} |")
        bm = pooled(runs, lambda r: r["rms_after_ba_px"]["magswarm"])
        bc = pooled(runs, lambda r: r["rms_after_ba_px"]["opencv_corners"])
        bk = pooled(runs, lambda r: r["rms_after_ba_px"]["opencv_clean"])
        lines.append(f"| RMS reprojection after BA (px) | {bm:.4f} | {bc:.4f} | {bk:.4f} | "
                     f"{'magswarm' if bm <= min(bc, bk) else 'OpenCV'} |")
        lines.append("")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--magswarm", default="target/release/magswarm")
    ap.add_argument("--views", type=int, default=12)
    ap.add_argument("--seeds", type=int, default=3, help="renders per condition (seeds 1..N)")
    ap.add_argument("--conditions", default="0.8:2,1.5:2,0.5:2,0.8:5",
                    help="blur_px:noise[:illumination[:jpeg[:defocus]]], comma-separated "
                         "(illumination: the fraction the brightness falls across an image; jpeg: "
                         "save the images as JPEG of this quality, 0 = PNG; defocus: px by which "
                         "the blur grows across an image)")
    ap.add_argument("--spec", help="a synthetic rig file (calibrate --spec), e.g. "
                                   "scenes/vision_lab_rig.toml; its [views] count is used")
    ap.add_argument("--renderer", choices=["magswarm", "independent"], default="magswarm",
                    help="who draws the images: magswarm's renderer, or tools/render_independent.py "
                         "(the same rigs, truths and exact corners; another method, other grey levels)")
    ap.add_argument("--out", help="keep the runs here (default: a temporary folder)")
    ap.add_argument("--json", help="write the results as JSON here")
    ap.add_argument("--check", action="store_true",
                    help="fail unless, in every condition, magswarm's model corners are closer to "
                         "the truth than OpenCV SB's and magswarm loses no view OpenCV keeps (CI)")
    args = ap.parse_args()
    conds = [(tuple(float(x) for x in c.split(":")) + (0.0, 0.0, 0.0))[:5] for c in args.conditions.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or tmp
        os.makedirs(root, exist_ok=True)
        results = [[condition(args, b, n, li, int(q), dz, seed, root) for seed in range(1, args.seeds + 1)]
                   for b, n, li, q, dz in conds]
    print(f"OpenCV {cv2.__version__}, {results[0][0]['views']} views, {args.renderer} renderer"
          f"{' of ' + args.spec if args.spec else ''}, seeds 1-{args.seeds}\n")
    print(table(results))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    if args.check:
        bad = []
        for runs in results:
            for r in runs:
                c, lost = r["corner_rms_px"], r["views_lost"]
                tag = f"blur {r['blur_px']}, noise {r['noise']}, seed {r['seed']}"
                if not c["model"] < c["opencv_sb"]:
                    bad.append(f"{tag}: model corners {c['model']:.4f} px, OpenCV SB {c['opencv_sb']:.4f} px")
                if lost["magswarm"] > lost["opencv_sb"]:
                    bad.append(f"{tag}: magswarm lost {lost['magswarm']} views, OpenCV {lost['opencv_sb']}")
        if bad:
            sys.exit("compare_opencv.py --check failed:\n" + "\n".join(bad))
        print("check passed: magswarm's corners closer than OpenCV SB's in every run, no view lost that OpenCV kept")


if __name__ == "__main__":
    main()
