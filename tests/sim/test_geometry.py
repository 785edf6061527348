import math

import numpy as np
import pytest

from react_mpc.sim.geometry import clearance, corners, overlap


def test_touching_boxes_overlap_and_separated_ones_do_not():
    a = corners(0.0, 0.0, 0.0, 4.0, 2.0)
    assert overlap(a, corners(4.0, 0.0, 0.0, 4.0, 2.0))  # edges touch at x = 2
    assert not overlap(a, corners(4.01, 0.0, 0.0, 4.0, 2.0))
    assert clearance(a, corners(5.0, 0.0, 0.0, 4.0, 2.0)) == pytest.approx(1.0)


def test_rotated_boxes_use_their_real_corners_not_circles():
    a = corners(0.0, 0.0, 0.0, 4.0, 2.0)
    diamond = corners(3.0 + math.sqrt(2) / 2 + 0.05, 0.0, math.pi / 4, 1.0, 1.0)  # corner 0.05 m from a's edge
    assert not overlap(a, diamond)
    assert clearance(a, diamond) == pytest.approx(1.05, abs=1e-9)
    assert overlap(a, corners(2.6, 0.0, math.pi / 4, 1.0, 1.0))
    # Discs of the half diagonals would call this a collision: the boxes are 0.2 m apart.
    assert not overlap(a, corners(0.0, 2.2, 0.0, 4.0, 2.0))


def test_corners_are_counter_clockwise_and_sized():
    box = corners(1.0, 2.0, 0.3, 4.0, 2.0)
    edges = np.roll(box, -1, axis=0) - box
    assert np.allclose(np.linalg.norm(edges, axis=1), [4.0, 2.0, 4.0, 2.0])
    area = 0.5 * np.sum(box[:, 0] * np.roll(box[:, 1], -1) - np.roll(box[:, 0], -1) * box[:, 1])
    assert area == pytest.approx(8.0)
