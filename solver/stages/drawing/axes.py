"""What every drawing starts from: a figure, the world's axes, the obstacles, the legend, and the
``gid`` of a drone's artists. Every artist that stands for a drone carries ``gid = "drone:<id>"``
so that tests can count drawn drones without looking at pixels.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyBboxPatch, Rectangle
from numpy.typing import NDArray

from ...geometry import Box, Cylinder
from ...scenario import Scenario
from .style import CLEARANCE, OBSTACLE, Labels

FloatArray = NDArray[np.float64]


def new_figure(width: float, height: float, **kw) -> Figure:
    return Figure(figsize=(width, height), layout="constrained", **kw)


def side_legend(ax) -> None:
    """Legend beside the axes; in columns of at most 20 entries, smaller beyond 12 (swarms)."""
    handles, _ = ax.get_legend_handles_labels()
    n = len(handles)
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        frameon=False,
        ncols=max(1, math.ceil(n / 20)),
        fontsize=7 if n <= 12 else 5,
    )


def gid(drone: str) -> str:
    return f"drone:{drone}"


def draw_obstacles(ax, scenario: Scenario, labels: Labels, clearance: bool = True) -> None:
    """Obstacle footprints (top view), each with its clearance zone shaded around it."""
    c = scenario.obstacle_clearance
    first = True
    for obs in scenario.obstacles:
        kw = {"label": labels("obstacle")} if first else {}
        zkw = {"label": labels("clearance zone")} if first and clearance else {}
        if isinstance(obs, Box):
            (x0, y0), (x1, y1) = obs.lo[:2], obs.hi[:2]
            if clearance:
                ax.add_patch(
                    FancyBboxPatch(
                        (x0, y0),
                        x1 - x0,
                        y1 - y0,
                        boxstyle=f"round,pad={c},rounding_size={c}",
                        facecolor=CLEARANCE,
                        edgecolor="none",
                        alpha=0.45,
                        zorder=1,
                        **zkw,
                    )
                )
            if _labelled(scenario, min(x1 - x0, y1 - y0), obs.hi[2]):  # how tall: some are flown over
                _height_label(ax, (x0 + x1) / 2, (y0 + y1) / 2, obs.hi[2])
            ax.add_patch(
                Rectangle(
                    (x0, y0),
                    x1 - x0,
                    y1 - y0,
                    facecolor=OBSTACLE,
                    edgecolor="none",
                    alpha=0.9,
                    zorder=2,
                    **kw,
                )
            )
        else:
            center = obs.center[:2]
            r = obs.radius
            top = obs.z_max if isinstance(obs, Cylinder) else obs.center[2] + r
            if _labelled(scenario, 2 * r, top):
                _height_label(ax, *center, top)
            if clearance:
                ax.add_patch(
                    Circle(center, r + c, facecolor=CLEARANCE, edgecolor="none", alpha=0.45, zorder=1, **zkw)
                )
            ax.add_patch(Circle(center, r, facecolor=OBSTACLE, edgecolor="none", alpha=0.9, zorder=2, **kw))
        first = False


def _height_label(ax, x: float, y: float, top: float) -> None:
    """An obstacle's height ``top`` [m] written on it, at ``(x, y)``."""
    ax.text(x, y, f"{top:.0f} m", ha="center", va="center", fontsize=6, color="white", zorder=3, clip_on=True)


def _labelled(scenario: Scenario, width: float, top: float) -> bool:
    """Write an obstacle's height on it: 3D, lower than the world, and wide enough for the text."""
    span = float(max(scenario.bounds_max[:2] - scenario.bounds_min[:2]))
    return (
        scenario.dimension == 3
        and math.isfinite(top)
        and top < scenario.bounds_max[2]
        and width >= 0.07 * span
    )


def frame_axes(ax, scenario: Scenario, labels: Labels, content: FloatArray | None = None) -> None:
    """Axes over the world's bounds; over the ``content`` points (k, 3) plus a margin instead when
    they fill less than half of the bounds along an axis (a world sized for a parameter sweep)."""
    lo, hi = scenario.bounds_min.copy(), scenario.bounds_max.copy()
    if content is not None and len(content):
        c_lo, c_hi = content.min(axis=0), content.max(axis=0)
        pad = 0.08 * float(np.max(c_hi[:2] - c_lo[:2]))
        for k in range(2):
            if c_hi[k] - c_lo[k] < 0.5 * (hi[k] - lo[k]):
                lo[k], hi[k] = max(lo[k], c_lo[k] - pad), min(hi[k], c_hi[k] + pad)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(labels("x [m]"))
    ax.set_ylabel(labels("y [m]"))


def aspect_height(scenario: Scenario, width: float, extra: float = 0.6) -> float:
    span = scenario.bounds_max[:2] - scenario.bounds_min[:2]
    return min(width * float(span[1] / span[0]) + extra, 1.3 * width)
