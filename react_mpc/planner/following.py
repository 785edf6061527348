"""Car-following laws: the speeds and decelerations the supervisor's targets come from.

Pure functions of a lead's motion (gap, speed, acceleration) — or, for passing on the
right, of the traffic snapshot — with no memory; the supervisor decides when each
applies (``planner/supervisor.py``).
"""

from __future__ import annotations

import math

from ..traffic import LANE_ALIGNED, Traffic, along_speed
from .config import FollowingParameters


def required_deceleration(speed: float, gap: float, lead_speed: float, lead_accel: float, standstill_gap: float) -> float:
    """The constant deceleration [m/s²] that keeps ``standstill_gap`` [m] behind the lead:
    to its speed for a lead keeping it, to a stop behind where it stops for one braking."""
    room = max(gap - standstill_gap, 0.1)
    lead = max(lead_speed, 0.0)
    if lead_accel < 0.0:
        return speed**2 / (2.0 * max(room + lead**2 / (2.0 * -lead_accel), 0.1))
    return max(speed - lead, 0.0) ** 2 / (2.0 * room)


def following_speed(gap: float, lead_speed: float, lead_accel: float, decel: float, standstill_gap: float,
                    reaction: float = 0.0) -> float:
    """The speed [m/s] from which a driver who reacts after ``reaction`` [s] and then brakes
    at ``decel`` [m/s²] stops ``standstill_gap`` [m] behind where the lead stops if it
    brakes as hard from now — Gipps' safe speed (Gipps 1981): −b·τ + √(b²τ² + v_l² +
    2·b·(gap − s₀)); for a lead braking harder than that (a_l < −b), no more than
    −b·τ + √(b²τ² + 2·b·(gap + v_l²/(2|a_l|) − s₀)), stopping behind where it stops. With
    τ > 0 its fixed point is the time gap s₀ + τ·v_l: a follower faster than that opens
    the gap instead of closing to s₀."""
    lead = max(lead_speed, 0.0)
    lag = decel * reaction
    stop = gap + lead**2 / (2.0 * max(decel, -lead_accel))  # where the lead stops, braking at least as hard
    return max(-lag + math.sqrt(lag**2 + 2.0 * decel * max(stop - standstill_gap, 0.0)), 0.0)


def undertaking_speed(traffic: Traffic, following: FollowingParameters) -> float:
    """The speed cap [m/s] of passing slower traffic on the side one does not overtake on
    — in right-hand traffic (``traffic_side``) a participant ahead or alongside in the
    lane to the ego's left: no faster than ``undertake_speed`` above its speed while
    alongside, and before that no faster than following it at that speed would allow
    (Gipps' speed of :func:`following_speed`, the steady time gap ending at its rear
    bumper) (math.inf: nobody to pass). ``following`` is the controller's
    :class:`~react_mpc.planner.config.FollowingParameters` (it reads ``undertake_speed``,
    ``traffic_side``, ``standstill_gap``, ``follow_time`` and ``follow_decel``).

    The rule of German traffic law (StVO § 7 (2a): passing a slower queue on the right at
    most 20 km/h faster) and of driver-assistance speed limiters built for it; UN R157's
    cut-in is exactly this case — a much slower car beside the ego moving over close
    ahead, avoidable only by braking within 0.3 s of its first lateral motion when
    approached 25–40 km/h faster."""
    lane = traffic.me.lane
    if lane is None or not math.isfinite(following.undertake_speed):
        return math.inf
    # The lane on the overtaking side, by index (lane indices grow to the road's left; on a
    # curve the ego's own frame puts a car in the lane to its right, far ahead, on its left).
    left = traffic.left_step()
    overtaking_side = lane + (left if following.traffic_side == "right" else -left)
    ego = traffic.ego
    cap = math.inf
    for other in traffic.others:
        if math.cos(other.heading - ego.heading) < math.cos(LANE_ALIGNED):
            continue
        along = traffic.ahead(other)
        reach = 0.5 * (ego.length + other.length)
        if along < -reach or traffic.body(other).lane != overtaking_side:
            continue
        limit = max(along_speed(ego, other), 0.0) + following.undertake_speed
        # followed like a lead at that speed whose steady time gap ends at its rear bumper
        gap = max(along - reach, 0.0) + following.standstill_gap + following.follow_time * limit
        cap = min(cap, following_speed(gap, limit, 0.0, following.follow_decel, following.standstill_gap,
                                       following.follow_time))
    return cap
