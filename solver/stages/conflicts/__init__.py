"""Stage ``conflicts``: where two drones' paths come closer than the separation.

For drones ``i`` and ``j`` with paths ``P_i(s)``, ``P_j(r)`` parametrised by arc length, the
*coordination space* of the pair is the rectangle ``[0, L_i] x [0, L_j]``: a point ``(s, r)``
is "i at s while j at r". The pair is in conflict at ``(s, r)`` when
``|P_i(s) - P_j(r)| < d`` with ``d = safety.separation + margin``.

For one segment ``e`` of ``i`` and one segment ``f`` of ``j`` the conflicting set is convex, and
its bounding box is ``[a1, a2] x [b1, b2]`` with ``[a1, a2] = {s in e : dist(P_i(s), f) <= d}``
and likewise for ``b``; both intervals are solved exactly
(:func:`solver.geometry.segment_interval_within`).

**Cover** (``conflicts.cover``). ``box``: boxes that overlap are merged into their bounding
box, so the pair's joint progress ``(s_i(t), s_j(t))`` stays out of all conflicts exactly when
it stays out of every box; one box, one passing order. But one box forbids *following*: two
drones flying the same way along a shared stretch form a long diagonal band, and its bounding
box makes the second wait until the first has left the whole stretch. ``staircase`` (the
default) covers the set more tightly where the two segments head the same way (within 60
degrees, where the set lies along the diagonal): ``[a1, a2]`` is cut into strips of at most
``conflicts.strip`` (auto: ``d / 4``) and each strip ``[s_k, s_k+1]`` gets the exact interval of
``f`` within ``d`` of the sub-segment ``P_i([s_k, s_k+1])``, so the strip boxes cover the set;
segments that cross or meet head on keep one box each, merged with the boxes they overlap (a
strip gains nothing there). Boxes of a pair that overlap or touch form one connected set, which
a monotone joint progress passes wholly on one side: they share one passing order (their
``group``), so a follower may trail the leader at about ``d`` plus a strip.

A box carries a ``reason``: ``"separation"`` or ``"line_of_sight"``.

**Line of sight.** A coupling ``line_of_sight_blocked`` of drones ``i``, ``j`` and obstacle ``O``
forbids the set ``V = {(s, r) : g(s, r) > -m}`` with ``g(s, r) = min_{x in [P_i(s), P_j(r)]}
sd_O(x)`` the least signed distance to ``O`` over the segment joining the drones (negative when
the segment passes through ``O``) and ``m = conflicts.sight_margin``. ``V`` is not convex, so it
is covered by boxes (a staircase). The rectangle is cut into cells of ``h_i x h_j`` (at most
``conflicts.sight_step``); moving either end of the segment by ``delta`` changes ``g`` by at
most ``delta`` (``sd_O`` is 1-Lipschitz), and within a cell each end moves at most half a cell,
so a cell is forbidden when ``g(centre) > -m - max(h_i, h_j) / 2``: the cover is conservative.
Forbidden cells are grouped into connected components (8-neighbours). Each component is cut into
strips of ``conflicts.sight_strip`` cells along ``r``; each maximal run of forbidden cells of a
strip becomes a box, and boxes of consecutive strips with the same run merge. A monotone path
through the coordination space passes a connected set wholly on one side, so all the boxes of
one component share one passing order (their ``group``): one binary per component.

**Routes.** With alternative routes per drone (:attr:`PathSet.alternatives`) every pair of
routes gets its own boxes; ``routes`` says which (the schedule picks one route per drone).

**Flight paths.** The boxes are measured on what the drones fly: each route's flight path
(:meth:`PathSet.flight`, lines and arcs), as the polyline of its chords
(:meth:`solver.motion.flightpath.FlightPath.chords`, sagitta ``e`` at most ``CHORD_SAGITTA``). A point
of the path at arc length ``sigma`` lies within ``e`` of the chord point at the same fraction of
its chord, so the boxes of a pair are built at ``d + e_i + e_j`` on the chords (and the
line-of-sight cells forbidden ``e_i + e_j`` earlier), and their ends are mapped from chord length
to arc length along the path, linearly between the chords' ends: the boxes cover every point
where the paths themselves come closer than ``d``. They are built a little wider still, by
``(a_i + a_j) dt^2 / 8`` (:func:`.model.sampling_room`): the verifier joins samples ``dt`` apart by
straight lines, which stray that far from accelerating drones.
"""

from __future__ import annotations

from .config import ConflictsConfig
from .find import find_conflicts, widen_pairs
from .model import CHORD_SAGITTA, FOLLOW, SAMPLE_DT, STRIP_MERGE, ConflictSet, FloatArray
from .sight import default_sight_step, sight_boxes

__all__ = [
    "CHORD_SAGITTA",
    "ConflictSet",
    "ConflictsConfig",
    "FOLLOW",
    "FloatArray",
    "SAMPLE_DT",
    "STRIP_MERGE",
    "default_sight_step",
    "find_conflicts",
    "sight_boxes",
    "widen_pairs",
]
