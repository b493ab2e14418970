"""Crazyflie / Crazyswarm2 trajectories: the ``uav_trajectory`` CSV, one per drone and upload.

The format (Crazyswarm2's ``crazyflie_py.uav_trajectory``, the firmware's ``poly4d``): a header
line, then one row per piece, ``Duration,x^0,...,x^7,y^0,...,y^7,z^0,...,z^7,yaw^0,...,yaw^7``:
the piece's duration [s] and, per axis, the coefficients of a degree-7 polynomial in the
piece's own time ``u`` in ``[0, Duration]`` [s], ascending powers; positions [m], yaw [rad].
A trajectory starts at ``u = 0`` of its first piece when it is started.

The toolkit's pieces are already polynomials of degree 7 at most in scaled time ``tau = u / T``,
so the file is exact: ``a_j = c_j / T^j`` (lower degrees padded with zeros). Yaw is 0, or the
direction of flight (:mod:`.heading`, fitted: its largest error is printed).

**Memory.** The Crazyflie keeps uploaded trajectories in 4 kB: :data:`MEMORY_PIECES` (31) pieces
of 132 bytes. A flight with more pieces is split into uploads of at most ``max_pieces`` pieces
each, as even as can be, each exact and starting at rest or in motion where the last one ended;
the index lists each upload's start in plan time, and the user starts upload ``k + 1`` at the end
of upload ``k`` (to upload one while another flies, both must fit: ``--max-pieces 15``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..stages.trajectory.model import DroneTrajectory
from .heading import heading_pieces

FloatArray = NDArray[np.float64]
DEGREE = 7
MEMORY_PIECES = 31
"""Pieces the Crazyflie's 4 kB trajectory memory holds (4096 // (33 * 4) bytes)."""
HEADER = ",".join(
    ["Duration"] + [f"{axis}^{j}" for axis in ("x", "y", "z", "yaw") for j in range(DEGREE + 1)]
)


def local_pieces(tr: DroneTrajectory) -> tuple[FloatArray, FloatArray]:
    """``(durations (n,) [s], coefficients (n, 8, 3))`` of ``tr`` in each piece's own time, ascending
    powers, padded to degree 7.

    Raises
    ------
    ConfigError
        When a piece has a degree above 7 (the format's).
    """
    degree = tr.coeffs.shape[1] - 1
    if degree > DEGREE:
        raise ConfigError(
            f"export crazyswarm: drone {tr.drone} flies pieces of degree {degree}; the format holds "
            f"{DEGREE} at most"
        )
    dur = np.diff(tr.breaks)
    out = np.zeros((len(dur), DEGREE + 1, 3))
    out[:, : degree + 1, :] = tr.coeffs / dur[:, None, None] ** np.arange(degree + 1)[None, :, None]
    return dur, out


def uploads(pieces: int, max_pieces: int) -> list[tuple[int, int]]:
    """``[(first, end), ...]``: the pieces of each upload (``end`` exclusive), as even as can be."""
    count = max(1, math.ceil(pieces / max_pieces))
    cuts = [round(i * pieces / count) for i in range(count + 1)]
    return list(zip(cuts[:-1], cuts[1:]))


def crazyswarm_rows(tr: DroneTrajectory, yaw: str) -> tuple[FloatArray, float]:
    """``(rows (n, 33), yaw error [rad])``: one row of the format per piece of ``tr``; the yaw
    error is 0 for ``yaw == "zero"``."""
    dur, c = local_pieces(tr)
    rows = np.zeros((len(dur), 1 + 4 * (DEGREE + 1)))
    rows[:, 0] = dur
    for axis in range(3):
        rows[:, 1 + axis * 8 : 9 + axis * 8] = c[:, :, axis]
    error = 0.0
    if yaw == "heading":
        rows[:, 25:33], error = heading_pieces(tr)
    return rows, error


def format_rows(rows: FloatArray) -> str:
    """The CSV text of the format: its header and the rows."""
    return format_csv(HEADER.split(","), rows)


def format_csv(header: list[str], rows: FloatArray) -> str:
    """CSV text: the header and the rows, each float written to round-trip (``repr``)."""
    lines = [",".join(header)]
    lines += [",".join(map(repr, row)) for row in rows.tolist()]
    return "\n".join(lines) + "\n"
