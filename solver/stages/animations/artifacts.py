"""The ``animations`` stage's artifacts."""

from __future__ import annotations

import json
from pathlib import Path

from ...errors import ArtifactError
from ...files import write_json
from ..base import StageContext
from ..drawing.style import Labels, paper_style
from . import AnimationSet
from .animation import render as render_animation


def write_animations(result: AnimationSet, folder: Path, ctx: StageContext) -> None:
    """``flight.mp4`` and ``flight.gif``, and ``index.json``."""
    labels = Labels(result.lang)
    with paper_style(labels):
        mp4, gif = folder / "flight.mp4", folder / "flight.gif"
        frames = render_animation(ctx.scenario, result.animation, labels, mp4, gif, result.gif_width)
    index = {"lang": result.lang, "frames": frames, "files": ["flight.mp4", "flight.gif"]}
    write_json(index, folder / "index.json")


def read_animations(folder: Path, ctx: StageContext) -> AnimationSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        return AnimationSet(None, int(data["frames"]), str(data["lang"]), 0)
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder / 'index.json'}: unreadable artifact ({exc})") from None
