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


def overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Do two convex polygons (corners counter-clockwise) overlap? Separating-axis test;
    touching edges count as overlap."""
    for polygon in (a, b):
        edges = np.roll(polygon, -1, axis=0) - polygon
        for edge in edges:
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def _point_segment(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    segment = end - start
    t = np.clip(np.dot(point - start, segment) / max(np.dot(segment, segment), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(point - (start + t * segment)))


def clearance(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two convex polygons [m]; 0 when they overlap."""
    if overlap(a, b):
        return 0.0
    best = math.inf
    for p, q in ((a, b), (b, a)):
        for point in p:
            for i in range(len(q)):
                best = min(best, _point_segment(point, q[i], q[(i + 1) % len(q)]))
    return best
