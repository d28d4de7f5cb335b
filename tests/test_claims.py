"""The claims of README.md and docs/ about the classical controllers and the floor, pinned (fast: seconds).

Each test here was checked against a mutation of the code it guards (a PID pitch
gain of the wrong sign, an MPC whose pitch model is zeroed, a floor scaled by 0.9,
a terminal weight without its linear term): each mutation fails at least one test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from suspension.analysis.floor import floor_deg
from suspension.controllers import make
from suspension.controllers.base import Observation
from suspension.controllers.mpc import QP, KinematicModel, MPCSettings, Stages, lqr_terminal, make_mpc
from suspension.evaluation.harness import run_episode
from suspension.sim.kinematics import casadi_pose, shipped_fivebar
from suspension.sim.posture import PLAN_TOLERANCE, PlanBuild, shipped_posture_plan
from suspension.sim.scene import WHEEL_RADIUS
from suspension.task.scenario import Scenario

FLAT = np.full(6, WHEEL_RADIUS)


def _tilted(pitch_deg: float) -> Observation:
    return Observation(
        t=0.0,
        pitch=math.radians(pitch_deg),
        roll=0.0,
        pitch_rate=0.0,
        roll_rate=0.0,
        distance=50.0,
        obstacle_height=0.0,
    )


def test_mpc_leans_against_the_measured_pitch() -> None:
    """On flat ground, 5 deg nose up against 5 deg nose down: the MPC's commands must differ by a nose-down lean.

    (The difference, not each command: its contact term pulls both towards the same pose.) A pitch weight
    and mismatch fade set here, not the tuned ones: this checks that the pitch model drives the plan (the gate
    off: with no face ahead the shipped MPC hands over to the levelling springs).
    """
    from suspension.controllers.terrain_mode import TerrainSettings

    model = KinematicModel()
    pitch = {}
    for sign in (1.0, -1.0):
        ctrl = make_mpc(reference="rest", q_pitch=1000.0, bias_decay=1.0, terrain=TerrainSettings(gate=False))
        u = None
        for _ in range(5):  # a few steps: the rate limit needs them
            u = ctrl.act(_tilted(5.0 * sign))
        assert u is not None
        pitch[sign], _ = model.attitude(u, FLAT)
    assert pitch[1.0] - pitch[-1.0] < -math.radians(0.2), {k: math.degrees(v) for k, v in pitch.items()}


def test_floor_values_are_pinned() -> None:
    assert floor_deg(0.32) == pytest.approx(14.61, abs=0.01)
    assert floor_deg(0.25) == pytest.approx(10.92, abs=0.01)


def test_mpc_below_pid_below_passive_on_the_papers_step() -> None:
    peaks = {n: run_episode(make(n), Scenario(step_height=0.32), 0).metrics for n in ("passive", "pid", "mpc")}
    assert all(m["success"] for m in peaks.values())
    p = {n: m["peak_pitch_deg"] for n, m in peaks.items()}
    assert p["mpc"] <= p["pid"] < p["passive"], p
    assert p["pid"] == pytest.approx(14.69, abs=0.05), p  # the PID's figure on seed 0 (README, baseline)
    assert p["mpc"] >= floor_deg(0.32) - 0.05, p  # the floor bounds every controller that keeps its wheels down


def test_posture_plan_stays_within_the_floor_and_moves_smoothly() -> None:
    plan = shipped_posture_plan(320)
    assert math.degrees(plan.floor) == pytest.approx(floor_deg(0.32), abs=1e-9)
    assert np.all(np.abs(plan.pitch) <= plan.floor + PLAN_TOLERANCE + 1e-12)
    steps = np.hypot(np.diff(plan.theta_front), np.diff(plan.theta_rear))
    # The floor's own pointwise argmin jumps by up to 74 deg between path points; the plan by a few.
    assert math.degrees(steps.max()) < 8.0
    assert np.all(np.diff(plan.progress) > 0.0)


def test_search_poses_put_every_wheel_on_its_surface() -> None:
    """Each pose the least-pitch search returns, posed by the five-bar and pitched by its angle, has the climbing
    wheel at its point and the other two on their own surfaces (the closed form without trigonometry checked
    against the kinematics themselves)."""
    from suspension.sim.posture import FloorSolver, climb_path

    fs = FloorSolver()
    fb = fs.fivebar
    for height in (0.12, 0.32):
        path = climb_path(height, 6, WHEEL_RADIUS)
        for wheel in range(3):
            for x, z in path:
                pitch, tf, tr = fs.crossings(wheel, (float(x), float(z)), height)
                assert pitch.size > 0
                w = fb.pose(tf, tr).wheels  # (n, 3, 2) chassis frame: front, middle, rear
                v = w - w[:, wheel : wheel + 1, :]
                s, c = np.sin(pitch)[:, None], np.cos(pitch)[:, None]
                xs = x + v[..., 0] * c - v[..., 1] * s
                zs = z + v[..., 0] * s + v[..., 1] * c
                for k in range(3):
                    if k == wheel:
                        continue
                    on_top = k < wheel  # the wheels ahead of the climbing one are on top
                    want = height + WHEEL_RADIUS if on_top else WHEEL_RADIUS
                    # The farther wheel is exact, the nearer one within the grid's interpolation (0.41 deg).
                    assert np.max(np.abs(zs[:, k] - want)) < 2e-3, (height, wheel, k)
                    assert np.all(xs[:, k] >= -1e-3) if on_top else np.all(xs[:, k] <= -WHEEL_RADIUS + 1e-3)


def test_mpc_reference_is_its_own_plan() -> None:
    ctrl = make_mpc(monitor=False)  # the frozen observation below would read as stuck links
    assert ctrl.settings.reference == "plan" and ctrl._schedule is None  # no dependency on pid.yaml
    obs = Observation(t=0.0, pitch=0.0, roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=0.3, obstacle_height=0.32)
    ctrl.act(obs)
    # The plan is built a climb point per period: until it is handed over the reference is the rest pose.
    np.testing.assert_array_equal(ctrl.reference(obs), ctrl.u_rest)
    for _ in range(PlanBuild.CALLS - 1):
        ctrl.act(obs)
    ref = ctrl.reference(obs)
    plan = shipped_posture_plan(320)
    y = np.clip((ctrl._lam - WHEEL_RADIUS) / 0.32, 0.0, 1.0)
    front, rear = plan.at(y[:, :3].sum(axis=1))
    np.testing.assert_allclose(ref[:, 2], front)
    np.testing.assert_allclose(ref[:, 0], rear)
    assert np.ptp(ref[:, 2]) > 0.1  # the front wheel's lift is in the preview: the reference moves


def test_casadi_kinematics_and_jacobians_match_numpy() -> None:
    import casadi as ca

    fb = shipped_fivebar()
    tf, tr = ca.SX.sym("tf"), ca.SX.sym("tr")
    wheels, bd = casadi_pose(fb, tf, tr)
    z = wheels[:, 1]
    f = ca.Function("f", [tf, tr], [wheels, bd, ca.jacobian(z, ca.vertcat(tf, tr))])
    rng = np.random.default_rng(3)
    eps = 1e-6
    for a, b in rng.uniform(-0.5, 0.5, (5, 2)):
        w, d, jac = (np.asarray(v) for v in f(a, b))
        pose = fb.pose(a, b)
        np.testing.assert_allclose(w, pose.wheels, atol=1e-12)
        assert np.asarray(d).item() == pytest.approx(float(np.linalg.norm(pose.D - pose.B)), abs=1e-12)
        fd = np.stack(
            [
                (fb.pose(a + eps, b).wheels[:, 1] - fb.pose(a - eps, b).wheels[:, 1]) / (2 * eps),
                (fb.pose(a, b + eps).wheels[:, 1] - fb.pose(a, b - eps).wheels[:, 1]) / (2 * eps),
            ],
            axis=1,
        )
        np.testing.assert_allclose(jac, fd, atol=1e-7)


def test_mpc_stage_model_predicts_the_kinematics() -> None:
    """The compiled linear model's pitch at the linearisation point equals the kinematic attitude."""
    ctrl = make_mpc()
    obs = Observation(t=0.0, pitch=0.0, roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=50.0, obstacle_height=0.0)
    ctrl.act(obs)
    u = np.radians([10.0, -5.0, 20.0, 15.0])
    pitch, roll = ctrl.model.attitude(u, FLAT)
    now = dataclasses.replace(obs, link_angles=u, pitch=pitch, roll=roll)  # measured = modelled: no bias
    st = ctrl.stages(now, np.repeat(u[None], ctrl.settings.horizon, axis=0))
    assert st.a_pitch[3] + st.J_pitch[3] @ u == pytest.approx(pitch, abs=1e-12)
    assert st.a_roll[3] + st.J_roll[3] @ u == pytest.approx(roll, abs=1e-12)
    assert np.max(np.abs(st.J_pitch)) > 0.05  # the pitch model is there


def test_terminal_weight_is_centred_on_the_stage_target() -> None:
    """A one-stage horizon whose stage target is already held: the terminal weight must not move it."""
    s = MPCSettings(
        horizon=1, dt=0.02, rate_limit=100.0, eps_abs=1e-10, eps_rel=1e-10, max_iter=100000, solver="clarabel"
    )
    rng = np.random.default_rng(1)
    jp = rng.normal(0.0, 0.5, (1, 4))
    u_star = np.radians([5.0, 5.0, -8.0, -8.0])
    st = Stages(
        a_pitch=-(jp @ u_star),
        J_pitch=jp,
        a_roll=np.zeros(1),
        J_roll=np.zeros((1, 4)),
        a_contact=np.zeros((1, 6)),
        J_contact=np.zeros((1, 6, 4)),
        reach_J=np.zeros((1, 2, 4)),
        reach_lo=np.full((1, 2), -1.0),
        reach_hi=np.full((1, 2), 1.0),
    )
    Q = s.q_pitch * jp.T @ jp + s.r_effort * np.eye(4)
    qp = QP(s)
    sol, _ = qp.solve(qp.build(st, u_star, u_star, lqr_terminal(Q, s.r_rate)), None)
    assert sol is not None
    np.testing.assert_allclose(sol, u_star, atol=1e-6)


def test_terminal_weight_general_case_is_dlqr() -> None:
    from control import dlqr

    rng = np.random.default_rng(2)
    X = rng.normal(size=(4, 4))
    Q = X @ X.T + np.eye(4)
    A = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    _, P, _ = dlqr(A, np.eye(4), Q, 2.0 * np.eye(4))
    np.testing.assert_allclose(lqr_terminal(Q, 2.0, A=A), P, rtol=1e-9)
    # And the identity model's closed form is the same Riccati solution.
    _, P_i, _ = dlqr(np.eye(4), np.eye(4), Q, 2.0 * np.eye(4))
    np.testing.assert_allclose(lqr_terminal(Q, 2.0), P_i, rtol=1e-8)
