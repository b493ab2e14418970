"""Geometry: obstacles, signed distances and exact segment distances (:mod:`.shapes`, with its
compiled line search in :mod:`.segment_kernel`), and exact shortest paths in the plane among
disks (:mod:`.tangent`)."""

from __future__ import annotations

from .shapes import (
    Box,
    Cylinder,
    Obstacle,
    Sphere,
    convex_argmin_on_segments,
    convex_min_on_segments,
    point_segment_distance,
    segment_argmin,
    segment_clearance,
    segment_interval_within,
    segment_segment_closest,
    signed_distance,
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
