"""The closed loops' plant: limited, delayed commands driving the bicycle."""

import numpy as np
import pytest

from react_mpc.vehicle import KinematicBicycle, Plant, limit_controls


def test_a_command_is_limited_and_in_force_at_once_without_a_delay():
    plant = Plant("sedan", 0.1, np.array([0.0, 0.0]))
    applied = plant.command([-100.0, 0.0])
    assert applied.tolist() == limit_controls([-100.0, 0.0], [0.0, 0.0], plant.vehicle, 0.1).tolist()
    state = np.array([0.0, 0.0, 0.0, 10.0])
    assert plant.step(state).tolist() == KinematicBicycle("sedan", 0.1).step(state, applied).tolist()


def test_a_delayed_command_comes_into_force_delay_steps_later():
    plant = Plant("sedan", 0.1, np.array([0.5, 0.0]), delay=2)
    first = plant.command([1.0, 0.0])
    assert first.tolist() == [0.5, 0.0]
    assert plant.command([1.0, 0.0]).tolist() == [0.5, 0.0]
    assert plant.command([1.0, 0.0]).tolist() == pytest.approx([1.0, 0.0])  # the first command, limited from 0.5


def test_a_command_held_longer_than_a_step_reaches_further():
    plant = Plant("sedan", 0.05, np.array([0.0, 0.0]))
    jerk = plant.vehicle.max_jerk
    assert plant.command([-8.0, 0.0], hold=0.1)[0] == pytest.approx(-jerk * 0.1)
