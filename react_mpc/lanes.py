"""The lane frame: a road's reference path, and world points in its (s, d) coordinates.

A :class:`ReferencePath` is a G0-continuous chain of straight and circular segments — the
centre line a road's lanes are offset from. It extends beyond both ends along its end
tangents, so every world point has a frame position. Its frame has s, the arc length
along the path, and d, the signed offset to its left (a lane at offset d of a curve of
curvature κ is the parallel curve of curvature κ / (1 − κ·d)).

Every module that needs a lateral coordinate asks this one: the grid of the risk map
(exact projection, vectorised: :meth:`ReferencePath.to_frame`), and the optimal-control
problem, which takes the path's tangent frame at each stage's planned position
(:meth:`ReferencePath.tangent_frames`) and the lateral coordinate in it
(:func:`frame_lateral`, numpy or CasADi). On a straight segment the tangent frame is
exact everywhere; on an arc of radius R its error for a point δ along the frame's axis
is ≈ δ²/(2R) — for the few metres a plan's stage moves between two steps, millimetres.

A straight path is one segment of length zero through its origin: its frame is the plane's
rotation, computed with the same formula the straight roads used before curves existed,
so straight-road results are bit for bit what they were (``tests/test_lanes.py``).
"""

from __future__ import annotations

import bisect
import math
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from . import _validate as check

#: |x|, |y| above this are refused [m], a path's as every position of the scene's
#: (``scene.py`` takes it from here): 10⁵ km holds any map projection (UTM northings are
#: below 10⁷ m) and keeps squared distances and the field's exponentials finite.
MAX_COORDINATE = 1e8
#: Joints further apart than this are refused as a broken path [m].
JOINT_TOLERANCE = 1e-6
#: Points × segments projected in one array operation; above it, in chunks of _CHUNK points
#: against the segments near them (:meth:`ReferencePath.to_frame`).
_DIRECT, _CHUNK = 20_000, 256
#: Up to this many segments the projection goes a segment at a time (ReferencePath._nearest_looped).
_LOOPED = 16
#: A path of more segments than this is refused (a lanelet of 10⁴ vertices is a map, not a lane).
MAX_SEGMENTS = 10_000


@dataclass(frozen=True)
class Segment:
    """A straight (``curvature`` 0) or circular piece of a path, from its start pose."""

    x: float
    y: float
    heading: float  # at the start [rad]
    length: float  # [m]
    curvature: float = 0.0  # [1/m], positive turning left

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            object.__setattr__(self, name, check.bounded(f"Segment.{name}", getattr(self, name), MAX_COORDINATE))
        object.__setattr__(self, "heading", check.finite("Segment.heading", self.heading))
        object.__setattr__(self, "length", check.in_range("Segment.length", self.length, 0.0, MAX_COORDINATE))
        object.__setattr__(self, "curvature", check.bounded("Segment.curvature", self.curvature, 10.0))

    def end(self) -> tuple[float, float, float]:
        """(x, y, heading) at the segment's end."""
        x, y, h = _pose_on(self.x, self.y, self.heading, self.curvature, self.length)
        return float(x), float(y), float(h)


def _pose_on(x0, y0, h0, kappa, u):
    """(x, y, heading) at arc length u along a segment (arrays broadcast)."""
    h = h0 + kappa * u
    small = np.abs(kappa) < 1e-12
    safe = np.where(small, 1.0, kappa)
    x = np.where(small, x0 + u * np.cos(h0), x0 + (np.sin(h) - np.sin(h0)) / safe)
    y = np.where(small, y0 + u * np.sin(h0), y0 - (np.cos(h) - np.cos(h0)) / safe)
    return x, y, h


@dataclass(frozen=True)
class ReferencePath:
    """A road's centre line: contiguous segments (see the module docstring)."""

    segments: tuple[Segment, ...]
    #: The window [m] its curvature is felt over (:meth:`mean_curvature`): 0 for exact
    #: lines and arcs, :data:`CURVE_WINDOW` for a line fitted through sampled points.
    smoothing: float = 0.0
    _arrays: dict = field(init=False, repr=False, compare=False, hash=False)
    _scalar: tuple = field(init=False, repr=False, compare=False, hash=False)
    _starts: list = field(init=False, repr=False, compare=False, hash=False)
    _end: tuple = field(init=False, repr=False, compare=False, hash=False)  # (x, y, heading) at the end

    def __post_init__(self) -> None:
        if not isinstance(self.segments, (tuple, list)) or not self.segments:
            raise ValueError(f"ReferencePath.segments must be a non-empty sequence of Segment, got {self.segments!r}")
        segments = tuple(self.segments)
        if len(segments) > MAX_SEGMENTS:
            raise ValueError(f"ReferencePath.segments must hold at most {MAX_SEGMENTS}, got {len(segments)}")
        for i, seg in enumerate(segments):
            if not isinstance(seg, Segment):
                raise ValueError(f"ReferencePath.segments[{i}] must be a Segment, got {seg!r}")
        for i, (a, b) in enumerate(zip(segments, segments[1:])):
            x, y, _ = a.end()
            gap = math.hypot(b.x - x, b.y - y)
            if gap > JOINT_TOLERANCE + 1e-12 * max(abs(x), abs(y)):  # metres, plus float64's share far out
                raise ValueError(f"ReferencePath.segments[{i + 1}] must start where segment {i} ends, "
                                 f"gap {gap!r} m")
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "smoothing", check.in_range("ReferencePath.smoothing", self.smoothing, 0.0, 1e3))
        columns = np.array([(s.x, s.y, s.heading, s.length, s.curvature) for s in segments], float)
        starts = np.concatenate([[0.0], np.cumsum(columns[:, 3])[:-1]])
        arrays = dict(x=columns[:, 0], y=columns[:, 1], heading=columns[:, 2], length=columns[:, 3],
                      curvature=columns[:, 4], start=starts)
        for value in arrays.values():
            value.flags.writeable = False
        object.__setattr__(self, "_arrays", arrays)
        # One point at a time (the supervisor's and the prediction's queries, dozens per
        # step) numpy's per-call cost dominates: those go through plain floats and math.
        scalar = []
        for seg, start in zip(segments, starts):
            c, s = math.cos(seg.heading), math.sin(seg.heading)
            arc = abs(seg.curvature) >= 1e-12
            radius = 1.0 / seg.curvature if arc else 0.0
            cx, cy = seg.x - s * radius, seg.y + c * radius
            scalar.append((seg.x, seg.y, seg.heading, seg.length, seg.curvature, float(start), c, s, arc, radius,
                           cx, cy, math.atan2(seg.y - cy, seg.x - cx) if arc else 0.0))
        object.__setattr__(self, "_scalar", tuple(scalar))
        object.__setattr__(self, "_end", segments[-1].end())
        object.__setattr__(self, "_starts", [float(v) for v in starts])

    def __reduce__(self):
        # Pickled and copied as its segments and smoothing: the tables above are rebuilt
        # read-only (numpy would give the arrays back writeable).
        return type(self), (self.segments, self.smoothing)

    # --- construction -------------------------------------------------------------------
    @classmethod
    def straight(cls, origin: tuple[float, float] = (0.0, 0.0), heading: float = 0.0) -> "ReferencePath":
        """The straight line through ``origin`` along ``heading``, s = 0 at the origin."""
        return cls((Segment(origin[0], origin[1], heading, 0.0),))

    @classmethod
    def from_pieces(cls, start: tuple[float, float], heading: float,
                    pieces: Sequence[tuple[float, float]]) -> "ReferencePath":
        """A path from its start pose and ``(length, curvature)`` pieces, each continuing the last."""
        if not pieces:
            raise ValueError("ReferencePath.from_pieces pieces must hold at least one (length, curvature)")
        segments, (x, y, h) = [], (start[0], start[1], heading)
        for i, piece in enumerate(pieces):
            if len(piece) != 2:
                raise ValueError(f"ReferencePath.from_pieces pieces[{i}] must be (length, curvature), got {piece!r}")
            seg = Segment(x, y, h, piece[0], piece[1])
            segments.append(seg)
            x, y, h = seg.end()
        return cls(tuple(segments))

    @classmethod
    def through(cls, points, tolerance: float = 0.02) -> "ReferencePath":
        """A smooth path through ``points`` (M, 2) — a sampled centre line: a lanelet's, a SUMO
        lane's shape — made of circular arcs, so it keeps the line's curvature, not the
        kinks of a polyline. Each arc leaves a point along the tangent of the circle through
        it and its neighbours (along the longer chord where one is over three times the
        other: a straight meeting a curve) and ends on a later point; points closer than
        ``tolerance`` to the previous one are dropped; an arc spans as many points as it
        passes within ``tolerance`` [m] of, ending within 0.01 rad of the next point's
        tangent, so a line sampled every metre is a few segments, not hundreds (the risk
        map projects its grid on every segment near Ω), and centimetre noise in map data
        is smoothed over instead of becoming curvature. A line that turns back on itself — by
        more than :data:`MAX_TURN` between the chords into and out of one point — is refused
        (no centre line of a road folds back; the arcs through such a point make a loop); a
        closed line (a ring) is taken, its arcs ending where they would meet their start."""
        pts = np.asarray(points, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"ReferencePath.through points must be (M >= 2, 2), got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("ReferencePath.through points must be finite")
        far = np.flatnonzero(np.abs(pts).max(axis=1) > MAX_COORDINATE)
        if far.size:  # else an internal Segment's length or position is blamed
            raise ValueError(f"ReferencePath.through points[{far[0]}] = {tuple(float(v) for v in pts[far[0]])} "
                             f"lies beyond |x|, |y| <= {MAX_COORDINATE:g} m")
        tolerance = check.in_range("ReferencePath.through tolerance", tolerance, 0.0, 1.0)
        # Points closer than the tolerance to the last one kept carry no direction, only noise
        # (a duplicate 10 µm off a vertex made a 0.46 rad kink); the last point is kept.
        kept = [0]
        for i in range(1, len(pts)):
            if math.hypot(*(pts[i] - pts[kept[-1]])) > max(tolerance, 1e-6):
                kept.append(i)
        if len(kept) == 1 and math.hypot(*(pts[-1] - pts[0])) > 1e-6:
            kept.append(len(pts) - 1)
        elif kept[-1] != len(pts) - 1 and len(kept) > 1:
            kept[-1] = len(pts) - 1
        pts = pts[kept]
        if len(pts) < 2:
            raise ValueError("ReferencePath.through points must hold two distinct points")
        chords = np.diff(pts, axis=0)
        if len(pts) == 2:
            tangents = np.arctan2(chords[:, 1], chords[:, 0])
            return cls((Segment(pts[0, 0], pts[0, 1], tangents[0], float(np.hypot(*chords[0]))),), CURVE_WINDOW)
        # The tangent at a point, of the circle through it and its neighbours: a chord of arc
        # length a leaves at θ + κa/2, so θ_i = φ_prev + (φ_next − φ_prev)·a_prev/(a_prev + a_next)
        # — the chords' mean only where the points are evenly spaced. The end points: the
        # mirror of their neighbour's tangent about their chord (θ_0 = 2φ_0 − θ_1).
        direction = np.arctan2(chords[:, 1], chords[:, 0])
        lengths = np.hypot(chords[:, 0], chords[:, 1])
        turn = np.remainder(direction[1:] - direction[:-1] + math.pi, 2 * math.pi) - math.pi
        folds = np.flatnonzero(np.abs(turn) > MAX_TURN)
        if folds.size:
            k = int(folds[0]) + 1  # the point the line turns back at, among those kept
            before, at, after = (tuple(float(v) for v in pts[m]) for m in (k - 1, k, k + 1))
            raise ValueError(f"ReferencePath.through points[{kept[k]}] = {at}: the line turns back on itself there "
                             f"(from {before} to {at} and back towards {after}, a turn of "
                             f"{math.degrees(abs(turn[k - 1])):.0f}°, more than {math.degrees(MAX_TURN):.0f}°)")
        inner = direction[:-1] + turn * lengths[:-1] / (lengths[:-1] + lengths[1:])
        # Where a chord is much longer than its neighbour, it is a straight (maps sample
        # curves densely and straights sparsely): the joint's tangent is that chord's, not
        # the circle's through the three points, which bowed a 100 m straight by 1.2 m.
        longer_before = lengths[:-1] > _STRAIGHT_RATIO * lengths[1:]
        longer_after = lengths[1:] > _STRAIGHT_RATIO * lengths[:-1]
        inner = np.where(longer_before, direction[:-1], np.where(longer_after, direction[1:], inner))
        first = 2 * direction[0] - inner[0]
        headings = np.concatenate([[first], inner])  # at points 0..M−2
        last = len(pts) - 1
        segments, i = [], 0
        while i < last:
            j, arc = i + 1, _arc_to(pts[i], headings[i], pts[i + 1])
            while j < last and j - i < _MAX_RUN:
                candidate = _arc_to(pts[i], headings[i], pts[j + 1])
                if candidate is None:  # a ring closing on the arc's start: the arc ends before it
                    break
                kappa, length = candidate
                if j + 1 < last and abs(math.remainder(headings[i] + kappa * length - headings[j + 1], 2 * math.pi)) \
                        > _HEADING_TOLERANCE:
                    break
                if _off_arc(pts[i + 1:j + 1], pts[i], headings[i], kappa) > tolerance:
                    break
                j, arc = j + 1, candidate
            segments.append(Segment(pts[i, 0], pts[i, 1], float(headings[i]), arc[1], arc[0]))
            i = j
        return cls(tuple(segments), CURVE_WINDOW)  # a sampled line's short arcs are noisy

    # --- queries ------------------------------------------------------------------------
    @property
    def length(self) -> float:
        """Arc length of the segments [m] (the path extends beyond it both ways)."""
        return float(self._arrays["start"][-1] + self._arrays["length"][-1])

    @property
    def is_straight(self) -> bool:
        return len(self.segments) == 1 and self.segments[0].curvature == 0.0

    def to_frame(self, x, y):
        """(s, d) of world points (arrays broadcast): arc length along the path and offset
        to its left, from the nearest point of the path (or of its end extensions)."""
        a = self._arrays
        if len(self.segments) == 1 and a["curvature"][0] == 0.0:
            return _line_frame(a["x"][0], a["y"][0], a["heading"][0], x, y)
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return self._point(float(x), float(y))
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        shape = x.shape
        x, y = x.ravel(), y.ravel()
        if x.size * len(self.segments) <= _DIRECT:
            s, d = self._nearest(x, y, a)
            return s.reshape(shape), d.reshape(shape)
        # Many points against many segments (the risk map's grid on a sampled lane): in
        # chunks of nearby points, each against the segments that can hold its nearest
        # point — those within (the nearest to the chunk's centre) + 2 × the chunk's radius.
        s, d = np.empty(x.size), np.empty(x.size)
        for lo in range(0, x.size, _CHUNK):
            cx, cy = x[lo:lo + _CHUNK], y[lo:lo + _CHUNK]
            mx, my = 0.5 * (cx.min() + cx.max()), 0.5 * (cy.min() + cy.max())
            radius = 0.5 * math.hypot(cx.max() - cx.min(), cy.max() - cy.min())
            gap = self._distances(np.array([mx]), np.array([my]), a)[0]
            keep = gap <= gap.min() + 2.0 * radius + 1e-9
            s[lo:lo + _CHUNK], d[lo:lo + _CHUNK] = self._nearest(cx, cy, {k: v[keep] for k, v in a.items()})
        return s.reshape(shape), d.reshape(shape)

    def _point(self, x: float, y: float) -> tuple[float, float]:
        """(s, d) of one point: :meth:`to_frame` in plain floats (the same projections)."""
        best, best_s, best_d = math.inf, 0.0, 0.0
        for x0, y0, h0, length, kappa, start, c, s, arc, radius, cx, cy, angle0 in self._scalar:
            dx, dy = x - x0, y - y0
            if arc:
                middle = kappa * length / 2
                turned = middle + math.remainder(math.atan2(y - cy, x - cx) - angle0 - middle, 2 * math.pi)
                u = min(max(turned / kappa, 0.0), length)
                h = h0 + kappa * u
                ex, ey = x0 + (math.sin(h) - s) / kappa, y0 - (math.cos(h) - c) / kappa
                ch, sh = math.cos(h), math.sin(h)
            else:
                u = min(max(c * dx + s * dy, 0.0), length)
                ex, ey, ch, sh = x0 + u * c, y0 + u * s, c, s
            distance = math.hypot(x - ex, y - ey)
            if distance < best:
                best, best_s, best_d = distance, start + u, -sh * (x - ex) + ch * (y - ey)
        first, (fx, fy, fh) = self._scalar[0], self._end
        for (x0, y0, c, s), low, offset in (((first[0], first[1], first[6], first[7]), False, 0.0),
                                            ((fx, fy, math.cos(fh), math.sin(fh)), True, self.length)):
            along, across = c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0)
            ray = max(along, 0.0) if low else min(along, 0.0)
            distance = math.hypot(along - ray, across)
            if distance < best:
                best, best_s, best_d = distance, offset + ray, across
        return best_s, best_d

    def _pose_scalar(self, s: float) -> tuple[float, float, float, int, float]:
        """(x, y, heading, segment index, beyond) at one path position s (beyond: along an end's ray)."""
        index = min(max(bisect.bisect_right(self._starts, s) - 1, 0), len(self.segments) - 1)
        x0, y0, h0, length, kappa, start, c, sn, arc, *_ = self._scalar[index]
        u = s - start
        inside = min(max(u, 0.0), length)
        if arc:
            h = h0 + kappa * inside
            x, y = x0 + (math.sin(h) - sn) / kappa, y0 - (math.cos(h) - c) / kappa
        else:
            h, x, y = h0, x0 + inside * c, y0 + inside * sn
        beyond = u - inside
        return x + beyond * math.cos(h), y + beyond * math.sin(h), h, index, beyond

    def _candidates(self, x, y, a):
        """(s, d, distance) of flat points (P,) against the segments in ``a`` (P, S') and
        the two end rays (P, 2), the last two columns."""
        px, py = x[:, None], y[:, None]
        u = _segment_along(a, px, py)
        u = np.clip(u, 0.0, a["length"])
        ex, ey, eh = _pose_on(a["x"], a["y"], a["heading"], a["curvature"], u)
        candidates_s = a["start"] + u
        candidates_d = -np.sin(eh) * (px - ex) + np.cos(eh) * (py - ey)
        distance = np.hypot(px - ex, py - ey)
        # The two end extensions: the tangent rays before the start and after the end.
        first = self.segments[0]
        (sx, sy, sh), (fx, fy, fh) = (first.x, first.y, first.heading), self._end
        before_u, before_d = _line_frame(sx, sy, sh, x, y)
        after_u, after_d = _line_frame(fx, fy, fh, x, y)
        ray_u = np.stack([np.minimum(before_u, 0.0), np.maximum(after_u, 0.0)], axis=-1)
        rays_s = ray_u + np.array([0.0, self.length])
        rays_d = np.stack([before_d, after_d], axis=-1)
        rays_distance = np.hypot(np.stack([before_u, after_u], axis=-1) - ray_u, rays_d)
        return (np.concatenate([candidates_s, rays_s], axis=-1), np.concatenate([candidates_d, rays_d], axis=-1),
                np.concatenate([distance, rays_distance], axis=-1))

    def _distances(self, x, y, a):
        """Distances (P, S + 2) of flat points to every segment in ``a`` and the two rays."""
        return self._candidates(x, y, a)[2][:, :-2]

    def _nearest(self, x, y, a):
        if len(a["length"]) <= _LOOPED:
            return self._nearest_looped(x, y, a)
        all_s, all_d, distance = self._candidates(x, y, a)
        best = np.argmin(distance, axis=-1)[:, None]
        return np.take_along_axis(all_s, best, -1)[:, 0], np.take_along_axis(all_d, best, -1)[:, 0]

    def _nearest_looped(self, x, y, a):
        """:meth:`_nearest` a segment at a time: each segment's own projection (line or arc,
        not both) over all the points, the nearer kept — for the few segments of a road
        near Ω, cheaper than the (points × segments) arrays with both branches."""
        best, best_s, best_d = np.full(x.shape, np.inf), np.zeros(x.shape), np.zeros(x.shape)
        for x0, y0, h0, length, kappa, start in zip(a["x"], a["y"], a["heading"], a["length"], a["curvature"],
                                                    a["start"]):
            c, s = math.cos(h0), math.sin(h0)
            if abs(kappa) >= 1e-12:
                radius = 1.0 / kappa
                cx, cy = x0 - s * radius, y0 + c * radius
                middle = kappa * length / 2
                angle = np.arctan2(y - cy, x - cx) - math.atan2(y0 - cy, x0 - cx) - middle
                u = np.clip((middle + np.remainder(angle + math.pi, 2 * math.pi) - math.pi) / kappa, 0.0, length)
                h = h0 + kappa * u
                ch, sh = np.cos(h), np.sin(h)
                ex, ey = x0 + (sh - s) / kappa, y0 - (ch - c) / kappa
            else:
                u = np.clip(c * (x - x0) + s * (y - y0), 0.0, length)
                ch, sh, ex, ey = c, s, x0 + u * c, y0 + u * s
            distance = np.hypot(x - ex, y - ey)
            nearer = distance < best
            best = np.where(nearer, distance, best)
            best_s = np.where(nearer, start + u, best_s)
            best_d = np.where(nearer, -sh * (x - ex) + ch * (y - ey), best_d)
        first = self.segments[0]
        for (x0, y0, h0), after, offset in (((first.x, first.y, first.heading), False, 0.0),
                                            (self._end, True, self.length)):  # the rays before and after
            along, across = _line_frame(x0, y0, h0, x, y)
            ray = np.maximum(along, 0.0) if after else np.minimum(along, 0.0)
            distance = np.hypot(along - ray, across)
            nearer = distance < best
            best = np.where(nearer, distance, best)
            best_s = np.where(nearer, offset + ray, best_s)
            best_d = np.where(nearer, across, best_d)
        return best_s, best_d

    def _locate(self, s):
        """(segment index, arc length within it — beyond it at the ends) of path positions s."""
        a = self._arrays
        s = np.asarray(s, float)
        index = np.clip(np.searchsorted(a["start"], s, side="right") - 1, 0, len(self.segments) - 1)
        return index, s - a["start"][index]

    def _pose(self, s):
        a = self._arrays
        index, u = self._locate(s)
        length = a["length"][index]
        inside = np.clip(u, 0.0, length)
        x, y, h = _pose_on(a["x"][index], a["y"][index], a["heading"][index], a["curvature"][index], inside)
        beyond = u - inside
        return x + beyond * np.cos(h), y + beyond * np.sin(h), h, index, beyond

    def from_frame(self, s, d):
        """(x, y) world points of frame positions (s, d) (arrays broadcast): the inverse of :meth:`to_frame`."""
        a = self._arrays
        if len(self.segments) == 1 and a["curvature"][0] == 0.0:
            c, sn = math.cos(a["heading"][0]), math.sin(a["heading"][0])
            s, d = np.asarray(s), np.asarray(d)
            return a["x"][0] + c * s - sn * d, a["y"][0] + sn * s + c * d
        s, d = np.broadcast_arrays(np.asarray(s, float), np.asarray(d, float))
        x, y, h, _, _ = self._pose(s)
        return x - d * np.sin(h), y + d * np.cos(h)

    def heading_along(self, s):
        """The path's heading at arc lengths s [rad] (its end headings beyond its ends)."""
        if self.is_straight:
            return np.full(np.shape(s), self.segments[0].heading) if np.ndim(s) else self.segments[0].heading
        if not np.ndim(s):
            return self._pose_scalar(float(s))[2]
        return self._pose(s)[2]

    def curvature_along(self, s):
        """The path's curvature at arc lengths s [1/m] (zero beyond its ends)."""
        if not np.ndim(s):
            _, _, _, index, beyond = self._pose_scalar(float(s))
            return self.segments[index].curvature if beyond == 0.0 else 0.0
        index, u = self._locate(s)
        a = self._arrays
        inside = (u >= 0.0) & (u <= a["length"][index])
        kappa = np.where(inside, a["curvature"][index], 0.0)
        return kappa if np.ndim(s) else float(kappa)

    def mean_curvature(self, s, window: float | None = None):
        """The path's turn over ``window`` metres centred on s, per metre [1/m] (default: its
        own :attr:`smoothing`; 0 is the segment's curvature, :meth:`curvature_along`): its
        curvature as a vehicle feels it, free of the noise of short arcs through map points
        (a line sampled every metre with 5 mm noise has arcs of |κ| up to 0.02 — a "curve"
        of 50 m radius — but turns by 0.0005 rad over 10 m), and exact on exact arcs (a
        window rounds an arc's ends off: a lane-keeping law steering for a 15 m-radius
        turn's 10 m mean left its lane by 0.8 m where it left it by 0.3 m with the arc's
        own curvature)."""
        window = self.smoothing if window is None else window
        if window <= 0.0:
            return self.curvature_along(s)
        s = np.asarray(s, float)
        turn = self.heading_along(s + window / 2) - self.heading_along(s - window / 2)
        kappa = np.remainder(np.asarray(turn) + math.pi, 2 * math.pi) - math.pi
        return kappa / window if np.ndim(s) else float(kappa) / window

    def tangent_frames(self, s) -> np.ndarray:
        """(..., 3) frames (x0, y0, heading) tangent to the path at positions s, in which the
        lateral coordinate of :func:`frame_lateral` is the path's d to first order (exactly
        on straight segments, whose frame is their start pose for every s on them)."""
        a = self._arrays
        s = np.asarray(s, float)
        index, u = self._locate(s)
        inside = np.clip(u, 0.0, a["length"][index])  # an end's ray: the end's pose is exact for it
        x, y, h = _pose_on(a["x"][index], a["y"][index], a["heading"][index], a["curvature"][index], inside)
        straight = a["curvature"][index] == 0.0  # a line's start pose is exact all along it
        x = np.where(straight, a["x"][index], x)
        y = np.where(straight, a["y"][index], y)
        h = np.where(straight, a["heading"][index], h)
        return np.stack([x, y, h], axis=-1)

    def max_curvature(self) -> float:
        """The largest |κ| of the path's segments [1/m]."""
        return float(np.max(np.abs(self._arrays["curvature"])))

    def heading_at(self, s):
        """Deprecated (it read like :meth:`react_mpc.scene.Road.heading_at`, which takes world
        points): :meth:`heading_along`."""
        warnings.warn("ReferencePath.heading_at(s) is deprecated: use heading_along(s)", DeprecationWarning,
                      stacklevel=2)
        return self.heading_along(s)

    def curvature_at(self, s):
        """Deprecated: :meth:`curvature_along`."""
        warnings.warn("ReferencePath.curvature_at(s) is deprecated: use curvature_along(s)", DeprecationWarning,
                      stacklevel=2)
        return self.curvature_along(s)

    def __repr__(self) -> str:
        if self.is_straight:
            seg = self.segments[0]
            return f"ReferencePath.straight(({seg.x:g}, {seg.y:g}), heading {math.degrees(seg.heading):.0f}°)"
        arcs = int(np.count_nonzero(self._arrays["curvature"]))
        return (f"ReferencePath({len(self.segments)} segments ({arcs} arcs), {self.length:.1f} m, "
                f"max curvature {self.max_curvature():.3g} 1/m)")


#: ReferencePath.through refuses a line turning by more than this between two chords [rad].
MAX_TURN = math.radians(150.0)
#: ReferencePath.through: an arc spans at most this many points, ending within this of the next point's tangent [rad].
_MAX_RUN, _HEADING_TOLERANCE = 400, 0.01
#: ... and a chord this many times longer than its neighbour is taken as a straight.
_STRAIGHT_RATIO = 3.0


def _arc_to(start, heading: float, end) -> tuple[float, float] | None:
    """(curvature, length) of the arc leaving ``start`` along ``heading`` that ends at
    ``end``; None where there is none (``end`` at the start, or straight behind it)."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    chord = math.hypot(dx, dy)
    alpha = math.remainder(math.atan2(dy, dx) - heading, 2 * math.pi)  # half the arc's turn
    if chord < 1e-9 or abs(math.sin(alpha)) < 1e-12 < abs(alpha):
        return None
    if abs(alpha) < 1e-9:
        return 0.0, chord
    return 2 * math.sin(alpha) / chord, chord * alpha / math.sin(alpha)


def _off_arc(points, start, heading: float, kappa: float) -> float:
    """Largest distance of ``points`` (K, 2) from the circle (or line) of an arc."""
    n = np.array([-math.sin(heading), math.cos(heading)])
    if abs(kappa) < 1e-12:
        return float(np.max(np.abs((points - start) @ n)))
    centre = np.asarray(start) + n / kappa
    return float(np.max(np.abs(np.hypot(*(points - centre).T) - 1.0 / abs(kappa))))


def _line_frame(x0, y0, heading, x, y):
    """(s, d) in the frame of a straight line (the formula of every straight road)."""
    c, s = math.cos(heading), math.sin(heading)
    dx, dy = np.asarray(x) - x0, np.asarray(y) - y0
    return c * dx + s * dy, -s * dx + c * dy


def _segment_along(a, px, py):
    """Unclipped arc length u of points against every segment: lines by projection, arcs by
    the angle about their centre (measured from the arc's middle, so points on either side
    of an arc up to half a turn away get the nearer end)."""
    x0, y0, h0, kappa, length = a["x"], a["y"], a["heading"], a["curvature"], a["length"]
    c, s = np.cos(h0), np.sin(h0)
    u_line = c * (px - x0) + s * (py - y0)
    arc = np.abs(kappa) >= 1e-12
    if not arc.any():
        return u_line
    safe = np.where(arc, kappa, 1.0)
    radius = 1.0 / safe
    cx, cy = x0 - s * radius, y0 + c * radius  # the centre, to the left for κ > 0
    rx, ry = px - cx, py - cy
    start = np.arctan2(y0 - cy, x0 - cx)
    angle = np.arctan2(ry, rx)
    middle = safe * length / 2
    turned = middle + np.remainder(angle - start - middle + math.pi, 2 * math.pi) - math.pi
    return np.where(arc, turned / safe, u_line)


#: The road's curvature as every driver and model sees it: the path's turn over this many
#: metres [m] (:meth:`react_mpc.scene.Road.mean_curvature`; map data's short arcs are
#: noisy) — the curve speed, the OCP's feed-forward steering, the recovery limit, the
#: lane-keeping law of the fallback and of the simulated drivers, the lane-following
#: prediction and REACT's preview. Only the simulated world moves participants along the
#: exact geometry (:meth:`~react_mpc.scene.Road.curvature_along`): design choice 54.
CURVE_WINDOW = 10.0


def lane_length_ratio(curvature, offset):
    """ds_lane / ds: a lane at offset d beside a curve of curvature κ is (1 − κd) as long as
    the reference path (floored at 0.1 for points far inside a curve, off any road) — the
    factor that turns a speed along the lane into one along s."""
    return np.maximum(1.0 - np.asarray(curvature) * offset, 0.1) if np.ndim(curvature) or np.ndim(offset) \
        else max(1.0 - curvature * offset, 0.1)


def lane_curvature(curvature, offset):
    """The curvature of the lane at offset d beside a path of curvature κ: κ / (1 − κd), the
    parallel curve's (1 − κd ≥ 0.05 on every road: ``Road`` refuses lanes folding inside a curve)."""
    return np.asarray(curvature) / np.maximum(1.0 - np.asarray(curvature) * offset, 0.05) \
        if np.ndim(curvature) or np.ndim(offset) else curvature / max(1.0 - curvature * offset, 0.05)


def half_extent(width, length, relative_heading):
    """Half the extent across the road [m] of a width × length body at ``relative_heading``
    [rad] to the road's direction (numpy arrays or floats): what it covers of a lane."""
    if np.ndim(relative_heading) or np.ndim(width) or np.ndim(length):
        return 0.5 * (width * np.abs(np.cos(relative_heading)) + length * np.abs(np.sin(relative_heading)))
    return 0.5 * (width * abs(math.cos(relative_heading)) + length * abs(math.sin(relative_heading)))


def frame_lateral(frame, px, py):
    """The lateral coordinate (left +) of a point in a tangent frame (x0, y0, heading): numpy
    or CasADi, the one formula the OCP's lane tracking, road rows and road field, the
    risk force and the fallback's lane keeping use."""
    x0, y0, heading = frame[0], frame[1], frame[2]
    if isinstance(heading, (float, int, np.floating)):
        c, s = math.cos(heading), math.sin(heading)
    elif isinstance(heading, np.ndarray):
        c, s = np.cos(heading), np.sin(heading)
    else:
        import casadi as ca  # symbols of the OCP

        c, s = ca.cos(heading), ca.sin(heading)
    return -s * (px - x0) + c * (py - y0)
