"""A seeded slice of random valid scenes: every plan is finite, and every plan reported
"ok" keeps the vehicle's limits and keeps clear of the predicted participants — checked
here independently of the planner's own verification."""

import math

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Planner, Road
from react_mpc.sim.geometry import corners, overlap

KINDS = ("car", "truck", "bus", "motorcycle", "cyclist", "pedestrian", "static_obstacle")


def _scene(rng):
    lanes = int(rng.integers(1, 5))
    road = Road.straight(lanes=lanes)
    width = 3.5 * lanes
    ego = EgoState(x=0.0, y=float(rng.uniform(-1.0, width - 2.5)), heading=float(rng.uniform(-0.15, 0.15)),
                   speed=float(rng.choice([0.0, rng.uniform(0, 35)])), acceleration=float(rng.uniform(-8, 3)),
                   steering=float(rng.uniform(-0.2, 0.2)))
    others = []
    for _ in range(int(rng.integers(0, 10))):
        x, y = float(rng.uniform(-40, 80)), float(rng.uniform(-1.5, width - 2.0))
        if math.hypot(x - ego.x, y - ego.y) < 8.0:
            continue  # no scene starts in a collision
        others.append(Participant(kind=str(rng.choice(KINDS)), x=x, y=y, heading=float(rng.uniform(-0.3, 0.3)),
                                  speed=float(rng.choice([0.0, rng.uniform(0, 35)]))))
    return ego, others, road, float(rng.uniform(0, 35))


@pytest.mark.parametrize("seed", range(4))
def test_every_plan_reported_ok_keeps_the_limits_and_clear_of_the_predictions(seed):
    rng = np.random.default_rng(100 + seed)
    planner = Planner()
    v, dt = planner.vehicle, planner.parameters.dt
    statuses = []
    for _ in range(25):
        planner.reset()
        ego, others, road, desired = _scene(rng)
        plan = planner.step(ego, others, road, desired_speed=desired)
        statuses.append(plan.status)
        assert np.all(np.isfinite(plan.states)) and np.all(np.isfinite(plan.controls))
        if plan.status != "ok":
            continue
        inputs = np.vstack([[ego.acceleration, ego.steering], plan.controls])
        moving = (plan.states[1:, 3] > 1e-9) & (plan.states[:-1, 3] > 1e-9)
        assert np.all(np.abs(np.diff(inputs[:, 0]))[moving] <= v.max_jerk * dt + 1e-6)
        assert np.all(np.abs(np.diff(inputs[:, 1])) <= v.max_steer_rate * dt + 1e-6)
        assert np.all(plan.controls[:, 0] >= -v.max_brake - 1e-6) and np.all(plan.controls[:, 0] <= v.max_accel + 1e-6)
        assert np.all(np.abs(plan.controls[:, 1]) <= v.max_steer + 1e-9)
        assert plan.states[:, 3].min() >= 0.0
        # lateral acceleration of the bicycle at the plan's own speeds
        speed = np.maximum(plan.states[:-1, 3], plan.states[1:, 3])
        beta = np.arctan(v.lr / v.wheelbase * np.tan(plan.controls[:, 1]))
        lateral = speed**2 * np.sin(beta) / v.lr
        assert np.all(np.abs(lateral) <= v.max_lateral_accel * 1.01)
        # the friction circle: braking and cornering share the tyres' grip (beyond it only
        # where the rate limits keep the ego there from the start)
        usage = (plan.controls[:, 0] / v.max_brake) ** 2 + (lateral / v.max_lateral_accel) ** 2
        start = (ego.acceleration / v.max_brake) ** 2
        assert np.all(usage <= max(1.0, start) + 1e-3), usage.max()
        # no stage overlaps a participant predicted at constant velocity (the default prediction)
        for k, (x, y, heading, _) in enumerate(plan.states[1:], start=1):
            box = corners(x, y, heading, ego.length, ego.width)
            for o in others:
                ox, oy = o.x + o.velocity[0] * k * dt, o.y + o.velocity[1] * k * dt
                assert not overlap(box, corners(ox, oy, o.heading, o.length, o.width)), (k, o)
    assert statuses.count("ok") >= len(statuses) // 3  # the slice exercises ok plans (many random scenes are unavoidable)
