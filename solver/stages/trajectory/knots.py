"""The knots of a minimum-snap curve: the key points it passes (those closer in time than
:data:`~solver.motion.smooth.MIN_PIECE` thinned out) and the free joints that cut long pieces."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...motion.smooth import MIN_PIECE

FloatArray = NDArray[np.float64]


def kept_key_points(times: FloatArray, least: float = MIN_PIECE) -> NDArray[np.int64]:
    """Indices of the key points a minimum-snap curve passes: the first, the last, and each
    other one at least ``least`` [s] after the last kept and before the arrival. Key points can
    lie microseconds apart (a box's corner beside a path's), and a piece that short needs a
    jerk of 1e5 m/s^3; one left out is within ``v_max least`` of a kept one (verified)."""
    kept = [0]
    end = float(times[-1])
    for k in range(1, len(times) - 1):
        if times[k] - times[kept[-1]] >= least and end - times[k] >= least:
            kept.append(k)
    if len(times) > 1:
        kept.append(len(times) - 1)
    return np.array(kept, dtype=np.int64)


def thinned(points: FloatArray, times: FloatArray, per_piece: NDArray[np.int64], radius: FloatArray):
    """The key points :func:`kept_key_points` keeps, with each span between them taking the
    most samples and the least radius of the timetable segments it covers: ``(points, times,
    per_piece, radius)``. The corridor is then built round the chords between kept points (its
    half-spaces hold each whole chord), so every fixed knot lies inside it."""
    kept = kept_key_points(times)
    spans = list(zip(kept[:-1], kept[1:], strict=True))
    return (
        points[kept],
        times[kept],
        np.array([per_piece[a:b].max() for a, b in spans], dtype=np.int64),
        np.array([radius[a:b].min() for a, b in spans]),
    )


def knots_of(points: FloatArray, times: FloatArray, max_time: float):
    """Knots of the polynomial: the key points, plus free joints that cut every piece longer than
    ``max_time`` into equal parts (better conditioning; the unconstrained optimum is unchanged,
    since a C^3 joint without a prescribed position only enlarges the spline space).

    Returns knots (m, 3) (free ones on the segment, for reference), their times (m,), the
    fixed mask (m,), the timetable segment of each piece (m - 1, 2, 3) and its index (m - 1,).
    """
    knots, ktimes, fixed, segments, parent = [points[0]], [times[0]], [True], [], []
    for k in range(len(points) - 1):
        T = times[k + 1] - times[k]
        parts = max(1, int(math.ceil(T / max_time - 1e-9)))
        for q in range(1, parts + 1):
            f = q / parts
            knots.append(points[k] + f * (points[k + 1] - points[k]))
            ktimes.append(times[k] + f * T)
            fixed.append(q == parts)
            segments.append((points[k], points[k + 1]))
            parent.append(k)
        ktimes[-1] = times[k + 1]
        knots[-1] = points[k + 1]
    return (
        np.array(knots),
        np.array(ktimes),
        np.array(fixed),
        np.array(segments, dtype=float).reshape(-1, 2, 3),
        np.array(parent, dtype=np.int64),
    )


__all__ = ["kept_key_points", "knots_of", "thinned"]
