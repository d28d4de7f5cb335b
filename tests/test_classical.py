"""PID, MPC and the quasi-static floor: analytic checks, constraints, crossings."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from control import dlqr

from suspension.analysis.floor import FloorSolver, brute_force_min_pitch, climb_path, floor_deg
from suspension.controllers import make
from suspension.controllers.base import LINK_LIMIT, Observation
from suspension.controllers.mpc import QP, MPCController, MPCSettings, Stages, lqr_terminal, make_mpc
from suspension.controllers.pid import PIDSettings
from suspension.evaluation.harness import run_episode
from suspension.settings import SettingsError
from suspension.task.scenario import Scenario

# ------------------------------------------------------------------ MPC = LQR


def _constant_stages(n: int, rng: np.random.Generator) -> Stages:
    """A horizon with no preview: the same sensitivities every stage, nothing to track (a = 0)."""
    return Stages(
        a_pitch=np.zeros(n),
        J_pitch=np.repeat(rng.normal(0.0, 0.3, (1, 4)), n, axis=0),
        a_roll=np.zeros(n),
        J_roll=np.repeat(rng.normal(0.0, 0.3, (1, 4)), n, axis=0),
        a_contact=np.zeros((n, 6)),
        J_contact=np.repeat(rng.normal(0.0, 0.05, (1, 6, 4)), n, axis=0),
        reach_J=np.zeros((n, 2, 4)),
        reach_lo=np.full((n, 2), -1.0),
        reach_hi=np.full((n, 2), 1.0),
    )


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_unconstrained_mpc_without_preview_is_lqr(solver: str) -> None:
    s = MPCSettings(horizon=8, dt=0.02, solver=solver, rate_limit=100.0, eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)
    rng = np.random.default_rng(4)
    st = _constant_stages(s.horizon, rng)
    jp, jr, jc = st.J_pitch[0], st.J_roll[0], st.J_contact[0]
    Q = s.q_pitch * np.outer(jp, jp) + s.q_roll * np.outer(jr, jr) + s.q_contact * jc.T @ jc + s.r_effort * np.eye(4)
    Q = 0.5 * (Q + Q.T)  # exact symmetry for python-control
    K, P, _ = dlqr(np.eye(4), np.eye(4), Q, s.r_rate * np.eye(4))
    np.testing.assert_allclose(lqr_terminal(Q, s.r_rate), P, rtol=1e-8)
    u0 = np.radians([3.0, -2.0, 1.5, 4.0])  # small: no bound is active
    qp = QP(s)
    sol, _ = qp.solve(qp.build(st, u0, np.zeros(4), lqr_terminal(Q, s.r_rate)), None)
    assert sol is not None
    np.testing.assert_allclose(sol[:4] - u0, -K @ u0, atol=1e-6)
    # Not a tautology: a one-step horizon without the Riccati terminal weight gives a different first move.
    s1 = dataclasses.replace(s, horizon=1)
    qp1 = QP(s1)
    sol_short, _ = qp1.solve(qp1.build(_constant_stages(1, np.random.default_rng(4)), u0, np.zeros(4), None), None)
    assert sol_short is not None
    assert np.max(np.abs((sol_short[:4] - u0) - (-K @ u0))) > 1e-4


def test_mpc_respects_every_constraint_on_every_step() -> None:
    """Link limits and reachability on every step; the QP's rate limit on every step the QP ran.

    (The levelling springs before the face follow the links as the springs would, at the servo's pace.)
    """
    ctrl = make("mpc")
    assert isinstance(ctrl, MPCController)
    modes: list[str] = []
    act = ctrl.act

    def logged(obs: Observation) -> np.ndarray:
        out = act(obs)
        modes.append(ctrl.mode)
        return out

    ctrl.act = logged  # type: ignore[method-assign]
    ep = run_episode(ctrl, Scenario(), 0)
    tr = ep.trace
    cmd = np.stack([tr["cmd_rl"], tr["cmd_rr"], tr["cmd_fl"], tr["cmd_fr"]], axis=1)
    active = np.any(cmd != 0.0, axis=1)
    assert active.sum() > 100
    assert np.all(np.abs(cmd) <= LINK_LIMIT + 1e-9)
    step = ctrl.settings.rate_limit * ctrl.settings.dt
    qp = np.array([m == "qp" for m in modes[: len(cmd)]])
    assert qp.sum() > 100  # the QP runs over the step
    both = qp[1:] & qp[:-1]
    assert np.all(np.abs(np.diff(cmd, axis=0))[both] <= step + 1e-9)
    fb = ctrl.model.fivebar
    for front, rear in ((2, 0), (3, 1)):
        assert np.all(fb.reachable(cmd[:, front], cmd[:, rear], LINK_LIMIT))


def test_mpc_solvers_are_selectable_and_agree_roughly() -> None:
    obs = Observation(t=0.0, pitch=0.02, roll=-0.01, pitch_rate=0.0, roll_rate=0.0, distance=0.9, obstacle_height=0.32)
    moves = {}
    for solver in ("osqp", "clarabel", "daqp"):
        ctrl = make_mpc(solver=solver, max_iter=20000, eps_abs=1e-7, eps_rel=1e-7)
        moves[solver] = ctrl.act(obs)
        assert ctrl.fallbacks == 0
    np.testing.assert_allclose(moves["clarabel"], moves["daqp"], atol=1e-4)
    np.testing.assert_allclose(moves["osqp"], moves["clarabel"], atol=2e-3)


def test_mpc_bad_settings_are_clear_errors() -> None:
    with pytest.raises(SettingsError, match=r"solver='nope'"):
        MPCSettings(solver="nope")
    with pytest.raises(SettingsError, match=r"horizon=0 is out of range"):
        MPCSettings(horizon=0)
    with pytest.raises(TypeError, match="unknown MPC option"):
        make_mpc(horizn=10)


def test_mpc_preview_reaches_the_start_of_the_planned_lift() -> None:
    # At the default speed the preview must see a face before a wheel reaches the start of its planned
    # lift (a wheel radius plus the ramp ahead of the face), or the plan would start the lift late.
    from suspension.sim.physics import PhysicsSettings
    from suspension.sim.scene import WHEEL_RADIUS

    s = MPCSettings.load()
    assert s.dt is None  # the model step is the control period the loop hands over
    preview_m = s.horizon * PhysicsSettings().control_dt * Scenario().speed
    assert preview_m >= WHEEL_RADIUS + s.ramp_length


# ------------------------------------------------------------------ PID


def test_pid_settings_validate() -> None:
    with pytest.raises(SettingsError, match=r"kp=-1.0 is out of range"):
        PIDSettings(kp=-1.0)
    with pytest.raises(SettingsError, match="knot distances must increase"):
        PIDSettings(ff_distance=(1.0, 0.0), ff_front_deg=(0.0, 0.0), ff_rear_deg=(0.0, 0.0))


def test_pid_levels_a_tilted_chassis_on_flat_ground() -> None:
    """The PID's law (the gate off), pitch nose-up must move the front links against the rear ones to lower the nose."""
    from suspension.controllers.pid import PIDController

    shipped = PIDSettings.load()
    pid = PIDController(settings=dataclasses.replace(shipped, terrain=dataclasses.replace(shipped.terrain, gate=False)))
    obs = Observation(
        t=0.0, pitch=math.radians(5.0), roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=50.0, obstacle_height=0.0
    )
    up = pid.act(obs)
    pid.reset()
    down = pid.act(dataclasses.replace(obs, pitch=-obs.pitch))
    assert up is not None and down is not None
    np.testing.assert_allclose(up, -down, atol=1e-12)
    assert np.all(np.abs(up) <= LINK_LIMIT)
    assert up[2] * up[0] < 0.0  # front and rear links move against each other
    # Front up-angle against rear down-angle lowers the nose (pid.py's docstring, Signs).
    assert up[2] > 0.0 > up[0] and up[3] > 0.0 > up[1]


# Roll at 3 deg: the roll loop leaves the terrain settings' 1.5 deg deadband alone (an IMU mount's error).
@pytest.mark.parametrize("axis, mount", [("pitch", (2.0, 0.0)), ("pitch", (-2.0, 0.0)), ("roll", (0.0, 3.0))])
def test_pid_attitude_feedback_levels_what_it_measures(axis: str, mount: tuple[float, float]) -> None:
    """An IMU mount tilted on flat ground: the shipped loops move the estimated attitude towards zero.

    Without feedback the estimate sits at the mount's tilt; a loop of the wrong sign runs it further
    away (the pitch and roll mixes shipped before the sign fix did: +2 deg became +2.3 deg, -2 deg
    became -5.3 deg). The estimate, not the true attitude, is what a loop can level: a biased sensor
    makes a correct loop tilt the real chassis by the bias, which is how the sign shows.
    """
    from suspension.controllers.pid import PIDController

    scenario = Scenario(step_height=0.0, imu_mount_deg=mount, imu_noise="ideal")
    tilt = mount[0] if axis == "pitch" else mount[1]

    def settled(settings: PIDSettings) -> float:
        tr = run_episode(PIDController(settings=settings), scenario, 0).trace
        return math.degrees(float(np.mean(tr[f"{axis}_est"][len(tr["t"]) // 2 :])))

    loaded = PIDSettings.load()
    # The PID's own law everywhere (the gate off; on flat ground it would hand over to the levelling springs).
    shipped = dataclasses.replace(loaded, terrain=dataclasses.replace(loaded.terrain, gate=False))
    off = dataclasses.replace(shipped, kp=0.0, ki=0.0, kd=0.0, roll_kp=0.0, roll_ki=0.0, roll_kd=0.0)
    without, with_loop = settled(off), settled(shipped)
    assert abs(without - tilt) < 0.2  # no feedback: the estimate shows the mount's tilt
    assert tilt * (without - with_loop) > 0.15, f"{axis} loop moved the estimate from {without:.2f} to {with_loop:.2f}"


# ------------------------------------------------------------------ the floor


def test_floor_agrees_with_brute_force_on_a_small_case() -> None:
    h = 0.2
    solver = FloorSolver(grid=121)
    path = climb_path(h, 6)
    checked = 0
    for wheel in (1, 2):
        for p in path[1:-1:2]:
            fast = solver.min_pitch(wheel, (float(p[0]), float(p[1])), h).pitch_deg
            slow = brute_force_min_pitch(wheel, (float(p[0]), float(p[1])), h, grid=61, pitch_grid=801)
            assert math.isfinite(fast) and math.isfinite(slow)
            # The brute force accepts wheels within 4 mm of their surfaces, so it can only find less pitch.
            assert slow <= fast + 0.1
            assert fast - slow < 0.8
            checked += 1
    assert checked >= 4


def test_floor_grows_with_height_and_is_zero_on_flat_ground() -> None:
    assert floor_deg(0.0) == 0.0
    values = [floor_deg(h) for h in (0.2, 0.25, 0.32)]
    assert values == sorted(values) and values[0] > 1.0
    with pytest.raises(ValueError, match="out of range"):
        floor_deg(-0.1)


def test_floor_is_a_lower_bound_for_passive() -> None:
    m = run_episode(make("passive"), Scenario(), 0).metrics
    assert m["peak_pitch_deg"] >= floor_deg(0.32) - 0.5


# ------------------------------------------------------------------ crossings


@pytest.mark.parametrize("name", ["pid", "mpc"])
@pytest.mark.parametrize("height", [0.25, 0.28, 0.32])
def test_classical_controllers_cross(name: str, height: float) -> None:
    m = run_episode(make(name), Scenario(step_height=height), 0).metrics
    assert m["success"], f"{name} did not cross {height} m"
    assert m["peak_pitch_deg"] < 20.0


def test_mpc_schedule_reference_follows_the_pid_pose_schedule() -> None:
    from suspension.controllers.pid import PIDController

    ctrl = make_mpc(reference="schedule")
    obs = Observation(t=0.0, pitch=0.0, roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=0.7, obstacle_height=0.32)
    ctrl.act(obs)  # binds the model step to obs.dt
    ref = ctrl.reference(obs)
    assert ref.shape == (ctrl.settings.horizon, 4)
    pid = PIDController()
    d5 = obs.distance - obs.speed * ctrl.settings.dt * 5
    front, rear = pid.feedforward(d5, 0.32)
    np.testing.assert_allclose(ref[4], [rear, rear, front, front])
    assert np.any(np.abs(ref) > 0.1)
    flat = dataclasses.replace(obs, distance=50.0, obstacle_height=0.0)
    np.testing.assert_array_equal(ctrl.reference(flat), 0.0)
    assert not np.any(make_mpc(reference="rest").reference(obs))


def test_tuning_cli_refuses_bad_files_before_searching(tmp_path, capsys) -> None:
    from suspension.training.tuning import main as tune_main

    with pytest.raises(SystemExit) as exc:
        tune_main(["mpc", "--budget", "0", "--start", str(tmp_path / "missing.yaml")])
    assert exc.value.code == 2 and "missing.yaml" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        tune_main(["pid", "--heights", "0.4"])
    assert "0.4 is out of range" in capsys.readouterr().err


def test_tuning_cli_keeps_to_the_train_split(tmp_path, capsys) -> None:
    from suspension.training.tuning import main as tune_main

    for bad in ("999", "10000"):
        with pytest.raises(SystemExit) as exc:
            tune_main(["pid", "--protocol", "field", "--train-seeds", bad, "--study", str(tmp_path / "s.db")])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and f"--train-seeds value {bad}" in err and "train seeds 1000-9999" in err
    with pytest.raises(SystemExit) as exc:
        tune_main(["pid", "--protocol", "nope"])
    assert exc.value.code == 2 and "'nope'" in capsys.readouterr().err
    assert not (tmp_path / "s.db").exists()  # nothing written before the input is valid


def test_tuning_set_fixes_untuned_settings_and_refuses_tuned_ones(tmp_path, capsys) -> None:
    from suspension.training.tuning import _parse_set
    from suspension.training.tuning import main as tune_main

    base = MPCSettings.load()
    assert _parse_set(["horizon=25", "solver=daqp"], base) == {"horizon": 25, "solver": "daqp"}
    for bad, why in (("q_pitch=1", "the search moves it"), ("nope=1", "unknown setting"), ("horizon", "KEY=VALUE")):
        with pytest.raises(SystemExit) as exc:
            tune_main(["mpc", "--budget", "0", "--set", bad, "--study", str(tmp_path / "s.db")])
        assert exc.value.code == 2 and why in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        tune_main(["mpc", "--budget", "0", "--set", "horizon=0", "--study", str(tmp_path / "s.db")])
    assert exc.value.code == 2 and "horizon=0 is out of range" in capsys.readouterr().err
    assert not (tmp_path / "s.db").exists()


def test_tuning_field_worlds_and_the_pruning_bound() -> None:
    from suspension.training.tuning import _cost, training_cost

    settings = PIDSettings.load()
    paper, _, _ = training_cost(settings, (0.32,), (1000,), "paper")
    field, _, _ = training_cost(settings, (0.32,), (1000,), "field")
    assert paper != field  # the field seed runs on its own world
    full, peaks, _, complete = _cost(settings, (0.32,), (1000, 1001), "field")
    bound, partial, _, stopped_complete = _cost(settings, (0.32,), (1000, 1001), "field", stop_above=0.0)
    assert complete and not stopped_complete and len(partial) == 1 and len(peaks) == 2
    assert 0.0 < bound <= full  # a lower bound of the cost it stopped


@pytest.mark.parametrize("kind", ["pid", "mpc"])
def test_tuning_span_narrows_each_range_around_the_start(kind: str) -> None:
    from suspension.training.tuning import _ranges, _start_params

    base = PIDSettings.load() if kind == "pid" else MPCSettings.load()
    full, local = _ranges(base), _ranges(base, 0.1)
    start = _start_params(base, full)
    assert full.keys() == local.keys()
    for k, (lo, hi, log) in local.items():
        flo, fhi, _ = full[k]
        f = math.log if log else float
        assert flo <= lo <= start[k] <= hi <= fhi, k
        assert f(hi) - f(lo) <= 0.2 * (f(fhi) - f(flo)) + 1e-12 < f(fhi) - f(flo), k
