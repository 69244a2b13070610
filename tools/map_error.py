#!/usr/bin/env python3
"""How far float32 field maps are from an f64 reference map of the same points.

Usage: tools/map_error.py REFERENCE.exr MAP.exr [MAP.exr ...]

REFERENCE is a `magswarm field --backend cpu` map (f64, stored as float32), each MAP a map of the
same grid and quantities (`--quantities b,jacobian`, any `--exr-compression`). For each MAP it
prints the largest |dB| (T, and as a fraction of the largest |B|), the largest |dJ| as a fraction
of the largest |J|, and the 99.9th percentile of the pointwise relative B error |dB| / |B|
(large only where the magnets' fields cancel). Needs numpy and OpenEXR's Python bindings
(`pip install numpy openexr`). Plane maps: one layer; box maps: every layer's channels at once.
"""
import sys

import numpy as np
import OpenEXR


def load(path):
    """Every channel of every part, by name (parts' names prefixed where there are several)."""
    f = OpenEXR.File(path, separate_channels=True)
    out = {}
    for i, part in enumerate(f.parts):
        prefix = f"{part.name()}." if len(f.parts) > 1 else ""
        for name, ch in part.channels.items():
            out[prefix + name] = np.asarray(ch.pixels, dtype=np.float64)
    return out


def stack(channels, kind):
    names = sorted(k for k in channels if k.split(".")[-2:-1] == [kind])
    if not names:
        sys.exit(f"no {kind}.* channels: make the maps with --quantities b,jacobian")
    return names, np.stack([channels[k] for k in names])


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    ref = load(argv[1])
    bn, b = stack(ref, "B")
    jn, j = stack(ref, "J")
    nb, nj = np.linalg.norm(b, axis=0), np.linalg.norm(j, axis=0)
    for path in argv[2:]:
        m = load(path)
        missing = [k for k in bn + jn if k not in m]
        if missing:
            sys.exit(f"{path}: no channels {missing[:3]}... (not the same quantities?)")
        db = np.linalg.norm(np.stack([m[k] for k in bn]) - b, axis=0)
        dj = np.linalg.norm(np.stack([m[k] for k in jn]) - j, axis=0)
        if db.shape != nb.shape:
            sys.exit(f"{path}: {db.shape} samples against {nb.shape}: not the same grid")
        rel = db / np.maximum(nb, 1e-30)
        print(
            f"{path}: max |dB| {db.max():.3g} T ({db.max() / nb.max():.2g} of max |B|), "
            f"max |dJ| {dj.max() / nj.max():.2g} of max |J|, "
            f"99.9th percentile of |dB|/|B| {np.percentile(rel, 99.9):.2g}"
        )


if __name__ == "__main__":
    main(sys.argv)
