import numpy as np

from react_mpc.risk.riskmap import ego_track
from react_mpc.scene import EgoState
from tests.vehicle.test_lane_keeping import noisy_straight_road


def test_the_preview_moves_the_ego_at_its_speed_on_a_noisy_map_road():
    """REACT's preview carries Ω along the ego's lane with the road's 10 m turn (design
    choice 54): at 20 m/s in the left lane it is 60 m on after 3 s, whatever a short arc's
    noisy curvature under the ego's start (which put it up to 1.2 m off)."""
    road = noisy_straight_road()
    errors = []
    for s0 in np.arange(20.0, 140.0, 1.0):
        x, y = road.from_frame(s0, 3.5)
        ego = EgoState(x=float(x), y=float(y), heading=float(road.heading_along(s0)), speed=20.0)
        tx, ty, _ = ego_track(ego, road, np.array([3.0]))
        errors.append(abs(float(road.to_frame(tx[0], ty[0])[0]) - s0 - 60.0))
    assert max(errors) < 0.3
