"""Exact geometry of oriented rectangles: overlap (separating axes) and clearance."""

from __future__ import annotations

import math

import numpy as np


def corners(x: float, y: float, heading: float, length: float, width: float) -> np.ndarray:
    """The four corners (4, 2) of a rectangle centred at (x, y), counter-clockwise."""
    c, s = math.cos(heading), math.sin(heading)
    half_l, half_w = length / 2, width / 2
    local = np.array([[half_l, half_w], [-half_l, half_w], [-half_l, -half_w], [half_l, -half_w]])
    return np.array([x, y]) + local @ np.array([[c, s], [-s, c]])


def _axes(polygon: np.ndarray) -> np.ndarray:
    """Edge normals (n, 2) of a polygon: the candidate separating axes."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    return np.stack([-edges[:, 1], edges[:, 0]], axis=1)


def overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Do two convex polygons (corners counter-clockwise) overlap? Separating-axis test;
    touching edges count as overlap."""
    axes = np.concatenate([_axes(a), _axes(b)])
    pa, pb = a @ axes.T, b @ axes.T  # (corners, axes)
    separated = (pa.max(axis=0) < pb.min(axis=0)) | (pb.max(axis=0) < pa.min(axis=0))
    return not separated.any()


def _points_to_boundary(points: np.ndarray, polygon: np.ndarray) -> float:
    """Smallest distance from any of ``points`` (m, 2) to the edges of ``polygon`` [m]."""
    start = polygon
    segment = np.roll(polygon, -1, axis=0) - polygon  # (n, 2)
    relative = points[:, None, :] - start[None, :, :]  # (m, n, 2)
    length_sq = np.maximum((segment**2).sum(axis=1), 1e-12)
    t = np.clip((relative * segment).sum(axis=2) / length_sq, 0.0, 1.0)
    offset = relative - t[..., None] * segment
    return float(np.sqrt((offset**2).sum(axis=2).min()))


def clearance(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two convex polygons [m]; 0 when they overlap.

    For disjoint convex polygons the closest pair always involves a corner of one of
    them, so corner-to-edge distances both ways are exact."""
    if overlap(a, b):
        return 0.0
    return min(_points_to_boundary(a, b), _points_to_boundary(b, a))


#: Consecutive polyline points closer than this are one point [m].
SAME_POINT = 1e-6


def distinct_points(points) -> np.ndarray:
    """A polyline (M, 2) with each point that repeats the one kept before it dropped: a
    zero-length leg has no direction, so a body moved along it would stand still."""
    points = np.asarray(points, float).reshape(-1, 2)
    kept = [0] if len(points) else []
    for i in range(1, len(points)):
        if math.hypot(*(points[i] - points[kept[-1]])) > SAME_POINT:
            kept.append(i)
    return points[kept]
