"""The ``animations`` stage: the flight as an MP4 and a GIF, drawn from the saved trajectories
(:mod:`.animation` samples and renders it)."""

from __future__ import annotations

from dataclasses import dataclass

from ...scenario import Scenario
from ..trajectory import TrajectorySet
from .animation import Animation, build_animation
from .config import AnimationsConfig


@dataclass(frozen=True)
class AnimationSet:
    """Output of the ``animations`` stage."""

    animation: Animation | None
    """The sampled motion (None when read back)."""
    frames: int
    lang: str
    gif_width: int


def make_animation(scenario: Scenario, traj: TrajectorySet, cfg: AnimationsConfig) -> AnimationSet:
    """The sampled motion the animations show (rendered when written)."""
    anim = build_animation(scenario, traj, cfg.max_frames, cfg.fps, cfg.trail)
    return AnimationSet(anim, len(anim.t), cfg.lang, cfg.gif_width)


__all__ = ["AnimationSet", "AnimationsConfig", "make_animation"]
