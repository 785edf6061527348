import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from react_mpc.sim import CruiseController, HumanDriver, Log, ReactController, load_scenario, metrics, simulate


def _comparable(log: Log) -> dict:
    fields = {f.name: getattr(log, f.name) for f in dataclasses.fields(log)}
    fields.pop("latency")  # wall time is the one thing that may differ
    return fields


def test_same_scenario_twice_gives_identical_logs():
    scenario = load_scenario("cut_in")
    a, b = (simulate(scenario, ReactController()).log for _ in range(2))
    assert a.level.max() >= 1  # a run with something happening
    for name, value in _comparable(a).items():
        np.testing.assert_equal(value, _comparable(b)[name], err_msg=name)  # NaN equals NaN here


def test_a_hazardous_run_is_identical_while_every_core_is_busy():
    """The planner's work is bounded by iterations, not by the clock: the same scenario
    gives the same log on a loaded machine."""
    scenario = load_scenario("highway_cut_in")
    quiet = simulate(scenario, ReactController()).log
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2 * (os.cpu_count() or 1))]
    try:
        loaded = simulate(scenario, ReactController()).log
    finally:
        for burner in burners:
            burner.kill()
            burner.wait()
    assert quiet.level.max() >= 1 and quiet.control[:, 0].min() < -2.0  # the run warns and brakes
    for name, value in _comparable(quiet).items():
        np.testing.assert_equal(value, _comparable(loaded)[name], err_msg=name)


def test_a_log_survives_saving_and_loading(tmp_path):
    run = simulate(load_scenario("car_following_braking"), ReactController())
    path = run.log.save(tmp_path / "logs" / "cf.npz")
    assert path.exists() and not list(path.parent.glob("*.tmp*"))
    loaded = Log.load(path)
    for field in dataclasses.fields(Log):
        original, back = getattr(run.log, field.name), getattr(loaded, field.name)
        if isinstance(original, np.ndarray):
            np.testing.assert_array_equal(original, back, err_msg=field.name)
        elif isinstance(original, float) and np.isnan(original):
            assert np.isnan(back)
        else:
            assert original == back, field.name


def test_a_log_of_another_layout_is_refused_by_name(tmp_path):
    path = tmp_path / "old.npz"
    np.savez(path, scenario="x", controller="y")
    with pytest.raises(ValueError, match="old.npz.*no dt"):
        Log.load(path)


def test_plain_cruise_collides_where_the_hazards_are_real():
    for name in ("car_following_braking", "intersection", "rear_approaching"):
        run = simulate(load_scenario(name), CruiseController())
        result = metrics(run.scenario, run.log)
        assert result["collision"] and result["impact_speed"] > 1.0, name
        assert run.log.collision_time == run.log.time[-1]  # the run stops at the impact
    # The paper's cut-in car is faster than the ego: plain cruise does not hit it, but
    # passes within 2 m of it (a near miss).
    cut_in = metrics(*(lambda r: (r.scenario, r.log))(simulate(load_scenario("cut_in"), CruiseController())))
    assert not cut_in["collision"] and cut_in["min_gap"] < 2.0


def test_an_unmonitored_run_differs_only_in_what_reacts_assessment_logged():
    scenario = load_scenario("car_following_braking")
    watched, unwatched = (simulate(scenario, CruiseController(), monitor=m).log for m in (True, False))
    assert watched.level.max() >= 1
    assert (unwatched.level == -1).all() and np.isnan(unwatched.risk).all()
    for name in ("time", "ego", "control", "participants", "clearance", "collision", "collision_time"):
        np.testing.assert_equal(getattr(watched, name), getattr(unwatched, name), err_msg=name)


def test_metrics_follow_their_definitions():
    scenario = load_scenario("car_following_braking")
    run = simulate(scenario, ReactController())
    m = metrics(scenario, run.log)
    warned = run.log.time[run.log.level >= 1]
    assert m["first_warning_time"] == pytest.approx(warned[0])
    assert m["lead_time"] == pytest.approx(warned[0] - scenario.annotations.t_f)
    assert m["min_gap"] == pytest.approx(run.log.clearance.min())
    assert m["peak_deceleration"] == pytest.approx(-run.log.control[:, 0].min())
    assert sum(m["time_in_level"].values()) == pytest.approx(len(run.log.time) * scenario.dt)
    assert m["false_alarm"] == bool(np.any(run.log.level[run.log.time < scenario.annotations.t_f] >= 1))


def test_the_human_driver_brakes_only_after_its_reaction_time():
    scenario = load_scenario("car_following_braking")
    driver = HumanDriver()
    run = simulate(scenario, driver)
    braking = np.flatnonzero(run.log.note == "human: braking")
    reacting = np.flatnonzero(run.log.note == "human: reacting")
    assert reacting.size and braking.size
    assert run.log.time[braking[0]] - run.log.time[reacting[0]] == pytest.approx(driver.reaction_time, abs=0.11)


def test_each_controller_is_scored_on_its_own_response():
    from react_mpc.bench.sweep import AEBController

    scenario = load_scenario("car_following_braking")
    t_f = scenario.annotations.t_f
    react = simulate(scenario, ReactController()).log
    react_m = metrics(scenario, react)
    assert react_m["first_response_time"] is not None and react_m["lead_time"] >= 0.0

    for controller, note in ((HumanDriver(), "human: braking"), (AEBController(), "aeb: braking")):
        log = simulate(scenario, controller).log
        m = metrics(scenario, log)
        braking = log.time[log.note == note]
        assert braking.size, note
        assert m["first_response_time"] == pytest.approx(braking[0])
        assert m["response_lead_time"] == pytest.approx(braking[0] - t_f)
        # REACT, assessing as a monitor, warns before this driver brakes.
        assert m["first_warning_time"] < m["first_response_time"]

    blind = metrics(scenario, simulate(scenario, CruiseController()).log)
    assert blind["first_response_time"] is None and blind["response_miss"] and not blind["response_false_alarm"]


def test_braking_for_a_threat_behind_is_told_from_braking_for_a_lead_braking_far_ahead():
    # A synthetic log: the ego at 25 m/s braking at 1 m/s² with REACT's d* behind, a lead
    # 150 m ahead in its lane (beyond the 114 m stopping distance of the metric).
    from react_mpc.risk.riskmap import SECTORS

    scenario = load_scenario("highway_chain_braking")
    log = simulate(scenario, CruiseController()).log
    steps = len(log.time)
    ego = log.ego.copy()
    ego[:, 0], ego[:, 1], ego[:, 2], ego[:, 3] = 25.0 * log.time, 3.75, 0.0, 25.0
    lead = log.participant_ids.tolist().index("lead")
    others = log.participants.copy()
    others[:, :, 1], others[:, :, 2] = 3.75, 0.0
    others[:, lead, 0] = ego[:, 0] + 150.0
    others[:, lead, 3] = 25.0
    base = dataclasses.replace(log, ego=ego, participants=others, control=np.tile([-1.0, 0.0], (steps, 1)),
                               level=np.ones(steps, int), direction=np.full(steps, SECTORS.index("B")))
    for index in range(others.shape[1]):  # the follower out of the way
        if index != lead:
            others[:, index, 0] = ego[:, 0] - 400.0
    assert metrics(scenario, base)["rear_braking_time"] == pytest.approx(steps * log.dt)  # a lead keeping its speed
    braking = others.copy()
    braking[:, lead, 3] = np.maximum(25.0 - 6.0 * log.time, 0.0)  # ... braking at 6 m/s² to a stop
    m = metrics(scenario, dataclasses.replace(base, participants=braking))
    assert m["rear_braking_time"] <= log.dt + 1e-9  # braked for rightly (the first step has no acceleration to tell)


def test_level_changes_are_counted_per_hazard_by_the_participant_dominant_in_each_warning():
    scenario = load_scenario("cut_in")
    log = simulate(scenario, CruiseController()).log
    steps = len(log.time)
    # two warning episodes: 0 → 1 → 2 → 0 about participant 0, then 0 → 1 → 0 about participant 1
    level = np.zeros(steps, int)
    level[10:20], level[15:20], level[40:50] = 1, 2, 1
    dominant = np.full(steps, -1)
    dominant[10:19], dominant[40:50] = 0, 1  # the road dominant for a step: the episode is still 0's
    m = metrics(scenario, dataclasses.replace(log, level=level, dominant=dominant))
    assert m["level_changes"] == 5 and m["level_changes_per_hazard"] == 3
    assert type(m["level_changes_per_hazard"]) is int  # a plain int: the sweep stores the metrics as JSON
    dominant[40:50] = 0  # the same participant warned of twice: its changes add up
    assert metrics(scenario, dataclasses.replace(log, level=level, dominant=dominant))["level_changes_per_hazard"] == 5


def test_inching_up_to_a_stopped_car_is_creep_pulling_out_round_it_is_not():
    # A synthetic log on the CCRs road: the ego stops 10 m behind the stopped target, then
    # moves at 0.5 m/s for 2 s — straight on and stopping again (creep), or steering out
    # into the next lane (a pass).
    scenario = load_scenario("ccr_stationary")
    log = simulate(scenario, CruiseController()).log
    steps, dt = len(log.time), log.dt  # the cruising ego's log: 51 steps, to its collision
    log = dataclasses.replace(log, control=np.zeros((steps, 2)), level=np.zeros(steps, int),
                              direction=np.zeros(steps, int), dominant=np.full(steps, -1))
    target = float(log.participants[0, 0, 0])  # it stands still
    speed = np.zeros(steps)
    speed[10:30] = 0.5

    def creep(lateral_rate: float, speed: np.ndarray, steering: float = 0.0):
        ego = np.zeros((steps, 4))
        ego[:, 0] = target - 14.5 + np.concatenate([[0.0], np.cumsum(speed[:-1] * dt)])
        ego[:, 1] = np.concatenate([[0.0], np.cumsum(np.where(speed[:-1] > 0, lateral_rate, 0.0) * dt)])
        ego[:, 2] = np.where(speed > 0, math.atan2(lateral_rate, 0.5), 0.0)
        ego[:, 3] = speed
        participants = log.participants.copy()
        participants[:, 0, :4] = [target, 0.0, 0.0, 0.0]
        control = np.column_stack([np.zeros(steps), np.full(steps, steering)])
        return metrics(scenario, dataclasses.replace(log, ego=ego, participants=participants, control=control))["creep"]

    assert creep(0.0, speed) == pytest.approx(1.0, abs=0.06)  # 2 s at 0.5 m/s, stopped again: inched up 1 m
    assert creep(1.0, speed) == 0.0  # steering out: 2 m across the road, out of line behind the car
    assert creep(0.6, speed) == pytest.approx(1.0, abs=0.06)  # a 1.2 m sidestep, stopped again behind it: creep
    faster = speed.copy()
    faster[20:30] = 1.2  # ... faster than 1 m/s for a second, still straight at the car: still creep
    assert creep(0.0, faster) == pytest.approx(0.5, abs=0.06)
    ending = speed.copy()
    ending[10:] = 0.5  # still going at the run's end: creep, unless steering away
    assert creep(0.0, ending) > 1.0
    assert creep(0.0, ending, steering=0.3) == 0.0


@pytest.mark.parametrize("dt", [1.0, 0.05, 0.15])
def test_a_scenario_dt_the_planner_cannot_serve_is_refused_before_the_first_step(dt):
    """issue 28: dt = 1 s held the planner's 0.1 s control for a second, without a word."""
    controller = ReactController(warm_up=False)
    scenario = dataclasses.replace(load_scenario("cut_in"), dt=dt)
    with pytest.raises(ValueError, match=rf"scenario\.dt = {dt:g} s but the controller 'react' must be stepped "
                                         r"every 0\.1 s .*ControllerParameters\.dt"):
        simulate(scenario, controller)
    assert controller.planner._previous is None  # never stepped


def test_a_controller_without_a_period_runs_at_any_dt():
    scenario = dataclasses.replace(load_scenario("cut_in"), dt=0.5, duration=2.0)
    assert len(simulate(scenario, CruiseController()).log.time) == 4
