"""Local east-north-up metres to latitude, longitude and height on the WGS 84 ellipsoid.

A point ``(e, n, u)`` [m] of the local frame whose origin is at geodetic ``(lat0, lon0, h0)`` is
first put in Earth-centred, Earth-fixed coordinates, ``X = X0 + R^T (e, n, u)`` with ``X0`` the
origin's and ``R`` the ENU rotation at the origin, then turned back into geodetic coordinates by
the standard fixed-point iteration on latitude, ``phi = atan2(Z, p (1 - e^2 N / (N +
h)))``, ``h = p cos phi + Z sin phi - a sqrt(1 - e^2 sin^2 phi)``, until it moves less than 1e-14
rad (a few iterations near the ground). Exact, with no flat-Earth approximation: the frame's
``u`` is along the origin's vertical, so a point 1 km away at ``u = 0`` is 8 cm above the
ellipsoid there. Heights are above the ellipsoid; a mission's altitudes are relative to its
home, so only the difference from the origin's counts.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
A = 6378137.0
"""[m] WGS 84 semi-major axis."""
F = 1.0 / 298.257223563
"""WGS 84 flattening."""
E2 = F * (2.0 - F)
"""First eccentricity squared."""


def geodetic_to_ecef(lat: FloatArray, lon: FloatArray, h: FloatArray) -> FloatArray:
    """(k, 3) [m] ECEF of geodetic latitude and longitude [deg] and ellipsoidal height [m]."""
    phi, lam = np.radians(lat), np.radians(lon)
    n = A / np.sqrt(1.0 - E2 * np.sin(phi) ** 2)
    ring = (n + h) * np.cos(phi)
    return np.column_stack([ring * np.cos(lam), ring * np.sin(lam), (n * (1.0 - E2) + h) * np.sin(phi)])


def enu_to_geodetic(enu: FloatArray, lat0: float, lon0: float, h0: float) -> FloatArray:
    """(k, 3) ``[lat deg, lon deg, h m]`` of local ENU points (k, 3) [m] about the origin."""
    phi, lam = np.radians(lat0), np.radians(lon0)
    sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
    rot = np.array([[-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp]])  # rows: e, n, u
    x = geodetic_to_ecef(np.array([lat0]), np.array([lon0]), np.array([h0]))[0] + np.asarray(enu) @ rot
    p = np.hypot(x[:, 0], x[:, 1])
    lat = np.arctan2(x[:, 2], p * (1.0 - E2))
    for _ in range(20):
        n = A / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
        h = p * np.cos(lat) + x[:, 2] * np.sin(lat) - A * np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
        new = np.arctan2(x[:, 2], p * (1.0 - E2 * n / (n + h)))
        done = np.abs(new - lat).max(initial=0.0) < 1e-14
        lat = new
        if done:
            break
    h = p * np.cos(lat) + x[:, 2] * np.sin(lat) - A * np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
    return np.column_stack([np.degrees(lat), np.degrees(np.arctan2(x[:, 1], x[:, 0])), h])
