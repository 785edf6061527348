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

**Roads.** A road edge of straight, parallel lanes of one width (highway-env's highways)
becomes a multi-lane :class:`~react_mpc.scene.Road` (:func:`road_of`). On any other network
(the intersection, roundabouts, merges) the ego's road is its route (:func:`route_road`):
the centre line of its lane and of the lanes it will take — along its planned route to
``destination``, or else each lane's next — sampled every metre into a curved
:class:`~react_mpc.lanes.ReferencePath`, one lane of the lane's width.

``python -m react_mpc.adapters.highway_env --env intersection-v1`` runs the intersection
(the ego turning left to ``o1``, highway-env's default destination).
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


def ego_state(vehicle, applied: tuple[float, float] | None = None, *, vehicle_set: str = "sedan") -> EgoState:
    """The planner's ego from a highway-env vehicle (frames: module docstring). ``applied``
    is the (acceleration, steering) in force in this project's frame, e.g. the last command;
    ``vehicle_set`` the ``models/vehicles.toml`` set the planner plans for
    (:attr:`Planner.vehicle_name <react_mpc.planner.Planner.vehicle_name>`)."""
    acceleration, steering = (None, None) if applied is None else applied
    return EgoState(x=float(vehicle.position[0]), y=-float(vehicle.position[1]), heading=-float(vehicle.heading),
                    speed=_speed(vehicle, "ego"), acceleration=acceleration, steering=steering, vehicle=vehicle_set,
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


#: How far the route road reaches behind the ego and ahead of it along its lanes [m].
ROUTE_BEHIND, ROUTE_AHEAD = 30.0, 200.0


def route_lanes(network, lane_index, destination: str | None = None) -> list:
    """The lane indices the ego drives from ``lane_index``: its planned route to
    ``destination`` (highway-env's shortest path, the same lane id where there is one),
    or else each lane's next lane (no U-turns) until :data:`ROUTE_AHEAD` metres are covered."""
    lanes, length = [tuple(lane_index)], network.get_lane(lane_index).length
    if destination is not None and destination != lane_index[1]:
        try:
            nodes = network.shortest_path(lane_index[1], destination)
        except (KeyError, ValueError):
            nodes = []
        if nodes and nodes[0] == lane_index[1]:  # the path starts at the lane's end node
            nodes = nodes[1:]
        previous = lane_index[1]
        for node in nodes:
            choices = network.graph[previous][node]
            lanes.append((previous, node, min(lane_index[2], len(choices) - 1)))
            length += network.get_lane(lanes[-1]).length
            previous = node
        return lanes  # the path extends beyond its end along the last lane's direction
    while length < ROUTE_AHEAD:
        try:
            end = network.get_lane(lanes[-1])
            following = network.next_lane(lanes[-1], position=end.position(end.length, 0.0))
        except (KeyError, IndexError, ValueError):
            break
        if following is None or tuple(following) in lanes:
            break
        turn = math.remainder(network.get_lane(following).heading_at(0.0) - end.heading_at(end.length), 2 * math.pi)
        if abs(turn) > math.pi / 2:  # a U-turn back into the network is no way on
            break
        lanes.append(tuple(following))
        length += network.get_lane(following).length
    return lanes


def route_road(network, lane_index, destination: str | None = None, position=None) -> Road:
    """A one-lane :class:`Road` along the ego's route (:func:`route_lanes`): the lanes'
    centre lines sampled every metre (mirrored into this project's frame), from
    :data:`ROUTE_BEHIND` metres behind ``position`` (highway-env's frame; default the lane's
    start) to :data:`ROUTE_AHEAD` ahead. Width: the current lane's; markings: its own
    (continuous: solid, else dashed)."""
    from ..lanes import ReferencePath
    from ..scene import Lane

    lanes = route_lanes(network, lane_index, destination)
    first = network.get_lane(lanes[0])
    start = 0.0 if position is None else max(float(first.local_coordinates(np.asarray(position, float))[0])
                                             - ROUTE_BEHIND, 0.0)
    points, covered = [], 0.0
    for i, index in enumerate(lanes):
        lane = network.get_lane(index)
        s = np.arange(start if i == 0 else 0.0, float(lane.length), 1.0)
        if i == len(lanes) - 1 or not s.size:
            s = np.append(s, float(lane.length))
        points += [lane.position(float(v), 0.0) for v in s]
        covered += float(lane.length) - (start if i == 0 else 0.0)
        if covered > ROUTE_BEHIND + ROUTE_AHEAD:
            break
    xy = np.array(points, float) * np.array([1.0, -1.0])  # highway-env's y points right: mirrored
    # A lane's end and the next one's start, a metre grid's last step: points closer than
    # half a metre make chords too short to carry a heading (a kink of 0.5 m radius).
    kept = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[kept[-1]])) >= 0.5:
            kept.append(i)
    xy = xy[kept]
    left, right = (_marking(t) for t in first.line_types)
    width = float(first.width_at(0.0))
    return Road(lanes=(Lane(0.0, width, left if left == "solid" else "dashed", right),),
                path=ReferencePath.through(xy))


def _all_straight(network) -> bool:
    """Is every lane of the network straight (a highway, whose edges are roads of their own)?"""
    return all(type(lane).__name__ == "StraightLane"
               for ends in network.graph.values() for lanes in ends.values() for lane in lanes)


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
    destination: str | None = None  # a node of the network; default the environment's "destination"

    def __post_init__(self) -> None:
        self._applied: tuple[float, float] | None = None
        self.last_plan: Plan | None = None
        self._route: Road | None = None  # the route road of a network with curves (see road())

    def reset(self) -> None:
        self.planner.reset()
        self._applied, self.last_plan, self._route = None, None, None

    def road(self, env) -> Road:
        """The ego's road: its straight multi-lane edge (:func:`road_of`), or its route
        (:func:`route_road`), planned once from the lane it starts in — highway-env's
        ``lane_index`` is the lane nearest the vehicle, which inside a crossing may be a
        crossing lane — and planned again only when the ego is more than two lane widths
        off it."""
        u = env.unwrapped
        network, index = u.road.network, u.vehicle.lane_index
        if self._route is None and _all_straight(network):
            try:
                return road_of(network, index)
            except ValueError:  # straight but not parallel lanes of one width (a merge): the route
                pass
        if self._route is not None:
            x, y = float(u.vehicle.position[0]), -float(u.vehicle.position[1])
            _, d = self._route.to_frame(x, y)
            if abs(float(d)) <= 2.0 * self._route.lanes[0].width:
                return self._route
        destination = self.destination if self.destination is not None else u.config.get("destination")
        self._route = route_road(network, index, destination, u.vehicle.position)
        return self._route

    def act(self, env) -> np.ndarray:
        u = env.unwrapped
        frequency = float(u.config.get("policy_frequency", 0.0) or 0.0)
        dt = self.planner.parameters.dt
        if frequency > 0.0 and not math.isclose(frequency * dt, 1.0, rel_tol=1e-9):
            # each action is held for 1 / policy_frequency: the plan's first control is planned for dt
            raise ValueError(f"highway-env's policy_frequency = {frequency:g} Hz holds each action "
                             f"{1.0 / frequency:g} s, but the planner's ControllerParameters.dt is {dt:g} s; "
                             f"make policy_frequency {1.0 / dt:g} (CONFIG)")
        ego = ego_state(u.vehicle, self._applied, vehicle_set=self.planner.vehicle_name or "sedan")
        plan = self.planner.step(ego, participants(u.road, u.vehicle), self.road(env), desired_speed=self.desired_speed)
        self.last_plan = plan
        self._applied = (float(plan.controls[0][0]), float(plan.controls[0][1]))
        return action_of(plan, u.action_type)


def run(episodes: int = 10, env_id: str = "highway-fast-v0", seed: int = 0, ego: str = "react",
        desired_speed: float | None = 25.0) -> dict:
    """``episodes`` of ``env_id`` with the REACT planner (``ego="react"``) or highway-env's
    IDM/MOBIL vehicle (``ego="idm"``) as the ego; collision rate and mean speed (and, on an
    environment with a destination, the share of episodes that arrive). ``desired_speed``
    None: the speed limit of the ego's lane."""
    import gymnasium as gym
    import highway_env  # noqa: F401 - registers the environments
    from highway_env.vehicle.behavior import IDMVehicle

    env = gym.make(env_id, config=CONFIG)
    if desired_speed is None:  # the road's: highway-env's speed limit of the ego's lane at the start
        env.reset(seed=seed)
        u = env.unwrapped
        desired_speed = float(u.road.network.get_lane(u.vehicle.lane_index).speed_limit or 25.0)
    driver = ReactDriver(Planner(), desired_speed) if ego == "react" else None
    crashes, arrivals, speeds, steps = 0, 0, [], 0
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        u = env.unwrapped
        if driver is None:  # highway-env's own driver model in the ego's place
            idm = IDMVehicle(u.road, u.vehicle.position.copy(), u.vehicle.heading, u.vehicle.speed,
                             target_speed=desired_speed)
            destination = u.config.get("destination")
            if destination is not None:
                idm.plan_route_to(destination)
            u.road.vehicles[u.road.vehicles.index(u.vehicle)] = idm
            u.vehicle = u.controlled_vehicles[0] = u.action_type.controlled_vehicle = idm
        else:
            driver.reset()
        done, info = False, {}
        while not done:
            action = driver.act(env) if driver is not None else np.zeros(2)
            _, _, terminated, truncated, info = env.step(action)
            speeds.append(float(u.vehicle.speed))
            steps += 1
            done = terminated or truncated
        crashes += bool(info.get("crashed", u.vehicle.crashed))
        arrived = getattr(u, "has_arrived", None)  # environments with a destination (the intersection)
        arrivals += bool(arrived is not None and arrived(u.vehicle))
    env.close()
    out = {"ego": ego, "env": env_id, "episodes": episodes, "collision_rate": crashes / episodes,
           "mean_speed": float(np.mean(speeds)) if speeds else math.nan, "steps": steps}
    if hasattr(env.unwrapped, "has_arrived"):
        out["arrival_rate"] = arrivals / episodes
    return out


def main(argv: list[str] | None = None) -> int:
    from .._cli import Parser, add_version, fail

    parser = Parser(prog="python -m react_mpc.adapters.highway_env",
                    description="The REACT planner and highway-env's IDM vehicle as the ego of highway-fast-v0.")
    add_version(parser)
    parser.add_argument("--episodes", type=int, default=10, help="episodes per ego (default 10)")
    parser.add_argument("--env", default="highway-fast-v0", help="a highway-env id with continuous actions, e.g. "
                        "highway-fast-v0 (default), intersection-v1")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        fail(parser, f"--episodes must be >= 1, got {args.episodes}")
    try:
        import highway_env  # noqa: F401
    except ImportError:
        fail(parser, 'needs the highway-env extra: pip install "react-mpc[highway-env]"')
    import gymnasium as gym

    if args.env not in gym.registry:
        fail(parser, f"--env {args.env}: not a registered environment (highway-env's include highway-fast-v0, "
                     "intersection-v1)")
    desired = 25.0 if args.env.startswith("highway") else None  # elsewhere: the lane's speed limit
    for ego in ("react", "idm"):
        try:
            r = run(args.episodes, args.env, args.seed, ego, desired)
        except ValueError as error:
            fail(parser, f"--env {args.env}: {error}")
        arrival = f", arrived {r['arrival_rate']:.2f}" if "arrival_rate" in r else ""
        print(f"{r['env']}, ego {ego:<5}: collision rate {r['collision_rate']:.2f} over {r['episodes']} episodes"
              f"{arrival}, mean speed {r['mean_speed']:.1f} m/s ({r['steps']} steps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
