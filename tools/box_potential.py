"""The box potential's corner sums shared by the fixture generators (tools/make_fixtures.py,
tools/make_far_field_fixtures.py), at mpmath's working precision (`mp.mp.dps`, set by the
caller).

A uniformly polarised cuboid's B is J / (4 pi) times the second derivatives d_i d_j Phi of the
potential of its box, summed over the eight corners with the sign s = sx sy sz: -atan(YZ/(XR))
on the diagonal, ln(Z + R) and its permutations off it (plus J inside the magnet).
"""

import mpmath as mp


def corners(dim, p):
    """The box of edges `dim` centred at the origin seen from `p`: (s, X, Y, Z, R) per corner."""
    a, b, c = [mp.mpf(float(v)) / 2 for v in dim]
    x, y, z = [mp.mpf(float(v)) for v in p]
    for sx, X in ((1, x + a), (-1, x - a)):
        for sy, Y in ((1, y + b), (-1, y - b)):
            for sz, Z in ((1, z + c), (-1, z - c)):
                yield sx * sy * sz, X, Y, Z, mp.sqrt(X * X + Y * Y + Z * Z)


def second_derivatives(dim, p):
    """d_i d_j Phi at `p` as a symmetric 3 x 3 list."""
    P = [[mp.mpf(0)] * 3 for _ in range(3)]
    for s, X, Y, Z, R in corners(dim, p):
        P[0][0] -= s * mp.atan(Y * Z / (X * R))
        P[1][1] -= s * mp.atan(X * Z / (Y * R))
        P[2][2] -= s * mp.atan(X * Y / (Z * R))
        P[0][1] += s * mp.log(Z + R)
        P[0][2] += s * mp.log(Y + R)
        P[1][2] += s * mp.log(X + R)
    P[1][0], P[2][0], P[2][1] = P[0][1], P[0][2], P[1][2]
    return P
