#!/usr/bin/env python3
"""Writes tests/fixtures/mpmath_far_field.json: B and the Jacobian of single cuboids, in the
magnet's own frame, at points from 1 to 1e7 magnet sizes from the centre, evaluated with mpmath
at 80 significant digits.

Why: in double precision the closed form's corner terms cancel, and its relative error grows
like eps * (distance / size)^3 (magpylib 6.3 is off by 20 % at 1e3 m on the default actuator).
The corner sum at 80 digits keeps more than 50 digits even at 1e7 sizes (it loses about
3 log10(distance / size) digits), so it is an independent reference for the f64 path's
closed form near the switch and for its far-field rule beyond (docs/physics.md).

B is the corner sum of d_i d_j Phi times J / (4 pi) (the same sum as tools/make_fixtures.py);
the Jacobian is the corner sum of the third derivatives d_i d_j d_k Phi of the box potential
(1/R on the mixed one, X / (R (R + Z)) and its permutations, and the pure ones from the
vanishing Laplacian), times J / (4 pi).

Usage: python3 tools/make_far_field_fixtures.py   (needs: pip install mpmath numpy)
"""

import json
from pathlib import Path

import mpmath as mp
import numpy as np

from box_potential import corners, second_derivatives

SEED = 20261216
OUT = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "mpmath_far_field.json"


def corner_sums(dim, p):
    """Second (P2[i][j]) and third (P3[i][j][k]) derivatives of the box potential at p."""
    P2 = second_derivatives(dim, p)
    mixed = {}  # keys: sorted index triples with a repeated index, and (0, 1, 2)
    for key in [(0, 1, 2), (0, 0, 1), (0, 1, 1), (0, 0, 2), (0, 2, 2), (1, 1, 2), (1, 2, 2)]:
        mixed[key] = mp.mpf(0)
    for s, X, Y, Z, R in corners(dim, p):
        # d/dX ln(Z + R) = X / (R (R + Z)), d/dZ ln(Z + R) = 1 / R, etc.
        mixed[(0, 1, 2)] += s / R
        mixed[(0, 0, 1)] += s * X / (R * (R + Z))  # d_x d_x d_y: d_x of ln(Z+R)
        mixed[(0, 1, 1)] += s * Y / (R * (R + Z))
        mixed[(0, 0, 2)] += s * X / (R * (R + Y))
        mixed[(0, 2, 2)] += s * Z / (R * (R + Y))
        mixed[(1, 1, 2)] += s * Y / (R * (R + X))
        mixed[(1, 2, 2)] += s * Z / (R * (R + X))
    # Pure third derivatives from d_k (laplacian Phi) = 0 outside the box.
    xxx = -(mixed[(0, 1, 1)] + mixed[(0, 2, 2)])
    yyy = -(mixed[(0, 0, 1)] + mixed[(1, 2, 2)])
    zzz = -(mixed[(0, 0, 2)] + mixed[(1, 1, 2)])
    pure = {0: xxx, 1: yyy, 2: zzz}

    def d3(i, j, k):
        t = tuple(sorted((i, j, k)))
        if t[0] == t[1] == t[2]:
            return pure[t[0]]
        return mixed[t]

    P3 = [[[d3(i, j, k) for k in range(3)] for j in range(3)] for i in range(3)]
    return P2, P3


def field(dim, pol, p):
    mp.mp.dps = 80
    J = [mp.mpf(float(v)) for v in pol]
    P2, P3 = corner_sums(dim, p)
    k = 1 / (4 * mp.pi)
    b = [float(k * sum(P2[i][j] * J[j] for j in range(3))) for i in range(3)]
    jac = [[float(k * sum(P3[i][j][l] * J[j] for j in range(3))) for l in range(3)] for i in range(3)]
    return b, jac


def main():
    rng = np.random.default_rng(SEED)
    points = []
    # Distances from the centre in magnet sizes (largest edge), log-uniform from 1.2 to 1e7,
    # with extra points around the f64 switch (10-60 sizes).
    distances = list(np.exp(rng.uniform(np.log(1.2), np.log(1e7), 90)))
    distances += list(np.exp(rng.uniform(np.log(10), np.log(60), 30)))
    for d in distances:
        dim = rng.uniform(0.002, 0.03, 3)
        pol = rng.normal(size=3)
        pol = pol / np.linalg.norm(pol) * rng.uniform(0.2, 1.5)
        u = rng.normal(size=3)
        u = u / np.linalg.norm(u)
        p = u * d * dim.max()
        if np.all(np.abs(p) <= dim / 2 * 1.05):
            continue
        b, jac = field(dim, pol, p)
        points.append(dict(dimension=dim.tolist(), polarization=pol.tolist(), p=p.tolist(),
                           distance_sizes=float(d), b=b, jacobian=jac))
    doc = dict(generator="tools/make_far_field_fixtures.py", mpmath_dps=80, seed=SEED,
               units="SI: m, T, T/m; magnet frame, centre at the origin; jacobian[i][k] = dB_i/dx_k",
               points=points)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {OUT} ({len(points)} points)")


if __name__ == "__main__":
    main()
