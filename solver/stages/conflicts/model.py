"""The conflicts stage's result, and the room the boxes leave for the verifier (its settings
are in :mod:`.config`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...scenario import Scenario

FloatArray = NDArray[np.float64]
CHORD_SAGITTA = 0.01
"""Largest sagitta of the chords on which the boxes of an arc are measured [m]."""
SAMPLE_DT = 0.05
"""The verifier's sample spacing the boxes leave room for [s] (``trajectory.sample_dt``)."""


def sampling_room(scenario: Scenario, i: int, j: int) -> float:
    """Room for the verifier's samples [m]: it joins them by straight lines at constant speed,
    which stray from an accelerating drone by up to ``a_max dt^2 / 8``; a pair whose plan
    touches the separation would be found closer than it is by up to the sum of theirs."""
    a = scenario.drones[i].a_max + scenario.drones[j].a_max
    return a * SAMPLE_DT**2 / 8.0 + 1e-4
STRIP_MERGE = 0.02
"""Overlapping strips of a staircase merge where their bounding box is at most this much larger
than their own areas (strips of neighbouring chords that tile one box)."""
FOLLOW = 0.5
"""Segments whose headings' cosine reaches this get a staircase (the drones head the same
way, within 60 degrees); the others one box."""


@dataclass(frozen=True)
class ConflictSet:
    """Conflict boxes of all drone pairs, in coordination (arc length x arc length) space."""

    drone_ids: tuple[str, ...]
    """Drone ids, in scenario order."""
    pairs: NDArray[np.int64]
    """(n_boxes, 2) drone indices ``(i, j)``, ``i < j``."""
    a: FloatArray
    """(n_boxes, 2) [m] arc-length interval ``[a1, a2]`` on drone i's path."""
    b: FloatArray
    """(n_boxes, 2) [m] arc-length interval ``[b1, b2]`` on drone j's path."""
    min_distance: FloatArray
    """(n_boxes,) [m] least distance between the two paths within the box."""
    location: FloatArray
    """(n_boxes, 3) [m] midpoint of the closest points."""
    reason: tuple[str, ...]
    """(n_boxes,) why the box is forbidden: ``"separation"`` or ``"line_of_sight"``."""
    pairs_checked: int
    """Drone pairs whose path bounding boxes overlapped (the rest were pruned)."""
    segment_pairs_checked: int
    """Segment pairs whose distance was computed exactly."""
    routes: NDArray[np.int64] | None = None
    """(n_boxes, 2) route of drone i and of drone j the box belongs to (None: all route 0)."""
    group: NDArray[np.int64] | None = None
    """(n_boxes,) boxes with one group share one passing order (None: each box its own)."""
    distance: float | None = None
    """``d``: the separation plus ``conflicts.extra_separation`` the separation boxes were built at [m]
    (None: the scenario's separation)."""
    merged: bool = True
    """Whether overlapping boxes of a pair were merged (``conflicts.merge``)."""
    cover: str = "box"
    """How the separation boxes cover each pair's forbidden set (``conflicts.cover``)."""
    strip: float = 0.0
    """The staircase's largest strip as set (0: ``d / 4``) [m]."""

    def __post_init__(self) -> None:
        n = len(self.reason)
        if self.routes is None:
            object.__setattr__(self, "routes", np.zeros((n, 2), dtype=np.int64))
        if self.group is None:
            object.__setattr__(self, "group", np.arange(n, dtype=np.int64))
        shapes = {
            "routes": (n, 2),
            "group": (n,),
            "pairs": (n, 2),
            "a": (n, 2),
            "b": (n, 2),
            "min_distance": (n,),
            "location": (n, 3),
        }
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"ConflictSet.{name} must have shape {shape}")

    def __len__(self) -> int:
        return len(self.reason)

    def on_routes(self, routes) -> NDArray[np.bool_]:
        """(n_boxes,) true for the boxes of the given routes (one index per drone)."""
        r = np.asarray(routes, dtype=np.int64)
        if len(self) == 0:
            return np.zeros(0, dtype=bool)
        return (self.routes[:, 0] == r[self.pairs[:, 0]]) & (self.routes[:, 1] == r[self.pairs[:, 1]])

    def select(self, keep: NDArray[np.bool_]) -> ConflictSet:
        """The boxes where ``keep`` is true (the counts stay those of the whole search)."""
        return dataclasses.replace(
            self,
            pairs=self.pairs[keep],
            a=self.a[keep],
            b=self.b[keep],
            min_distance=self.min_distance[keep],
            location=self.location[keep],
            reason=tuple(r for r, k in zip(self.reason, keep) if k),
            routes=self.routes[keep],
            group=self.group[keep],
        )
