"""The traffic snapshot: each body projected once, and the lane queries on it."""

import math

import pytest

from react_mpc import EgoState, Participant, Road
from react_mpc.lanes import ReferencePath
from react_mpc.risk.baselines import find_lead
from react_mpc.traffic import Traffic, find_again, project, same, travels_against

ROAD = Road.straight(lanes=2)


def car(x, y=0.0, speed=10.0, heading=0.0, **kw):
    return Participant(kind="car", x=x, y=y, heading=heading, speed=speed, **kw)


def ego(x=0.0, y=0.0, speed=15.0, heading=0.0):
    return EgoState(x=x, y=y, heading=heading, speed=speed)


def test_a_body_is_projected_into_the_road_frame():
    curve = Road(ROAD.lanes, path=ReferencePath.from_pieces((0.0, 0.0), 0.0, [(300.0, 1 / 200.0)]))
    x, y = curve.from_frame(50.0, 3.0)
    body = project(curve, car(float(x), float(y), speed=10.0, heading=float(curve.heading_at(x, y)) + 0.1))
    assert body.s == pytest.approx(50.0) and body.d == pytest.approx(3.0) and body.lane == 1
    assert body.relative_heading == pytest.approx(0.1)
    assert body.lateral_speed == pytest.approx(10.0 * math.sin(0.1))
    assert body.half == pytest.approx(0.5 * (1.8 * math.cos(0.1) + 4.5 * math.sin(0.1)), rel=0.05)
    assert project(ROAD, car(0.0, y=9.0)).lane is None  # off the road


def test_the_lead_is_the_nearest_ahead_in_the_lane_or_cutting_in_within_the_time():
    near, far, beside = car(20.0), car(40.0), car(10.0, y=3.5)
    traffic = Traffic(ego(), [far, beside, near], ROAD)
    lead = traffic.lead()
    assert lead.participant is near and lead.gap == pytest.approx(20.0 - 4.5) and lead.speed == 10.0
    cutting = car(10.0, y=3.0, heading=-0.2)  # its body over the line, moving into the ego's lane
    traffic = Traffic(ego(), [far, cutting], ROAD)
    assert traffic.lead().participant is far  # not in the lane yet
    assert traffic.lead(cut_in_time=1.0).participant is cutting  # but on its way in
    assert Traffic(ego(), [far, beside], ROAD).lead(cut_in_time=5.0).participant is far  # keeping its lane
    assert traffic.lead(lane=1).participant is cutting  # its centre is in the lane beside


def test_the_follower_is_the_nearest_behind_in_the_lane():
    behind, further, beside = car(-12.0), car(-30.0), car(-5.0, y=3.5)
    follower = Traffic(ego(), [further, beside, behind], ROAD).follower()
    assert follower.participant is behind and follower.gap == pytest.approx(12.0 - 4.5)
    assert Traffic(ego(y=9.0), [behind], ROAD).follower() is None  # off the road: no lane to share


def test_reaching_into_the_lane_counts_any_body_part_alongside_or_ahead():
    ahead, alongside, behind = car(20.0), car(-3.0, y=2.4), car(-6.0)  # alongside: over the line
    beside, passed = car(10.0, y=3.5), car(-4.6)  # its body in the lane beside; its front behind the ego's rear
    traffic = Traffic(ego(), [ahead, alongside, behind, beside, passed], ROAD)
    found = dict((id(other), distance) for other, distance in traffic.reaching_into())
    assert set(found) == {id(ahead), id(alongside)}
    assert found[id(alongside)] == pytest.approx(-3.0)  # ahead is centre to centre along the road
    assert [other for other, _ in traffic.in_lane_ahead()] == [ahead]  # by its centre, ahead only
    assert {id(o) for o, _ in traffic.reaching_into(lane=1)} == {id(alongside), id(beside)}
    assert list(Traffic(ego(y=9.0), [ahead], ROAD).reaching_into()) == []  # off the road: no lane


def test_lines_and_lanes_beside():
    traffic = Traffic(ego(y=1.2), [car(5.0, y=2.4)], ROAD)
    assert traffic.over(0) and not Traffic(ego(), [], ROAD).over(0)  # the ego's body across its lane's edge
    assert traffic.reaches_into(traffic.others[0], 0) and traffic.reaches_into(traffic.others[0], 1)
    assert traffic.off_centre() == pytest.approx(1.2)
    assert list(traffic.lanes_beside(0, "right")) == [1]  # dashed to the left, the road edge to the right
    assert list(Traffic(ego(y=3.5), [], Road.straight(lanes=3)).lanes_beside(1, "right")) == [2, 0]
    assert list(Traffic(ego(y=3.5), [], Road.straight(lanes=3)).lanes_beside(1, "left")) == [0, 2]


def test_the_nearest_lane_falls_back_to_the_nearest_one_off_the_road():
    assert Traffic(ego(y=3.0), [], ROAD).nearest_lane() == 1
    assert Traffic(ego(y=-9.0), [], ROAD).nearest_lane() == 0


def test_stopped_ahead_and_queued():
    stopped = car(12.0, speed=0.0)
    traffic = Traffic(ego(speed=0.0), [stopped, car(22.0, speed=0.0)], ROAD)
    assert traffic.stopped_ahead(20.0, 0.5, 2.0) and not traffic.stopped_ahead(5.0, 0.5, 2.0)
    assert traffic.queued(stopped, 20.0) and not Traffic(ego(speed=0.0), [stopped], ROAD).queued(stopped, 20.0)


def test_the_baselines_lead_is_by_road_position_and_centre_lane():
    near, far = car(20.0), car(40.0)
    index, gap = Traffic(ego(), [far, near], ROAD).lead_by_road()
    assert index == 1 and gap == pytest.approx(20.0 - 4.5)
    assert find_lead(ego(), [far, near], ROAD) == (index, gap)
    cutting = car(10.0, y=2.0, heading=-0.2)  # centre in the next lane: not the baselines' lead yet
    assert find_lead(ego(), [cutting], ROAD) is None


def test_travel_direction_and_matching_across_steps():
    assert travels_against(math.pi, 0.0) and not travels_against(0.3, 0.0) and travels_against(-2.0, 0.0)
    a = car(10.0, id=7)
    assert same(a, car(99.0, id=7)) and same(a, car(10.0)) and not same(a, car(11.0))
    moved = car(10.0 + 10.0 * 0.1)  # one step of 0.1 s at 10 m/s on
    assert find_again(car(10.0), [car(30.0), moved], 0.1) is moved
    assert find_again(car(10.0), [car(30.0)], 0.1) is None


def test_one_decision_projects_each_body_once(monkeypatch):
    from react_mpc.planner import controller_parameters
    from react_mpc.planner.supervisor import Supervisor

    calls = []
    original = Road.to_frame

    def counting(self, x, y):
        calls.append((float(x), float(y)))
        return original(self, x, y)

    others = [car(20.0, speed=5.0), car(-15.0, speed=18.0), car(8.0, y=3.5), car(40.0, y=3.5, speed=0.0),
              car(60.0, speed=0.0), car(-30.0, y=3.5), car(25.0, y=2.2, heading=-0.1)]
    supervisor = Supervisor(controller_parameters())
    for level, direction in ((0, "F"), (1, "F"), (2, "B"), (2, "F")):
        calls.clear()
        monkeypatch.setattr(Road, "to_frame", counting)
        traffic = Traffic(ego(), others, ROAD)
        supervisor.decide(level, direction, others[0], traffic, 15.0)
        monkeypatch.setattr(Road, "to_frame", original)
        assert len(calls) == len(set(calls)) <= 1 + len(others)  # the ego and each participant, once
