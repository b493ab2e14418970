"""Geometry: obstacles, signed distances and exact segment distances (:mod:`.shapes`, with its
compiled line search in :mod:`.segment_kernel`), the same to a set of obstacles
(:mod:`.clearance`), and exact shortest paths in the plane among disks (:mod:`.tangent`)."""

from __future__ import annotations

from .clearance import segment_clearance, signed_distance
from .shapes import (
    Box,
    Cylinder,
    Obstacle,
    Sphere,
    convex_argmin_on_segments,
    convex_min_on_segments,
    point_segment_distance,
    segment_argmin,
    segment_interval_within,
    segment_segment_closest,
)

__all__ = [
    "Box",
    "Cylinder",
    "Obstacle",
    "Sphere",
    "convex_argmin_on_segments",
    "convex_min_on_segments",
    "point_segment_distance",
    "segment_argmin",
    "segment_clearance",
    "segment_interval_within",
    "segment_segment_closest",
    "signed_distance",
]
