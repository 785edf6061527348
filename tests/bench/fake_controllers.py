"""User-supplied controllers, as a researcher would write them (``module:attribute``)."""

import time

import numpy as np

from react_mpc.sim import Action


class Coasting:
    """Keeps whatever speed it has: the simplest possible controller."""

    name = "coasting"

    def reset(self):
        pass

    def act(self, t, ego, participants, road, desired_speed, braking):
        return Action(np.zeros(2), note="coasting")


class Raising(Coasting):
    """Fails one second into every run."""

    def act(self, t, ego, participants, road, desired_speed, braking):
        if t > 1.0:
            raise RuntimeError("injected failure")
        return super().act(t, ego, participants, road, desired_speed, braking)


class Hanging(Coasting):
    """Never returns from its first step."""

    def act(self, t, ego, participants, road, desired_speed, braking):
        time.sleep(3600)
