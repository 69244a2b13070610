#!/usr/bin/env python3
"""Renders a synthetic calibration rig's images again, with a renderer that shares no code or
method with magswarm's, so that the detectors are judged on images magswarm did not draw.

Input: a folder written by `magswarm calibrate --synthetic --render` (truth.toml: the true
intrinsics and distortion, OpenCV's model (rational where k4-k6 are given); rig.toml: the two grids;
true_corners.csv: the exact projection of every grid point of the views wholly in an image;
true_poses.csv: every view's pose). Every image in its images/ is
drawn anew, in place:

- The board's plane is found from the truth alone: from the view's true pose (true_poses.csv,
  where the folder has it: a board partly outside the image is drawn too), else as a homography
  fitted to the exact corners undistorted by its own Newton solver. Either way the plane must
  put the exact corners where true_corners.csv has them, through OpenCV's model, within 1e-6 px
  (the worst is printed): a wrong distortion model, point order or pose would show there.
- Each pixel is cut into S x S cells (S = 4). Every pixel centre is undistorted and mapped
  back onto the board exactly; a cell's centre is placed on the board by bilinear
  interpolation of that map between the pixel centres around it. The board is a sum of rectangles: the white margin one square wide around
  the squares, then the black squares. Each rectangle's indicator is box-filtered over the
  cell's footprint on the board, and that footprint's extent along x and along y comes from
  the mapping's derivatives. The filtered indicator is a product of two linear ramps: exact
  for a footprint aligned with the board, and odd about every edge otherwise, so it moves no
  edge and no corner. magswarm's renderer instead clips each cell's footprint polygon exactly
  against the squares, from the grid side.
- Optics blur: a Gaussian of `--blur` px on the cell grid (scipy.ndimage, truncated at 5
  sigma), then each pixel is the mean of its cells; with `--defocus` the blur grows linearly
  across the image (images at blurs 0.25 px apart, each pixel between the two around its own). Noise: Gaussian, numpy's PCG64 seeded by
  `--seed`. Illumination falls linearly by `--illumination` across the image, left to right.
  Levels: black 20, white 235, background 100 (magswarm's: 30, 225, 128).

Usage: tools/render_independent.py FOLDER [--blur 1.0] [--noise 3] [--seed 1] [--illumination 0]
       [--jpeg QUALITY] [--defocus PX]
Needs numpy and scipy.
"""

import argparse
import csv
import os
import sys
import tomllib

import numpy as np
from scipy import ndimage

SENSORS = ["camera", "mic1", "mic2"]
BLACK, WHITE, BACKGROUND = 20.0, 235.0, 100.0
CELLS = 4  # cells per pixel side


def radial_factor(sensor, r2):
    """OpenCV's radial factor (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3),
    the rational model (k4 = k5 = k6 = 0: Brown's), and its derivative with respect to r2."""
    k = [sensor.get(f"k{i}", 0.0) for i in range(1, 7)]
    num = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[2]))
    den = 1 + r2 * (k[3] + r2 * (k[4] + r2 * k[5]))
    dnum = k[0] + r2 * (2 * k[1] + 3 * k[2] * r2)
    dden = k[3] + r2 * (2 * k[4] + 3 * k[5] * r2)
    return num / den, (dnum * den - num * dden) / (den * den)


def distort(sensor, x, y):
    """OpenCV's distortion model on normalised coordinates."""
    r2 = x * x + y * y
    radial, _ = radial_factor(sensor, r2)
    p1, p2 = sensor["p1"], sensor["p2"]
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


def undistort(sensor, u, v):
    """Normalised undistorted coordinates of pixels (u, v): Newton on the model with its
    analytic Jacobian, until the model reproduces the pixels to 1e-9 px (a double near
    r = 0.5 holds 1e-16 of it: 1e-10 px at fx = 1500)."""
    p1, p2 = sensor["p1"], sensor["p2"]
    xd = (u - sensor["cx"]) / sensor["fx"]
    yd = (v - sensor["cy"]) / sensor["fy"]
    x, y = xd.copy(), yd.copy()
    for _ in range(30):
        fx, fy = distort(sensor, x, y)
        ex, ey = fx - xd, fy - yd
        if max(np.max(np.abs(ex)), np.max(np.abs(ey))) * sensor["fx"] < 1e-9:
            break
        radial, drad = radial_factor(sensor, x * x + y * y)
        j11 = radial + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
        j12 = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y
        j22 = radial + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
        det = j11 * j22 - j12 * j12
        x = x - (j22 * ex - j12 * ey) / det
        y = y - (j11 * ey - j12 * ex) / det
    else:
        sys.exit("undistortion did not converge")
    return x, y


def fit_homography(src, dst):
    """H with dst ~ H src (DLT on normalised points, then the residual)."""
    def norm(p):
        c = p.mean(axis=0)
        s = np.sqrt(2) / np.mean(np.linalg.norm(p - c, axis=1))
        return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])
    ts, td = norm(src), norm(dst)
    a = []
    for (x, y), (u, v) in zip(src, dst):
        p = ts @ [x, y, 1]
        q = td @ [u, v, 1]
        a.append([-p[0], -p[1], -1, 0, 0, 0, q[0] * p[0], q[0] * p[1], q[0]])
        a.append([0, 0, 0, -p[0], -p[1], -1, q[1] * p[0], q[1] * p[1], q[1]])
    h = np.linalg.svd(np.array(a))[2][-1].reshape(3, 3)
    return np.linalg.inv(td) @ h @ ts


def ramp(t, lo, hi, half):
    """The box-filtered indicator of [lo, hi) at t over a footprint of half-width `half`."""
    return np.clip((t - lo) / (2 * half) + 0.5, 0, 1) * np.clip((hi - t) / (2 * half) + 0.5, 0, 1)


def board_level(grid, x, y, hx, hy):
    """Mean grey level of the board over footprints of half-widths (hx, hy) at (x, y): the
    background, the white margin (one square around the squares) and the black squares,
    square (i, j) spanning [(i-1) p, i p) x [(j-1) p, j p), black where i + j is even."""
    p, ni, nj = grid["pitch"], grid["cols"] + 1, grid["rows"] + 1
    level = BACKGROUND + (WHITE - BACKGROUND) * ramp(x, -2 * p, ni * p, hx) * ramp(y, -2 * p, nj * p, hy)
    i0 = np.floor(x / p + 1).astype(np.int64)
    j0 = np.floor(y / p + 1).astype(np.int64)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            i, j = i0 + di, j0 + dj
            black = ((i + j) % 2 == 0) & (i >= 0) & (j >= 0) & (i < ni) & (j < nj)
            cover = ramp(x, (i - 1) * p, i * p, hx) * ramp(y, (j - 1) * p, j * p, hy)
            level = level + np.where(black, (BLACK - WHITE) * cover, 0.0)
    return level


def board_map(sensor, h_inv, w, hgt):
    """The board point (x, y) of every pixel centre, and a margin of one pixel: exact
    (undistortion, then the inverse homography), indexed [row + 1, column + 1]."""
    u, v = np.meshgrid(np.arange(-1.0, w + 1), np.arange(-1.0, hgt + 1))
    xn, yn = undistort(sensor, u.ravel(), v.ravel())
    q = h_inv @ np.stack([xn, yn, np.ones(xn.size)])
    return (q[0] / q[2]).reshape(u.shape), (q[1] / q[2]).reshape(u.shape)


def square_level(grid, x, y):
    """The grey level at board point (x, y) itself (no footprint)."""
    p, ni, nj = grid["pitch"], grid["cols"] + 1, grid["rows"] + 1
    i = np.floor(x / p + 1)
    j = np.floor(y / p + 1)
    inside = (i >= 0) & (j >= 0) & (i < ni) & (j < nj)
    margin = (i >= -1) & (j >= -1) & (i < ni + 1) & (j < nj + 1)
    black = inside & ((i + j) % 2 == 0)
    return np.where(black, BLACK, np.where(margin, WHITE, BACKGROUND))


def blurred(fine, blur, defocus, w, hgt, rng):
    """The cells blurred (px) and averaged into pixels; with `defocus`, the blur grows
    linearly across the image by that much, in a direction drawn from `rng`: images at blurs
    0.25 px apart at most, each pixel interpolated between the two around its own."""
    s = CELLS

    def at(sigma):
        f = ndimage.gaussian_filter(fine, sigma * s, mode="nearest", truncate=5.0) if sigma > 0 else fine
        return f.reshape(hgt, s, w, s).mean(axis=(1, 3))
    if defocus <= 0:
        return at(blur)
    steps = max(1, int(np.ceil(defocus / 0.25)))
    a = rng.uniform(0, 2 * np.pi)
    u, v = np.meshgrid(np.arange(w), np.arange(hgt))
    d = u * np.cos(a) + v * np.sin(a)
    f = (d - d.min()) / (d.max() - d.min()) * steps
    k = np.minimum(np.floor(f).astype(int), steps - 1)
    img = np.zeros((hgt, w))
    for i in range(steps + 1):
        level = at(blur + defocus * i / steps)
        img += np.where(k == i, (1 - (f - k)) * level, 0) + np.where(k == i - 1, (f - k) * level, 0)
    return img


def render(sensor, grid, h_inv, blur, noise, illumination, rng, defocus=0.0):
    """One image, grey levels 0-255 (uint8). A cell's board point is the bilinear
    interpolation of the exact map at the four pixel centres around it (the map is smooth:
    perspective and distortion bend it over a pixel by far less than 1e-6 px); its footprint's
    half-extents come from the map's differences between pixel centres. Cells whose footprint
    crosses no edge take the level of the point itself; the others are box-filtered."""
    w, hgt, s = sensor["width"], sensor["height"], CELLS
    bx, by = board_map(sensor, h_inv, w, hgt)
    fx_, fy_ = np.empty((hgt * s, w * s)), np.empty((hgt * s, w * s))
    hx, hy = np.empty_like(fx_), np.empty_like(fx_)
    # Per-pixel differences of the map (central), for the footprints.
    du = [(m[1:-1, 2:] - m[1:-1, :-2]) / 2 for m in (bx, by)]
    dv = [(m[2:, 1:-1] - m[:-2, 1:-1]) / 2 for m in (bx, by)]
    for a in range(s):
        oa = (a + 0.5) / s - 0.5  # the cell's offset from the pixel centre, rows
        ra = 1 if oa >= 0 else -1
        for b in range(s):
            ob = (b + 0.5) / s - 0.5
            rb = 1 if ob >= 0 else -1
            wa, wb = abs(oa), abs(ob)
            for m, out in ((bx, fx_), (by, fy_)):
                c = m[1:-1, 1:-1]
                cv = m[1 + ra:m.shape[0] - 1 + ra, 1:-1]
                cu = m[1:-1, 1 + rb:m.shape[1] - 1 + rb]
                cuv = m[1 + ra:m.shape[0] - 1 + ra, 1 + rb:m.shape[1] - 1 + rb]
                out[a::s, b::s] = ((1 - wa) * ((1 - wb) * c + wb * cu)
                                   + wa * ((1 - wb) * cv + wb * cuv))
            hx[a::s, b::s] = 0.5 / s * (np.abs(du[0]) + np.abs(dv[0]))
            hy[a::s, b::s] = 0.5 / s * (np.abs(du[1]) + np.abs(dv[1]))
    fine = square_level(grid, fx_, fy_)
    # Cells within their footprint of a grid line (every edge lies on one) are filtered.
    p = grid["pitch"]
    gx = np.abs(fx_ / p - np.rint(fx_ / p)) * p
    gy = np.abs(fy_ / p - np.rint(fy_ / p)) * p
    near = (gx < hx) | (gy < hy)
    fine[near] = board_level(grid, fx_[near], fy_[near], hx[near], hy[near])
    img = blurred(fine, blur, defocus, w, hgt, rng)
    if illumination:
        img *= 1 - illumination * (np.arange(w)[None, :] / (w - 1))
    if noise > 0:
        img += rng.normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def read_corners(path):
    """A points file (sensor,view,point,u,v) as {(sensor, view): {point: (u, v)}}."""
    pts = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            pts.setdefault((r["sensor"], int(r["view"])), {})[int(r["point"])] = (
                float(r["u"]), float(r["v"]))
    return pts


def read_poses(path):
    """true_poses.csv as {(sensor, view): (unit quaternion x y z w, translation m)}."""
    with open(path) as f:
        return {(r["sensor"], int(r["view"])): (
            [float(r[k]) for k in ("qx", "qy", "qz", "qw")],
            [float(r[k]) for k in ("tx_m", "ty_m", "tz_m")]) for r in csv.DictReader(f)}


def board_and_pixels(grid, corners):
    """The grid points (m, in the grid's plane) and their exact pixels, in point order."""
    k = np.array(sorted(corners))
    board = np.stack([(k % grid["cols"]) * grid["pitch"], (k // grid["cols"]) * grid["pitch"]], 1)
    return board, np.array([corners[p] for p in k])


def plane(sensor, grid, corners, pose, name):
    """The homography from the grid's plane to the normalised image plane: from the view's
    true pose where the folder gives it (the columns r1, r2, t of sensor_T_grid), else fitted
    to the undistorted exact corners."""
    if pose is not None:
        (x, y, z, w), t = pose
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        return np.stack([r[:, 0], r[:, 1], np.array(t)], 1)
    if corners is None:
        sys.exit(f"{name}: neither a true pose nor exact corners for it")
    board, uv = board_and_pixels(grid, corners)
    xn, yn = undistort(sensor, uv[:, 0], uv[:, 1])
    return fit_homography(board, np.stack([xn, yn], 1))


def misses(sensor, grid, corners, h, name):
    """How far, px, the plane `h` puts the exact corners from where they are (refused above
    1e-6 px: a wrong distortion model, point order or pose would show here)."""
    board, uv = board_and_pixels(grid, corners)
    q = h @ np.stack([board[:, 0], board[:, 1], np.ones(len(board))])
    fu, fv = distort(sensor, q[0] / q[2], q[1] / q[2])
    resid = np.hypot(fu * sensor["fx"] + sensor["cx"] - uv[:, 0], fv * sensor["fy"] + sensor["cy"] - uv[:, 1])
    if resid.max() > 1e-6:
        sys.exit(f"{name}: the board's plane misses its exact corners by {resid.max():.2e} px")
    return float(resid.max())


def render_folder(folder, blur, noise, seed, illumination=0.0, jpeg=0, defocus=0.0, log=print):
    """Redraws every image of a `calibrate --synthetic --render` folder in place (a `.jpg`
    as JPEG of quality `jpeg`, by OpenCV's encoder)."""
    import cv2  # only to write PNGs

    with open(os.path.join(folder, "truth.toml"), "rb") as f:
        truth = tomllib.load(f)
    with open(os.path.join(folder, "rig.toml"), "rb") as f:
        rig = tomllib.load(f)
    exact = read_corners(os.path.join(folder, "true_corners.csv"))
    poses_path = os.path.join(folder, "true_poses.csv")
    poses = read_poses(poses_path) if os.path.exists(poses_path) else {}
    images = os.path.join(folder, "images")
    rng = np.random.Generator(np.random.PCG64(seed))
    worst = 0.0
    for name in sorted(os.listdir(images)):
        stem, ext = os.path.splitext(name)
        if ext not in (".png", ".jpg"):
            continue
        if ext == ".jpg" and not jpeg:
            sys.exit(f"{name}: a JPEG; give its quality (--jpeg)")
        s, v = stem.rsplit("_", 1)
        key = (s, int(v))
        sensor = truth[s]
        grid = rig["pattern"]["big" if s == "camera" else "small"]
        h = plane(sensor, grid, exact.get(key), poses.get(key), name)
        if key in exact:
            worst = max(worst, misses(sensor, grid, exact[key], h, name))
        img = render(sensor, grid, np.linalg.inv(h), blur, noise, illumination, rng, defocus)
        params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg)] if ext == ".jpg" else []
        if not cv2.imwrite(os.path.join(images, name), img, params):
            sys.exit(f"cannot write {name}")
    log(f"rendered {folder}/images again (independent renderer): blur {blur} px, noise {noise}, "
        f"illumination {illumination}, defocus {defocus} px, JPEG quality {jpeg or '-'}, seed {seed}; planes through the exact corners within {worst:.1e} px")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder")
    ap.add_argument("--blur", type=float, default=1.0)
    ap.add_argument("--noise", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--illumination", type=float, default=0.0)
    ap.add_argument("--jpeg", type=int, default=0, help="quality of the .jpg images (0: PNG only)")
    ap.add_argument("--defocus", type=float, default=0.0,
                    help="px by which the blur grows across each image (a tilted focal plane)")
    a = ap.parse_args()
    render_folder(a.folder, a.blur, a.noise, a.seed, a.illumination, a.jpeg, a.defocus)


if __name__ == "__main__":
    main()
