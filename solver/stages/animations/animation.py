"""Animations of all drones flying (top view): trails, a circle of radius separation / 2 around
each drone that turns red while its separation is violated, the time, the obstacles.

Frames are drawn once with matplotlib's Agg canvas and sent both to an MP4 (H.264 through the
ffmpeg that the imageio-ffmpeg package ships, one encoder thread so that the file is
reproducible) and, scaled down and mapped onto one palette taken from three frames spread over
the flight, to a GIF (Pillow).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.typing import NDArray
from PIL import Image

from ...scenario import Scenario
from ..drawing.axes import draw_obstacles, frame_axes
from ..drawing.style import LIMIT, Labels, color
from ..trajectory import TrajectorySet

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Animation:
    """What the animation shows, sampled at its frames."""

    t: FloatArray
    """(m,) frame times [s]."""
    p: FloatArray
    """(n, m, 2) positions [m]."""
    airborne: NDArray[np.bool_]
    """(n, m)"""
    violating: NDArray[np.bool_]
    """(n, m) closer than the separation to another airborne drone."""
    fps: int
    trail: float
    """Trail length [s]."""


def build_animation(
    scenario: Scenario, traj: TrajectorySet, max_frames: int, fps: int, trail: float
) -> Animation:
    """Frame times (at most ``max_frames``, ``fps`` per second of flight where that fits) and the
    state of every drone at them."""
    t0 = min(d.breaks[0] for d in traj.drones)
    t1 = max(d.breaks[-1] for d in traj.drones)
    m = int(max(2, min(max_frames, round((t1 - t0) * fps) + 1)))
    t = np.linspace(t0, t1, m)
    p = np.stack([d.evaluate(t, 0) for d in traj.drones])
    air = np.stack([(t >= d.breaks[0]) & (t <= d.breaks[-1]) for d in traj.drones])
    n = len(traj.drones)
    viol = np.zeros((n, m), dtype=bool)
    for i in range(n):
        for j in range(i + 1, n):
            close = (np.linalg.norm(p[i] - p[j], axis=1) < scenario.separation) & air[i] & air[j]
            viol[i] |= close
            viol[j] |= close
    return Animation(t, p[:, :, :2], air, viol, fps, trail)


def render(scenario: Scenario, anim: Animation, labels: Labels, mp4: Path, gif: Path, gif_width: int) -> int:
    """Write both files; return the number of frames."""
    fig = Figure(figsize=(7.2, 5.4), dpi=100)  # 720 x 540 pixels, a multiple of 2 both ways
    ax = fig.add_axes((0.08, 0.08, 0.9, 0.86))
    draw_obstacles(ax, scenario, labels)
    frame_axes(ax, scenario, labels)
    n, m = anim.airborne.shape
    trails, dots, rings, stamp = _moving_artists(ax, scenario, n)
    for k, drone in enumerate(scenario.drones):
        ax.plot(*drone.goal[:2], marker="*", ms=6, color=color(k), mec="black", mew=0.4)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # the static scene once; each frame draws only the moving artists on a copy
    background = canvas.copy_from_bbox(fig.bbox)
    moving = [*trails, *rings, *dots, stamp]
    width, height = canvas.get_width_height()
    writer = _mp4_writer(mp4, (width, height), anim.fps)
    writer.send(None)
    gif_frames: list[Image.Image] = []
    gif_height = int(round(height * gif_width / width / 2) * 2)

    def frame(f: int) -> np.ndarray:
        """Pixels (h, w, 4) of frame f: the background, then the moving artists at t_f."""
        t = anim.t[f]
        lo = np.searchsorted(anim.t, t - anim.trail)
        seg = slice(lo, f + 1)
        for k in range(n):
            mask = anim.airborne[k, seg]
            trails[k].set_data(anim.p[k, seg, 0][mask], anim.p[k, seg, 1][mask])
            if anim.airborne[k, f]:
                x, y = anim.p[k, f]
                dots[k].set_data([x], [y])
                rings[k].center = (x, y)
                rings[k].set_visible(True)
                rings[k].set_edgecolor(LIMIT if anim.violating[k, f] else color(k))
                rings[k].set_linewidth(1.6 if anim.violating[k, f] else 0.8)
            else:
                dots[k].set_data([], [])
                rings[k].set_visible(False)
        stamp.set_text(labels("t = {t:.1f} s", t=t))
        canvas.restore_region(background)
        for artist in moving:
            ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())

    def small(rgba: np.ndarray) -> Image.Image:
        return Image.fromarray(rgba[:, :, :3]).resize((gif_width, gif_height), Image.Resampling.BILINEAR)

    # one GIF palette from three frames spread over the flight (every drone in the air at one of
    # them), so that each frame is only mapped onto it
    samples = [small(frame(f)) for f in sorted({m // 4, m // 2, (3 * m) // 4})]
    mosaic = Image.new("RGB", (gif_width, gif_height * len(samples)))
    for q, im in enumerate(samples):
        mosaic.paste(im, (0, q * gif_height))
    palette = mosaic.quantize(colors=160, method=Image.Quantize.MEDIANCUT)
    try:
        for f in range(m):
            rgba = frame(f)
            writer.send(rgba)
            gif_frames.append(small(rgba).quantize(palette=palette, dither=Image.Dither.NONE))
    finally:
        writer.close()
    _save_gif(gif, gif_frames, anim.fps)
    return m


def _moving_artists(ax, scenario: Scenario, n: int):
    """Per drone its trail, its dot and its ring of half the separation (hidden until it flies),
    and the time stamp: the artists each frame redraws."""
    trails = [ax.plot([], [], color=color(k), lw=1.0, alpha=0.8, animated=True)[0] for k in range(n)]
    dots = [
        ax.plot([], [], "o", color=color(k), ms=4, mec="black", mew=0.4, animated=True)[0] for k in range(n)
    ]
    rings = []
    for k in range(n):
        ring = Circle((0, 0), scenario.separation / 2, fill=False, edgecolor=color(k), lw=0.8, animated=True)
        ring.set_visible(False)
        ax.add_patch(ring)
        rings.append(ring)
    stamp = ax.text(
        0.02,
        0.97,
        "",
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=9,
        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
        animated=True,
    )
    return trails, dots, rings, stamp


def _mp4_writer(mp4: Path, size: tuple[int, int], fps: float):
    """The MP4 encoder (H.264, one thread, bit-exact, no metadata: the same bytes for the same
    frames), primed with ``send(None)`` by the caller."""
    return imageio_ffmpeg.write_frames(
        str(mp4),
        size,
        fps=fps,
        codec="libx264",
        pix_fmt_in="rgba",
        pix_fmt_out="yuv420p",
        quality=None,
        bitrate=None,
        macro_block_size=2,
        output_params=[
            "-threads",
            "1",
            "-crf",
            "23",
            "-preset",
            "medium",
            "-bitexact",
            "-map_metadata",
            "-1",
        ],
    )


def _save_gif(gif: Path, frames: list[Image.Image], fps: float) -> None:
    """The GIF of the frames, already mapped onto one palette."""
    frames[0].save(
        gif,
        save_all=True,
        append_images=frames[1:],
        duration=round(1000 / fps),
        loop=0,
        optimize=False,
        disposal=1,
    )
