"""The ``animations`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..trajectory import TrajectorySet
from . import AnimationsConfig, AnimationSet, make_animation
from .artifacts import read_animations, write_animations


def compute(scenario, cfg: AnimationsConfig, *, trajectory: TrajectorySet, progress=None) -> AnimationSet:
    return make_animation(scenario, trajectory, cfg)


def summary(r: AnimationSet) -> str:
    return f"flight.mp4 and flight.gif, {r.frames} frames ({r.lang})"


STAGE = Stage(
    name="animations",
    config=AnimationsConfig,
    requires=("scenario", "trajectory"),
    compute=compute,
    write=write_animations,
    read=read_animations,
    summary=summary,
)
