#!/usr/bin/env python3
"""Reference fixtures for magswarm's f64 cuboid field, made with magpylib (an independent
implementation of the same closed form).

Writes tests/fixtures/magpylib_cuboids.json: random sets of cuboid magnets with random poses,
and the points where magpylib's B (tesla) is recorded:
  near      outside, 1e-3 .. 3 magnet sizes off a random face
  edge_ext  on (or 1e-9 sizes off) the extension of an edge, beyond a corner
  far       3 .. 200 magnet sizes from the set's centre
  inside    inside a magnet
plus the Jacobian dB_i/dx_k from Richardson-extrapolated central differences of magpylib's B
(step 0.2 % of the distance to the nearest magnet surface), for points within 10 sizes.
A last case is the default scene (scenes/paper_actuator.toml) on a grid of its xz-plane.

Also writes tests/fixtures/mpmath_near_edge.json: B in the magnet's own frame at points
1e-9 .. 1e-1 magnet sizes from an edge (inside and outside), from the textbook corner sum
evaluated with mpmath at 50 significant digits. Near edges, double-precision evaluations of
the direct formula lose digits to cancellation (magpylib 6.3 included: about 2e-4 relative
at 1e-6 sizes from an edge), so these points need a high-precision reference.

Usage: python3 tools/make_fixtures.py   (needs: pip install magpylib==6.3.0 numpy scipy mpmath)
"""

import json
import pathlib

import magpylib as magpy
import mpmath as mp
import numpy as np
from scipy.spatial.transform import Rotation as R

from box_potential import second_derivatives

SEED = 20261212
FIXTURES = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures"
OUT = FIXTURES / "magpylib_cuboids.json"
OUT_EDGE = FIXTURES / "mpmath_near_edge.json"


def random_set(rng):
    s0 = rng.uniform(0.002, 0.02)
    n = int(rng.integers(1, 5))
    mags = []
    for _ in range(n):
        dim = s0 * rng.uniform(0.5, 1.5, 3)
        pol_dir = rng.normal(size=3)
        pol = pol_dir / np.linalg.norm(pol_dir) * rng.uniform(0.2, 1.5)
        pos = rng.uniform(-2.0, 2.0, 3) * s0
        quat = R.random(random_state=rng).as_quat()  # x, y, z, w
        mags.append(dict(dimension=dim, polarization=pol, position=pos, quaternion=quat))
    return mags


def collection(mags):
    return magpy.Collection(
        [
            magpy.magnet.Cuboid(
                dimension=m["dimension"],
                polarization=m["polarization"],
                position=m["position"],
                orientation=R.from_quat(m["quaternion"]),
            )
            for m in mags
        ]
    )


def signed_surface_distance(mags, p):
    """Distance to the nearest magnet surface, and whether p is inside any magnet."""
    best, inside = np.inf, False
    for m in mags:
        q = R.from_quat(m["quaternion"]).inv().apply(p - m["position"])
        d = np.abs(q) - m["dimension"] / 2
        if np.all(d < 0):
            inside = True
            best = min(best, -d.max())
        else:
            best = min(best, np.linalg.norm(np.maximum(d, 0)))
    return best, inside


def to_parent(m, q):
    return R.from_quat(m["quaternion"]).apply(q) + m["position"]


def sample_points(rng, mags):
    size = max(m["dimension"].max() for m in mags)
    centre = np.mean([m["position"] for m in mags], axis=0)
    pts = []
    # near a face
    while len([p for p in pts if p[1] == "near"]) < 20:
        m = mags[rng.integers(len(mags))]
        h = m["dimension"] / 2
        axis, side = rng.integers(3), rng.choice([-1.0, 1.0])
        q = rng.uniform(-0.9, 0.9, 3) * h
        off = np.exp(rng.uniform(np.log(1e-3), np.log(3.0))) * size
        q[axis] = side * (h[axis] + off)
        p = to_parent(m, q)
        if not signed_surface_distance(mags, p)[1]:
            pts.append((p, "near"))
    # on edge extensions, beyond a corner
    while len([p for p in pts if p[1] == "edge_ext"]) < 6:
        m = mags[rng.integers(len(mags))]
        h = m["dimension"] / 2
        axis = rng.integers(3)
        q = rng.choice([-1.0, 1.0], 3) * h
        q[axis] = np.sign(q[axis]) * (h[axis] + rng.uniform(0.05, 2.0) * size)
        if rng.uniform() < 0.5:
            q += rng.normal(size=3) * 1e-9 * size
        p = to_parent(m, q)
        if not signed_surface_distance(mags, p)[1]:
            pts.append((p, "edge_ext"))
    # far
    for _ in range(16):
        d = np.exp(rng.uniform(np.log(3.0), np.log(200.0))) * size
        u = rng.normal(size=3)
        pts.append((centre + d * u / np.linalg.norm(u), "far"))
    # inside
    for _ in range(6):
        m = mags[rng.integers(len(mags))]
        q = rng.uniform(-0.95, 0.95, 3) * m["dimension"] / 2
        pts.append((to_parent(m, q), "inside"))
    return size, centre, pts


def richardson_jacobian(coll, p, h):
    """J[i][k] = dB_i/dx_k by (4 D(h/2) - D(h)) / 3 of central differences D."""
    offsets = []
    for k in range(3):
        for step in (h, h / 2):
            e = np.zeros(3)
            e[k] = step
            offsets += [p + e, p - e]
    b = coll.getB(np.array(offsets))
    jac = np.zeros((3, 3))
    for k in range(3):
        bp, bm, bp2, bm2 = b[4 * k : 4 * k + 4]
        d1 = (bp - bm) / (2 * h)
        d2 = (bp2 - bm2) / h
        jac[:, k] = (4 * d2 - d1) / 3
    return jac


def make_case(name, mags, size, centre, pts):
    coll = collection(mags)
    ps = np.array([p for p, _ in pts])
    bs = coll.getB(ps)
    out = []
    for (p, kind), b in zip(pts, bs):
        dist_surface, inside = signed_surface_distance(mags, p)
        dist_sizes = np.linalg.norm(p - centre) / size
        rec = dict(
            kind=kind,
            p=p.tolist(),
            b=b.tolist(),
            distance_sizes=float(dist_sizes),
            surface_distance_sizes=float(dist_surface / size),
            inside=bool(inside),
        )
        if dist_sizes <= 10.0:
            rec["jacobian_fd"] = richardson_jacobian(coll, p, 2e-3 * dist_surface).tolist()
        out.append(rec)
    return dict(
        name=name,
        size=float(size),
        centre=centre.tolist(),
        magnets=[
            dict(
                dimension=m["dimension"].tolist(),
                polarization=m["polarization"].tolist(),
                position=m["position"].tolist(),
                quaternion=m["quaternion"].tolist(),
            )
            for m in mags
        ],
        points=out,
    )


def paper_actuator():
    rows = [
        ([0.0179, 0, 0], [-0.457394, 0, 1.216877], -74.8),
        ([-0.0179, 0, 0], [-0.457394, 0, -1.216877], 74.8),
        ([0.0433, 0, -0.003], [0.958461, 0, 0.878267], -64.5),
        ([-0.0433, 0, -0.003], [0.958461, 0, -0.878267], 64.5),
    ]
    return [
        dict(
            dimension=np.array([0.02, 0.02, 0.01]),
            polarization=np.array(pol, float),
            position=np.array(pos, float),
            quaternion=R.from_euler("y", ang, degrees=True).as_quat(),
        )
        for pos, pol, ang in rows
    ]


def mp_cuboid_b(dim, pol, p):
    """B of an axis-aligned cuboid centred at the origin, 50 digits: the corner sum of
    d_i d_j Phi (-atan(YZ/(XR)) on the diagonal, ln(Z+R) off it) times J / (4 pi), plus J inside."""
    mp.mp.dps = 50
    a, b, c = [float(v) / 2 for v in dim]
    x, y, z = [float(v) for v in p]
    J = [mp.mpf(float(v)) for v in pol]
    P = second_derivatives(dim, p)
    inside = abs(x) < a and abs(y) < b and abs(z) < c
    return [float(sum(P[i][j] * J[j] for j in range(3)) / (4 * mp.pi) + (J[i] if inside else 0)) for i in range(3)]


def near_edge_cases(rng):
    out = []
    for _ in range(60):
        dim = rng.uniform(0.002, 0.03, 3)
        pol = rng.normal(size=3)
        pol = pol / np.linalg.norm(pol) * rng.uniform(0.2, 1.5)
        h = dim / 2
        axis = rng.integers(3)  # the edge runs along this axis
        q = rng.choice([-1.0, 1.0], 3) * h
        q[axis] = rng.uniform(-0.9, 0.9) * h[axis]
        eps = np.exp(rng.uniform(np.log(1e-9), np.log(1e-1))) * dim.max()
        off = rng.normal(size=3)
        off[axis] = 0.0
        off = off / np.linalg.norm(off) * eps
        p = q + off
        # no coordinate exactly at a face (a face point is a different, documented case)
        out.append(dict(dimension=dim.tolist(), polarization=pol.tolist(), p=p.tolist(),
                        edge_distance_sizes=float(eps / dim.max()), b=mp_cuboid_b(dim, pol, p)))
    return out


def main():
    rng = np.random.default_rng(SEED)
    cases = []
    for i in range(8):
        mags = random_set(rng)
        size, centre, pts = sample_points(rng, mags)
        cases.append(make_case(f"random_{i}", mags, size, centre, pts))
    mags = paper_actuator()
    grid = [(np.array([x, 0.0, z]), "near") for x in np.linspace(-0.03, 0.03, 7) for z in np.linspace(0.02, 0.1, 9)]
    cases.append(make_case("paper_actuator", mags, 0.02, np.zeros(3), grid))
    doc = dict(
        generator="tools/make_fixtures.py",
        magpylib_version=magpy.__version__,
        numpy_version=np.__version__,
        seed=SEED,
        units="SI: m, T, T/m; quaternion [x, y, z, w], local -> parent",
        cases=cases,
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=None, separators=(",", ":")) + "\n")
    n = sum(len(c["points"]) for c in cases)
    print(f"wrote {OUT} ({n} points in {len(cases)} cases)")
    edge = dict(generator="tools/make_fixtures.py", mpmath_dps=50, seed=SEED,
                units="SI: m, T; magnet frame, centre at the origin", points=near_edge_cases(rng))
    OUT_EDGE.write_text(json.dumps(edge, indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {OUT_EDGE} ({len(edge['points'])} points)")


if __name__ == "__main__":
    main()
