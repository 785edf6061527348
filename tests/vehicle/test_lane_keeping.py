import numpy as np

from react_mpc.lanes import ReferencePath
from react_mpc.params import vehicle_parameters
from react_mpc.scene import Road
from react_mpc.vehicle.bicycle import steer_for_curvature
from react_mpc.vehicle.lane_keeping import curve_feedforward


def noisy_straight_road() -> Road:
    """A straight road as map data gives it: points every metre with 5 mm of noise, whose
    fitted short arcs bend with |κ| up to 0.014 1/m."""
    rng = np.random.default_rng(5)
    x = np.arange(0.0, 200.0, 1.0)
    return Road(lanes=Road.straight(lanes=2).lanes,
                path=ReferencePath.through(np.column_stack([x, rng.normal(0.0, 0.005, x.size)])))


def test_the_fallback_steers_for_the_curvature_the_ocp_steers_for():
    """Design choice 54: the lane-keeping law's feed-forward reads the road's 10 m turn, as
    the OCP's does — not the noise of a map's short arcs (which gave it 2° of steering
    jolts on a straight road)."""
    road, sedan = noisy_straight_road(), vehicle_parameters("sedan")
    assert road.max_curvature() > 0.01  # the arcs themselves do bend
    s = np.arange(20.0, 180.0, 0.5)
    x, y = road.from_frame(s, np.full(s.shape, 3.5))
    feedforward = np.array([curve_feedforward(road, a, b, 3.5, sedan) for a, b in zip(x, y)])
    steady = np.array([steer_for_curvature(float(k) / (1 - 3.5 * float(k)), sedan) for k in road.mean_curvature(s)])
    np.testing.assert_allclose(feedforward, steady, atol=1e-3)  # the OCP's feed-forward, at the same s
    assert np.max(np.abs(feedforward)) < steer_for_curvature(2e-3, sedan)
