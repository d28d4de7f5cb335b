"""Named faults: the spec syntax, their effect in the closed loop, the controllers' monitor, the faults suite."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from suspension.controllers import make
from suspension.controllers.monitor import FaultMonitor, middle_lift, spring_rest
from suspension.evaluation.cli import main
from suspension.evaluation.faults_suite import PROTOCOLS, fault_job, markdown, run_faults_suite
from suspension.evaluation.harness import run_episode
from suspension.evaluation.parallel import Job
from suspension.settings import SettingsError, from_mapping
from suspension.sim.kinematics import shipped_fivebar
from suspension.sim.rover import RoverSim
from suspension.task.faults import Fault, parse_fault, parse_faults, scan_blackout
from suspension.task.loop import build_loop
from suspension.task.observation import Observation
from suspension.task.perception import TerrainPerception
from suspension.task.scenario import Scenario

SHORT = Scenario(step_height=0.1, approach=0.8, time_limit=2.5, imu_noise="ideal")
"""A short episode: 0.8 m to a 10 cm step, 2.5 s."""


def with_faults(scenario, *specs):
    return dataclasses.replace(scenario, faults=parse_faults(specs))


# ------------------------------------------------------------------ the spec
@pytest.mark.parametrize(
    "spec",
    [
        "servo-limp:rear_left@-0.3",
        "servo-stuck:front_right@t=4",
        "encoder-bias:rear_right@-0.5,bias=-4",
        "imu-dropout@0.2,for=1.5",
        "imu-spike@t=3,for=0.04,gyro=-200,accel=12",
        "scan-dropout@-1.5,for=2",
    ],
)
def test_spec_round_trips(spec):
    f = parse_fault(spec)
    assert parse_fault(f.spec()) == f
    assert hash(f) == hash(parse_fault(f.spec()))


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("servo-floppy:rear_left@-0.3", "choose one of servo-limp, servo-stuck, encoder-bias"),
        ("servo-limp@-0.3", "servo-limp link='' is not valid: choose one of rear_left, rear_right"),
        ("servo-limp:middle@-0.3", "choose one of rear_left, rear_right, front_left, front_right"),
        ("servo-limp:rear_left", "no @WHEN"),
        ("servo-limp:rear_left@-30", "distance=-30.0 is out of range: allowed -10 to 10 m"),
        ("imu-dropout@t=-1", "time=-1.0 is out of range: allowed 0 to 600 s"),
        ("imu-dropout@0,for=0", "for=0.0 is out of range: allowed 0.005 to 60 s"),
        ("imu-spike@0,for=2", "for=2.0 is out of range: allowed 0.005 to 1 s"),
        ("encoder-bias:rear_left@0,bias=0", "bias=0 is no fault"),
        ("encoder-bias:rear_left@0,bias=45", "bias=45.0 is out of range: allowed -30 to 30 deg"),
        ("imu-dropout@0,gyro=3", "unknown key 'gyro' for imu-dropout (allowed: for)"),
        ("imu-spike@0,gyro=abc", "'abc' is not a number"),
        ("imu-dropout:rear_left@0", "imu-dropout names no link"),
    ],
)
def test_bad_specs_name_the_allowed_values(spec, message):
    with pytest.raises(SettingsError) as err:
        parse_fault(spec)
    assert message in str(err.value)


def test_scenario_carries_faults_in_its_json_and_hash():
    s = with_faults(Scenario(), "servo-limp:rear_left@-0.3", "imu-dropout@t=2,for=1")
    doc = s.as_dict()
    assert [f["kind"] for f in doc["faults"]] == ["servo-limp", "imu-dropout"]
    assert Scenario().as_dict()["faults"] == []
    back = from_mapping(Scenario, {k: v for k, v in doc.items() if k not in ("time_limit", "physics")})
    assert back.faults == s.faults and hash(back) == hash(s)
    assert hash(s) != hash(Scenario())


def test_scenario_refuses_faults_it_cannot_apply():
    with pytest.raises(SettingsError, match="no control links"):
        with_faults(Scenario(rover="rocker-bogie"), "servo-limp:rear_left@-0.3")
    with pytest.raises(SettingsError, match="has no face: give fault triggers as a time"):
        with_faults(Scenario(terrain="rough"), "imu-dropout@-0.3,for=1")
    with_faults(Scenario(terrain="rough"), "imu-dropout@t=1,for=1")  # a time trigger is fine


def test_cli_refuses_a_bad_fault_before_running(capsys, tmp_path):
    code = main(["run", "--fault", "servo-limp:rear_left@-99", "--out", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err
    assert "--fault: servo-limp distance=-99.0 is out of range: allowed -10 to 10 m" in err
    assert "Traceback" not in err and not (tmp_path / "x").exists()


# ------------------------------------------------------------------ the loop
def _rollout(scenario, controller="pid", seed=0):
    ctrl = make(controller)
    loop = build_loop(scenario, ctrl.actuation, seed)
    obs = loop.reset(seed=seed, speed=scenario.speed)
    ctrl.reset(seed=seed)
    rows = []
    for _ in range(int(scenario.limit() * 50)):
        cmd = ctrl.act(obs)
        obs = loop.step(cmd)
        rows.append((obs, loop.sim.link_angles().copy(), loop.sim.link_torques().copy(), cmd, loop.sim.time))
    return loop, rows


def test_a_fault_that_never_fires_changes_nothing():
    a = run_episode(make("pid"), SHORT, 0)
    b = run_episode(make("pid"), with_faults(SHORT, "servo-limp:rear_left@t=500"), 0)
    for k in a.trace:
        if k != "ctrl_time":
            np.testing.assert_array_equal(a.trace[k], b.trace[k])
    assert b.metrics["fault_fired_s"] == "-"


def test_distance_trigger_fires_at_the_front_axle_from_ground_truth():
    ep = run_episode(make("pid"), with_faults(SHORT, "servo-limp:rear_left@-0.3"), 0)
    fired = float(ep.metrics["fault_fired_s"])
    face = RoverSim(SHORT.build_terrain()).faces()[0].x
    t, front = ep.trace["t"], ep.trace["front_axle_x"]
    # The loop evaluates the trigger at the start of a period, on the state the trace row of time t records.
    k = int(np.argmin(np.abs(t - fired)))
    assert front[k] >= face - 0.3 > front[k - 1]


def test_limp_servo_gives_no_torque_and_reset_restores_it():
    loop, rows = _rollout(with_faults(SHORT, "servo-limp:rear_left@t=0.5"))
    torques = np.array([r[2] for r in rows])
    t = np.array([r[4] for r in rows])
    assert np.all(torques[t > 0.54, 0] == 0.0)
    assert np.any(np.abs(torques[t < 0.5, 0]) > 1.0)
    assert loop.sim.link_faults[0] == "limp"
    loop.reset(seed=0)
    assert loop.sim.link_faults == ["", "", "", ""]
    assert loop.sim.model.actuator_gainprm[loop.sim._servo[0], 0] == loop.sim.physics.servo_kp


def test_stuck_servo_holds_its_angle_whatever_it_is_commanded():
    loop, rows = _rollout(with_faults(Scenario(step_height=0.32, time_limit=7.0), "servo-stuck:rear_left@t=4"))
    t = np.array([r[4] for r in rows])
    true = np.array([r[1] for r in rows])
    cmd = np.array([r[3] for r in rows])
    after = t > 4.05
    held = loop.sim._stuck[0]
    # Commanded over a wide range, the link stays near its held angle: within what its held servo
    # yields before it saturates (its torque limit over its P gain: 100 / 1100 rad = 5.2 deg) most of
    # the time, and never near the command's swing (the chain's load can push a saturated servo further).
    sim = loop.sim
    give = sim.physics.servo_torque_limit / sim.physics.servo_kp
    dev = np.abs(true[after, 0] - held)
    assert np.ptp(cmd[after, 0]) > 3 * give
    assert np.median(dev) < give
    assert np.max(dev) < 0.5 * np.ptp(cmd[after, 0])


def test_encoder_bias_is_on_what_the_controller_sees_only():
    _loop, rows = _rollout(with_faults(SHORT, "encoder-bias:front_right@t=0.5,bias=7"))
    for obs, true, _, _, t in rows:
        expect = np.zeros(4)
        if t > 0.51:
            expect[3] = math.radians(7)
        np.testing.assert_allclose(obs.link_angles - true, expect, atol=1e-12)


def test_imu_dropout_holds_the_estimate_and_ages_it():
    _, rows = _rollout(with_faults(SHORT, "imu-dropout@t=0.5,for=0.4"), controller="passive")
    during = [r[0] for r in rows if 0.54 < r[4] < 0.9]
    assert len({(o.pitch, o.roll, o.pitch_rate) for o in during}) == 1
    ages = [o.imu_age for o in during]
    assert ages == sorted(ages) and ages[-1] > 0.3
    assert all(r[0].imu_age == 0.0 for r in rows if r[4] > 0.94 or r[4] < 0.5)


def test_the_loop_reports_a_dropout_to_the_estimator_once() -> None:
    loop, _ = _rollout(with_faults(SHORT, "imu-dropout@t=0.5,for=0.4"), controller="passive")
    assert loop.estimator.gaps == 1
    clean, _ = _rollout(SHORT, controller="passive")
    assert clean.estimator.gaps == 0  # a fault-free run never takes a gap


def test_imu_dropout_keeps_the_noise_realisation():
    scen = dataclasses.replace(SHORT, imu_noise="bmi088")
    a = build_loop(scen, "passive", 0)
    b = build_loop(with_faults(scen, "imu-dropout@t=0.1,for=0.2"), "passive", 0)
    for loop in (a, b):
        loop.reset(seed=0, speed=0.7)
        for _ in range(25):
            loop.step(None)
    assert a.noise._rng.bit_generator.state == b.noise._rng.bit_generator.state


def test_imu_spike_shows_in_the_estimated_rate():
    _, rows = _rollout(with_faults(SHORT, "imu-spike@t=0.5,gyro=300"), controller="passive")
    rates = [abs(r[0].pitch_rate) for r in rows]
    times = [r[4] for r in rows]
    spike = max(r for r, t in zip(rates, times, strict=True) if 0.5 < t < 0.6)
    assert spike > math.radians(200)
    assert spike > 5 * max(r for r, t in zip(rates, times, strict=True) if t < 0.5)


def test_scan_blackout_hook_on_the_perception():
    sim = RoverSim(Scenario().build_terrain())
    p = TerrainPerception("lidar")
    p.reset(seed=0)
    original = p.spec
    p.update(sim, 0.0, 0.0, 0.0)
    assert len(p.last_points) > 10
    scan_blackout(p, True)
    scan_blackout(p, True)  # idempotent
    assert p.spec.dropout == 1.0 and p.spec.rays == original.rays
    p.update(sim, 0.0, 0.0, 0.2)
    assert len(p.last_points) == 0
    scan_blackout(p, False)
    assert p.spec is original


def test_loop_applies_scan_dropout_to_its_perception():
    scen = dataclasses.replace(SHORT, perception="lidar")
    loop = build_loop(with_faults(scen, "scan-dropout@t=0.1,for=0.2"), "passive", 0)
    loop.reset(seed=0, speed=0.7)
    seen = []
    for _ in range(20):
        loop.step(None)
        seen.append((loop.sim.time, loop.perception.spec.dropout))
    assert {d for t, d in seen if 0.14 < t < 0.3} == {1.0}
    assert {d for t, d in seen if t > 0.34} == {0.01}


def test_a_scan_dropout_ages_the_observations_scans_and_returns_reset_it():
    scen = dataclasses.replace(SHORT, perception="lidar")
    loop = build_loop(with_faults(scen, "scan-dropout@t=0.1,for=0.4"), "passive", 0)
    loop.reset(seed=0, speed=0.7)
    ages = []
    for _ in range(40):
        loop.step(None)
        ages.append((loop.sim.time, loop.observation().scan_age))
    assert max(a for t, a in ages if t < 0.1) <= 0.2  # scans arrive at the lidar's rate (plus its latency)
    assert max(a for t, a in ages) >= 0.35  # nothing reaches the map during the blackout
    assert max(a for t, a in ages if t > 0.75) <= 0.2  # and the first scan after it resets the age
    exact = build_loop(SHORT, "passive", 0)
    exact.reset(seed=0, speed=0.7)
    exact.step(None)
    assert exact.observation().scan_age == 0.0  # the exact map has no scans to age


def test_the_classical_controllers_cross_a_scan_dropout_where_the_springs_do():
    """A training world where the springs cross a 2 s blackout 1.5 m before the face and the PID once stalled: the
    gate judged the face on the map's fill (the near level carried past the last scan) and took the levelling
    springs, which stall on a 32 cm face; a gate that judges only on fresh scans takes the step manoeuvre."""
    proto = PROTOCOLS["field"]
    scen = dataclasses.replace(proto.scenario(Scenario()), faults=(parse_fault("scan-dropout@-1.5,for=2"),), seed=1002)
    world = proto.world(scen, 1002)
    passive = run_episode(make("passive"), world, 1002).metrics
    pid = run_episode(make("pid"), world, 1002).metrics
    assert passive["outcome"] == "crossed" and pid["outcome"] == "crossed", (passive, pid)
    assert pid["peak_pitch_deg"] < passive["peak_pitch_deg"] - 2.0


# ------------------------------------------------------------------ controllers
def _obs(**kw):
    base = dict(t=1.0, pitch=0.05, roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=0.5, obstacle_height=0.32)
    base.update(kw)
    return Observation(**base)


@pytest.mark.parametrize("name", ["pid", "mpc", "sac"])
def test_no_controller_returns_a_non_finite_command(name):
    ctrl = make(name)
    ctrl.reset(seed=0)
    ctrl.act(_obs())
    for bad in (
        _obs(t=1.02, pitch=math.nan),
        _obs(t=1.04, pitch_rate=math.inf, roll=math.nan),
        _obs(t=1.06, link_angles=np.array([math.nan, 0.0, 0.0, 0.0])),
    ):
        cmd = ctrl.act(bad)
        assert cmd is not None and np.all(np.isfinite(cmd))
    assert ctrl.monitor.detected


def test_pid_freezes_its_feedback_on_a_stale_imu():
    outs = []
    for pitch in (0.2, -0.2):
        ctrl = make("pid")
        ctrl.reset(seed=0)
        ctrl.act(_obs(t=1.0))
        outs.append(ctrl.act(_obs(t=1.02, pitch=pitch, imu_age=0.02)))
    np.testing.assert_array_equal(outs[0], outs[1])
    fresh = []
    for pitch in (0.2, -0.2):  # the same without the stale flag: the feedback acts
        ctrl = make("pid")
        ctrl.reset(seed=0)
        ctrl.act(_obs(t=1.0))
        fresh.append(ctrl.act(_obs(t=1.02, pitch=pitch)))
    assert not np.array_equal(fresh[0], fresh[1])


def test_monitor_flags_a_link_that_does_not_follow_and_holds_it():
    mon = FaultMonitor()
    cmd = np.array([0.3, 0.3, 0.0, 0.0])
    t = 0.0
    for _ in range(40):
        # Link 0 stays at 0 while commanded to 0.3 rad (17 deg); the others follow.
        mon.observe(_obs(t=t, link_angles=np.array([0.0, 0.3, 0.0, 0.0])))
        out = mon.command(cmd, _obs(t=t))
        t += 0.02
    assert [w for _, w in mon.events] == ["rear_left link stuck"]
    assert 0.3 <= mon.events[0][0] <= 0.4  # 10 deg for 0.3 s, after the modelled lag
    assert out[0] == 0.0 and out[1] == 0.3


@pytest.mark.parametrize("name", ["pid", "mpc"])
def test_no_false_alarm_on_a_fault_free_training_run(name):
    ctrl = make(name)
    run_episode(ctrl, Scenario(step_height=0.29), 1000)  # a training height and seed
    assert ctrl.monitor.events == []


def test_a_moving_link_is_reported_but_not_held():
    mon = FaultMonitor()
    cmd = np.zeros(4)
    t = 0.0
    for n in range(40):
        # Link 0 swings away from its command (0) by 0.5 deg per step, like a limp link.
        mon.observe(_obs(t=t, link_angles=np.array([0.2 + 0.009 * n, 0.0, 0.0, 0.0])))
        out = mon.command(cmd, _obs(t=t))
        t += 0.02
    assert [w for _, w in mon.events] == ["rear_left link not following"]
    assert mon.held == {} and out[0] == 0.0


def test_pid_detects_a_limp_rear_servo_and_crosses():
    ctrl = make("pid")
    ep = run_episode(ctrl, with_faults(Scenario(), "servo-limp:rear_left@-0.3"), 1000)
    assert ep.metrics["detected"].startswith("rear_left link not following at")
    assert ep.metrics["outcome"] in ("crossed", "stalled", "flipped", "overturned", "timeout")


# ------------------------------------------------------------------ the suite
def test_faults_suite_names_every_outcome_and_catches_errors():
    faults = ("none", "imu-dropout@t=0.5,for=0.5", "servo-limp:front_left@t=0.5", "scan-dropout@-1.5,for=2")
    cells = run_faults_suite(SHORT, ["passive", "pid"], 1, faults=faults)
    assert len(cells) == 2 * 3  # scan-dropout is listed but not run
    for c in cells:
        assert c.episodes == 1 and c.nonfinite == 0 and not c.errors
    text = markdown(cells, faults)
    assert "| scan-dropout@-1.5,for=2 | - | not run: no scan under the exact map" in text
    assert "detected 1/1" in text  # the PID notices its dropout
    bad = fault_job(Job("no-such-controller", SHORT, 0))
    assert bad.metrics["outcome"] == "error" and "no-such-controller" in bad.metrics["error"]


def test_run_json_records_the_faults(capsys):
    code = main(
        [
            "run",
            "--controller",
            "pid",
            "--episodes",
            "1",
            "--format",
            "json",
            "--no-floor",
            "--step-height",
            "0.1",
            "--fault",
            "imu-dropout@t=1,for=0.5",
            "--fault",
            "encoder-bias:rear_left@t=2,bias=12",
        ]
    )
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert [f["kind"] for f in doc["scenario"]["faults"]] == ["imu-dropout", "encoder-bias"]
    assert isinstance(doc["scenario"]["faults"][0], dict) and Fault(**doc["scenario"]["faults"][0])


def test_monitor_off_detects_nothing_but_still_guards_commands():
    ctrl = make("pid", monitor=False)
    ep = run_episode(ctrl, with_faults(SHORT, "imu-dropout@t=0.5,for=0.5"), 0)
    assert ep.metrics["detected"] == ""
    ctrl.reset(seed=0)
    assert np.all(np.isfinite(ctrl.act(_obs(distance=math.nan))))


# ------------------------------------------------------------------ the fallback (issue 25)
FIELD = PROTOCOLS["field"]
STALLED_BEFORE = [("servo-stuck:front_left@-0.3", 1), ("servo-stuck:rear_left@-0.3", 2)]
"""Field test worlds on which both the PID and the MPC stalled with this fault before the spring fallback
(``python benchmarks/faults.py --episodes`` on the code before it; the passive crosses both)."""


def field_world(spec, seed):
    """The faults suite's field-protocol world of ``seed`` with one fault (``none``: without)."""
    base = FIELD.scenario(Scenario())
    return FIELD.world(dataclasses.replace(base, faults=() if spec == "none" else parse_faults([spec])), seed)


def test_spring_command_makes_the_servo_a_passive_spring():
    mon = FaultMonitor()
    s = mon.settings
    q = np.radians([6.0, -4.0, 9.0, 3.0])
    dq = np.array([0.4, -1.1, 0.2, 0.9])
    mon.spring_rest = np.radians([0.0, 0.0, 0.0, 5.0])
    c = mon.spring_command(_obs(link_angles=q, link_rates=dq))
    # What the servo gives, kp (c - q) - kd dq, is the spring's k (rest - q) - b dq.
    np.testing.assert_allclose(
        s.servo_kp * (c - q) - s.servo_kd * dq, s.spring_rate * (mon.spring_rest - q) - s.spring_damping * dq
    )
    assert (s.spring_rate, s.spring_damping) == (50.0, 5.0)  # the passive rover's (PhysicsSettings)


def test_spring_rest_recentres_the_partner_only_when_the_middle_wheel_is_carried_low():
    fb = shipped_fivebar()
    at_rest = float(middle_lift(fb, 0.0, 0.0))
    # A front link held swung back (+12 deg, where the PID has it 0.3 m before the face) carries the middle
    # wheel 5 cm low: the rear spring's rest moves to put it back.
    assert float(middle_lift(fb, math.radians(12), 0.0)) < at_rest - 0.04
    rest = spring_rest(2, math.radians(12))
    assert rest[[1, 2, 3]].tolist() == [0.0, 0.0, 0.0] and 10.0 < math.degrees(rest[0]) < 15.0
    assert float(middle_lift(fb, math.radians(12), rest[0])) >= at_rest
    # A rear link held swung back lifts the middle wheel already: every spring rests at 0, as the passive's.
    assert float(middle_lift(fb, 0.0, math.radians(20))) > at_rest
    assert spring_rest(0, math.radians(20)).tolist() == [0.0] * 4


def test_monitor_measures_and_removes_an_encoder_step():
    mon = FaultMonitor()
    cmd = np.array([0.1, 0.1, 0.0, 0.0])
    true = cmd.copy()
    t = 0.0
    for n in range(40):
        # The links follow their command; from step 10 rear_left's encoder reads 12 deg more.
        seen = true + (np.radians([12.0, 0, 0, 0]) if n >= 10 else 0.0)
        obs = _obs(t=t, link_angles=seen, link_rates=np.zeros(4))
        mon.observe(obs)
        clean = mon.clean(obs)
        mon.command(cmd, obs)
        t += 0.02
    assert [w for _, w in mon.events] == ["rear_left encoder step +12.0 deg"]
    assert abs(mon.events[0][0] - 0.2) < 1e-9  # the first reading after the step
    np.testing.assert_allclose(clean.link_angles, true, atol=1e-12)
    assert mon.held == {} and not mon.springs


def test_a_held_link_that_swings_is_released():
    mon = FaultMonitor()
    cmd = np.array([0.3, 0.0, 0.0, 0.0])
    t = 0.0
    for n in range(60):
        # rear_left rests at 0 while commanded 0.3 rad (held, springs on), then swings away as a limp link does.
        angle = 0.0 if n < 30 else 0.01 * (n - 30)
        mon.observe(_obs(t=t, link_angles=np.array([angle, 0.0, 0.0, 0.0]), link_rates=np.zeros(4)))
        if n == 29:
            assert mon.held == {0: 0.0} and mon.springs
        mon.command(cmd, _obs(t=t))
        t += 0.02
    assert [w for _, w in mon.events] == ["rear_left link stuck", "rear_left link moving: not stuck"]
    assert mon.held == {} and not mon.springs


@pytest.mark.parametrize("name", ["pid", "mpc"])
def test_no_false_alarm_on_a_fault_free_field_training_world(name):
    ctrl = make(name)
    run_episode(ctrl, field_world("none", 1001), 1001)  # a training world
    assert ctrl.monitor.events == [] and not ctrl.monitor.springs


@pytest.mark.parametrize(("spec", "seed"), STALLED_BEFORE)
@pytest.mark.parametrize("name", ["pid", "mpc"])
def test_a_stuck_link_no_longer_stalls_the_active_controllers(name, spec, seed):
    # Test worlds on which both the PID and the MPC stalled before the spring fallback (and the passive
    # crosses): a stuck link now turns the other three into the passive rover's springs.
    ctrl = make(name)
    ep = run_episode(ctrl, field_world(spec, seed), seed)
    assert ep.metrics["outcome"] == "crossed", ep.metrics["failure"]
    assert "link stuck" in ep.metrics["detected"] and ctrl.monitor.springs


def test_the_mpc_crosses_a_biased_encoder_it_stalled_on():
    # Test world 1: before the encoder-step check the MPC flagged the biased link as stuck 0.3 s after the
    # fault, held it 12 deg off, and stalled (benchmarks/faults.py --episodes on the code before).
    ctrl = make("mpc")
    ep = run_episode(ctrl, field_world("encoder-bias:rear_left@-0.3,bias=12", 1), 1)
    assert ep.metrics["outcome"] == "crossed", ep.metrics["failure"]
    found = re.match(r"rear_left encoder step \+(\d+\.\d) deg at", ep.metrics["detected"])
    assert found and abs(float(found.group(1)) - 12.0) <= 0.3, ep.metrics["detected"]  # the 12 deg bias, measured


def test_the_monitor_finds_an_imu_spike_implausible_and_freezes_the_pid():
    # A 300 deg/s spike for one control period: no sample is missing, so only the rate check can see it.
    scen = with_faults(SHORT, "imu-spike@t=0.5,for=0.02,gyro=300")
    ctrl = make("pid")
    loop = build_loop(scen, ctrl.actuation, 0)
    obs = loop.reset(seed=0, speed=scen.speed)
    ctrl.reset(seed=0)
    rows = []
    for _ in range(50):
        cmd = ctrl.act(obs)
        rows.append((obs.t, ctrl.monitor.imu_trusted, ctrl._vp))
        obs = loop.step(cmd)
    fired = loop.schedule.fired[0]
    assert fired is not None
    events = [(t, w) for t, w in ctrl.monitor.events]
    assert [w for _, w in events] == ["implausible imu"]
    assert 0.0 < events[0][0] - fired <= 0.04  # the next observation (README: detected at the fire + 0.02 s)
    frozen = [vp for t, trusted, vp in rows if fired < t < fired + 0.4]
    assert all(not trusted for t, trusted, _ in rows if fired < t < fired + 0.4)
    assert len(frozen) >= 15 and len(set(frozen)) == 1  # the feedback holds its last trusted value
