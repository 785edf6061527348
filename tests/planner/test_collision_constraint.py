"""The collision constraint is conservative: a disc whose centre keeps out of the ellipse
never overlaps the participant's footprint."""

import math

import numpy as np
import pytest

from react_mpc.ocp.problem import collision_axes, disc_geometry


def _disc_overlaps_rectangle(cx, cy, radius, half_length, half_width) -> bool:
    dx = max(abs(cx) - half_length, 0.0)
    dy = max(abs(cy) - half_width, 0.0)
    return dx * dx + dy * dy < radius * radius - 1e-12


@pytest.mark.parametrize("length, width", [(4.5, 1.8), (12.0, 2.55), (0.6, 0.6), (1.9, 0.7), (16.5, 2.6)])
def test_a_disc_on_the_ellipse_never_reaches_into_the_footprint(length, width):
    _, radius = disc_geometry(4.5, 1.8, 3)  # the sedan's three discs
    a, b = collision_axes(length, width, radius)
    for angle in np.linspace(0.0, 2 * math.pi, 3601):
        cx, cy = a * math.cos(angle), b * math.sin(angle)  # on the boundary: the constraint holds with equality
        assert not _disc_overlaps_rectangle(cx, cy, radius, length / 2, width / 2), (angle, cx, cy)


def test_the_old_growth_by_the_radius_alone_was_not_conservative():
    # The 6 cm overlap with a car that the growth by 1.35 ρ removes.
    _, radius = disc_geometry(4.5, 1.8, 3)
    a, b = math.sqrt(2) / 2 * 4.5 + radius, math.sqrt(2) / 2 * 1.8 + radius
    assert any(_disc_overlaps_rectangle(a * math.cos(t), b * math.sin(t), radius, 2.25, 0.9)
               for t in np.linspace(0.0, math.pi / 2, 901))
