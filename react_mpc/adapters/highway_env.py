"""The planner inside highway-env (Leurent, github.com/Farama-Foundation/HighwayEnv).

``python -m react_mpc.adapters.highway_env --episodes 10`` drives ``highway-fast-v0``
headless with the REACT planner and with highway-env's own IDM/MOBIL vehicle as the ego,
and prints the collision rate and mean speed of each. Needs the optional extra:
``pip install "react-mpc[highway-env]"``.

**Frames.** highway-env draws on a screen: its y axis points to the driver's *right*, its
heading is positive clockwise and a positive steering command turns right. This project's
frame is right-handed (y to the left, heading and steering positive counter-clockwise), so
every conversion mirrors y: ``y = −y_env``, ``heading = −heading_env``,
``steering_env = −steering``. A car in highway-env's left lane (smaller y_env) is then to
the ego's left here, and the plan's "steer left" turns highway-env's ego left.

**Bodies.** highway-env vehicles are 5 m × 2 m, referenced at their centre, with a bicycle
whose slip point is the centre. The ego state passes that body (``length``, ``width``)
and takes the centre as its reference point; the planner's own vehicle model stays the
project's (``models/vehicles.toml``), which the closed loop corrects at every step.

**Speeds.** After IDM braking highway-env reports speeds slightly below zero (−0.0x m/s);
speeds down to −:data:`REVERSE_TOLERANCE` m/s are read as standstill, faster reversing is a
``ValueError`` naming the vehicle (neither the risk model nor the planner models reversing).

**Roads.** Only straight, parallel lanes of one width (highway-env's highways) become a
:class:`~react_mpc.scene.Road`; any other road network is refused with a ``ValueError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from ..planner import Plan, Planner
from ..scene import EgoState, Participant, Road

#: Reported speeds down to minus this [m/s] are standstill (highway-env's IDM undershoot).
REVERSE_TOLERANCE = 0.5

#: The environment settings the adapter drives with: continuous actions whose ranges cover
#: the planner's (sedan: −8 … +3 m/s², ±0.6 rad) and the planner's 10 Hz.
CONFIG = {
    "action": {"type": "ContinuousAction", "acceleration_range": (-8.0, 5.0),
               "steering_range": (-math.pi / 4, math.pi / 4)},
    "policy_frequency": 10,
    "simulation_frequency": 10,
}


def _speed(vehicle, who: str) -> float:
    speed = float(vehicle.speed)
    if speed < -REVERSE_TOLERANCE:
        raise ValueError(f"{who}: speed {speed:g} m/s is reversing, which the planner does not model")
    return max(speed, 0.0)


def ego_state(vehicle, applied: tuple[float, float] | None = None) -> EgoState:
    """The planner's ego from a highway-env vehicle (frames: module docstring). ``applied``
    is the (acceleration, steering) in force in this project's frame, e.g. the last command."""
    acceleration, steering = (None, None) if applied is None else applied
    return EgoState(x=float(vehicle.position[0]), y=-float(vehicle.position[1]), heading=-float(vehicle.heading),
                    speed=_speed(vehicle, "ego"), acceleration=acceleration, steering=steering,
                    length=float(vehicle.LENGTH), width=float(vehicle.WIDTH))


def participants(road, ego) -> list[Participant]:
    """Every other vehicle on highway-env's ``road`` as a participant (id: its index)."""
    out = []
    for index, vehicle in enumerate(road.vehicles):
        if vehicle is ego:
            continue
        action = getattr(vehicle, "action", None) or {}
        out.append(Participant(kind="car", x=float(vehicle.position[0]), y=-float(vehicle.position[1]),
                               heading=-float(vehicle.heading), speed=_speed(vehicle, f"vehicle {index}"),
                               acceleration=float(action.get("acceleration", 0.0)), length=float(vehicle.LENGTH),
                               width=float(vehicle.WIDTH), id=index))
    return out


#: The Kinematics observation features :func:`from_observation` reads (absolute, not normalised).
OBSERVATION = {"type": "Kinematics", "features": ["presence", "x", "y", "vx", "vy", "heading"], "absolute": True,
               "normalize": False, "vehicles_count": 15}


def from_observation(observation, features=OBSERVATION["features"], length: float = 5.0,
                     width: float = 2.0) -> tuple[EgoState, list[Participant]]:
    """The ego and the participants from a highway-env ``Kinematics`` observation made with
    :data:`OBSERVATION` (row 0 the ego; rows without ``presence`` skipped). A vehicle's speed
    is the norm of (vx, vy); the bodies, which the observation does not carry, default to
    highway-env's 5 m × 2 m."""
    rows = np.asarray(observation, float)
    needed = ("presence", "x", "y", "vx", "vy", "heading")
    missing = [f for f in needed if f not in features]
    if missing or rows.ndim != 2 or rows.shape[1] != len(features):
        raise ValueError(f"observation: expected rows of the features {list(needed)}, absolute and not normalised "
                         f"(OBSERVATION); got shape {rows.shape} with features {list(features)}")
    col = {f: features.index(f) for f in needed}

    def body(row, who):
        speed = float(math.hypot(row[col["vx"]], row[col["vy"]]))
        return dict(x=float(row[col["x"]]), y=-float(row[col["y"]]), heading=-float(row[col["heading"]]),
                    speed=_speed(SimpleNamespace(speed=speed), who), length=length, width=width)

    ego = EgoState(**body(rows[0], "ego"))
    others = [Participant(kind="car", id=i, **body(row, f"vehicle {i}"))
              for i, row in enumerate(rows[1:], 1) if row[col["presence"]] > 0.5]
    return ego, others


def _marking(line_type) -> str:
    return "dashed" if getattr(line_type, "name", str(line_type)) == "STRIPED" else "solid"


def road_of(network, lane_index) -> Road:
    """The :class:`Road` of the edge ``lane_index[:2]`` of highway-env's road ``network``."""
    lanes = network.graph[lane_index[0]][lane_index[1]]
    if not lanes or not all(type(lane).__name__ == "StraightLane" for lane in lanes):
        raise ValueError(f"road edge {lane_index[:2]}: only straight lanes are supported, got "
                         f"{sorted({type(lane).__name__ for lane in lanes})}")
    directions = [np.asarray(lane.end, float) - np.asarray(lane.start, float) for lane in lanes]
    heading_env = math.atan2(directions[0][1], directions[0][0])
    widths = {round(float(lane.width), 6) for lane in lanes}
    if len(widths) != 1 or any(abs(math.atan2(d[1], d[0]) - heading_env) > 1e-6 for d in directions):
        raise ValueError(f"road edge {lane_index[:2]}: lanes must be parallel and of one width, got widths "
                         f"{sorted(widths)}")
    normal_env = np.array([-math.sin(heading_env), math.cos(heading_env)])  # to the driver's right on screen
    offsets = [float(np.dot(np.asarray(lane.start, float), normal_env)) for lane in lanes]
    order = np.argsort(offsets)[::-1]  # rightmost first: lane 0 of the project's road
    rightmost = lanes[int(order[0])]
    # highway-env's line_types are (left, right) as the driver sees them; a shared line is
    # drawn by one of its two lanes only (the other says NONE): read the rightmost lane's left
    inner = _marking(rightmost.line_types[0]) if len(lanes) > 1 else "dashed"
    start = np.asarray(rightmost.start, float)
    return Road.straight(lanes=len(lanes), lane_width=widths.pop(), inner=inner, edges="solid",
                         origin=(float(start[0]), -float(start[1])), heading=-heading_env)


def action_of(plan: Plan, action_type) -> np.ndarray:
    """highway-env's continuous action ([-1, 1]²) for the plan's first control."""
    acceleration, steering = (float(v) for v in plan.controls[0])
    low, high = action_type.acceleration_range
    s_low, s_high = action_type.steering_range
    return np.array([np.clip(2.0 * (acceleration - low) / (high - low) - 1.0, -1.0, 1.0),
                     np.clip(2.0 * (-steering - s_low) / (s_high - s_low) - 1.0, -1.0, 1.0)])


@dataclass
class ReactDriver:
    """The planner as highway-env's ego: call :meth:`act` with the environment each step
    (an environment made with :data:`CONFIG`; ``import highway_env`` registers them)::

        env = gymnasium.make("highway-fast-v0", config=CONFIG)
        env.reset(seed=0)
        driver = ReactDriver(Planner())
        env.step(driver.act(env))
    """

    planner: Planner
    desired_speed: float = 25.0

    def __post_init__(self) -> None:
        self._applied: tuple[float, float] | None = None
        self.last_plan: Plan | None = None

    def reset(self) -> None:
        self.planner.reset()
        self._applied, self.last_plan = None, None

    def act(self, env) -> np.ndarray:
        u = env.unwrapped
        plan = self.planner.step(ego_state(u.vehicle, self._applied), participants(u.road, u.vehicle),
                                 road_of(u.road.network, u.vehicle.lane_index), desired_speed=self.desired_speed)
        self.last_plan = plan
        self._applied = (float(plan.controls[0][0]), float(plan.controls[0][1]))
        return action_of(plan, u.action_type)


def run(episodes: int = 10, env_id: str = "highway-fast-v0", seed: int = 0, ego: str = "react",
        desired_speed: float = 25.0) -> dict:
    """``episodes`` of ``env_id`` with the REACT planner (``ego="react"``) or highway-env's
    IDM/MOBIL vehicle (``ego="idm"``) as the ego; collision rate and mean speed."""
    import gymnasium as gym
    import highway_env  # noqa: F401 - registers the environments
    from highway_env.vehicle.behavior import IDMVehicle

    env = gym.make(env_id, config=CONFIG)
    driver = ReactDriver(Planner(), desired_speed) if ego == "react" else None
    crashes, speeds, steps = 0, [], 0
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        u = env.unwrapped
        if driver is None:  # highway-env's own driver model in the ego's place
            idm = IDMVehicle(u.road, u.vehicle.position.copy(), u.vehicle.heading, u.vehicle.speed,
                             target_speed=desired_speed)
            u.road.vehicles[u.road.vehicles.index(u.vehicle)] = idm
            u.vehicle = u.controlled_vehicles[0] = u.action_type.controlled_vehicle = idm
        else:
            driver.reset()
        done = False
        while not done:
            action = driver.act(env) if driver is not None else np.zeros(2)
            _, _, terminated, truncated, info = env.step(action)
            speeds.append(float(u.vehicle.speed))
            steps += 1
            done = terminated or truncated
        crashes += bool(info["crashed"])
    env.close()
    return {"ego": ego, "env": env_id, "episodes": episodes, "collision_rate": crashes / episodes,
            "mean_speed": float(np.mean(speeds)) if speeds else math.nan, "steps": steps}


def main(argv: list[str] | None = None) -> int:
    from .._cli import Parser, add_version, fail

    parser = Parser(prog="python -m react_mpc.adapters.highway_env",
                    description="The REACT planner and highway-env's IDM vehicle as the ego of highway-fast-v0.")
    add_version(parser)
    parser.add_argument("--episodes", type=int, default=10, help="episodes per ego (default 10)")
    parser.add_argument("--env", default="highway-fast-v0", help="a straight-road highway-env id (default "
                        "highway-fast-v0)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        fail(parser, f"--episodes must be >= 1, got {args.episodes}")
    try:
        import highway_env  # noqa: F401
    except ImportError:
        fail(parser, 'needs the highway-env extra: pip install "react-mpc[highway-env]"')
    for ego in ("react", "idm"):
        try:
            r = run(args.episodes, args.env, args.seed, ego)
        except ValueError as error:
            fail(parser, f"--env {args.env}: {error}")
        print(f"{r['env']}, ego {ego:<5}: collision rate {r['collision_rate']:.2f} over {r['episodes']} episodes, "
              f"mean speed {r['mean_speed']:.1f} m/s ({r['steps']} steps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
