"""One sense of turning round the obstacles for the whole fleet: the route sets that the
prioritized strategy also tries.

Left to itself, each drone of a prioritized pass takes whichever of its routes lands it first
given the drones placed before it, so two streams that meet round an obstacle pass it on both
sides and cross each other twice. Traffic keeps to one side instead: if every drone keeps the
obstacles on its left (or every drone on its right), streams that meet go round an obstacle the
same way, like a roundabout, and merge instead of crossing.

**Winding.** A route's polyline ``p_0 .. p_m`` turns round an obstacle centred at ``c`` (its
axis for a cylinder, its centre for a box or a sphere, in the horizontal plane) by the signed
angle

    ``w_c = sum_k atan2((p_k - c) x (p_{k+1} - c), (p_k - c) . (p_{k+1} - c))``,

positive where the route keeps ``c`` on its left (anticlockwise round it). Its sense is
``W = sum_c w_c`` over the obstacles; two routes of one drone that pass an obstacle on opposite
sides differ there by about ``2 pi``, and elsewhere by little. The anticlockwise set gives each
drone of several routes its routes of largest ``W``, the clockwise set those of least ``W`` (a
route and the same route at its flight level, :mod:`solver.stages.paths.flight_levels`, turn
alike: both are in the set).

Measured on the generated 50-drone swap round one pillar (``solver generate --kind swap
--drones 50 --seed 1``): the first prioritized pass lands the fleet at 106.32 s on every route,
95.57 s anticlockwise and 97.49 s clockwise, against a lower bound of 70.10 s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...geometry import Box, Cylinder, Sphere
from .problem import Problem, track_feasible

FloatArray = NDArray[np.float64]
SAME = 1e-6
"""Routes whose senses differ by less than this [rad] turn alike: no set is made of them."""


def centres(obstacles) -> FloatArray:
    """(n, 2) [m] each obstacle's centre in the horizontal plane."""
    out = []
    for o in obstacles:
        if isinstance(o, Cylinder):
            out.append(o.center)
        elif isinstance(o, Box):
            out.append(0.5 * (np.asarray(o.lo[:2]) + np.asarray(o.hi[:2])))
        elif isinstance(o, Sphere):
            out.append(o.center[:2])
    return np.asarray(out, dtype=float).reshape(-1, 2)


def winding(polyline: FloatArray, centre: FloatArray) -> float:
    """``W`` [rad] of ``polyline`` (k, 2 or 3) round the ``centre`` points (n, 2) (see the
    module docstring)."""
    p = np.asarray(polyline, dtype=float)[:, None, :2] - centre[None, :, :]  # (k, n, 2)
    a, b = p[:-1], p[1:]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = np.einsum("kni,kni->kn", a, b)
    return float(np.arctan2(cross, dot).sum())


def one_sense_routes(prob: Problem, allowed: dict[int, set[int]] | None) -> list[dict[int, set[int]]]:
    """The anticlockwise and the clockwise route sets (drone -> its routes of that sense) within
    ``allowed`` (None: every route), for the multirotors whose usable routes turn differently;
    the other drones keep their ``allowed`` routes. Empty where no drone's routes differ."""
    c = centres(prob.scenario.obstacles)
    if not len(c):
        return []
    keys = prob.keys
    left: dict[int, set[int]] = {}
    right: dict[int, set[int]] = {}
    for i, d in enumerate(prob.scenario.drones):
        if d.fixed_speed:
            continue
        mine = allowed[i] if allowed is not None and i in allowed else None
        routes = [
            keys.tracks[k][1] for k in keys.of(i)
            if (mine is None or keys.tracks[k][1] in mine) and track_feasible(prob, k)
        ]
        if len(routes) < 2:
            continue
        w = {r: winding(prob.paths.routes(i)[r], c) for r in routes}
        most, least = max(w.values()), min(w.values())
        if most - least < SAME:
            continue
        left[i] = {r for r in routes if w[r] >= most - SAME}  # (a route and its flight level's)
        right[i] = {r for r in routes if w[r] <= least + SAME}
    if not left:
        return []
    rest = {i: r for i, r in (allowed or {}).items() if i not in left}
    return [{**rest, **left}, {**rest, **right}]


__all__ = ["centres", "one_sense_routes", "winding"]
