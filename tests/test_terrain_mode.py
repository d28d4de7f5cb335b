"""The face gate and the levelling springs (suspension.controllers.terrain_mode) on made-up previews."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from suspension.controllers.monitor import FaultMonitor
from suspension.controllers.terrain_mode import FaceGate, Leveller, TerrainSettings, square_face
from suspension.settings import SettingsError
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.task.preview import PREVIEW_X

GROUND = -0.425  # the preview's flat ground, relative to the chassis centre
S = TerrainSettings()


def _track(face: float, height: float, length: float = math.inf) -> np.ndarray:
    """One track's preview: ``height`` m from ``face`` m ahead for ``length`` m."""
    return GROUND + np.where((PREVIEW_X >= face) & (PREVIEW_X < face + length), height, 0.0)


def _preview(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    return np.stack([left, right])


def test_a_step_across_both_tracks_is_square_and_one_track_is_not() -> None:
    step = _track(1.25, 0.3)
    assert square_face(_preview(step, step), 1.25, 0.3, S) is True
    assert square_face(_preview(step, _track(1.25, 0.0)), 1.25, 0.3, S) is False  # asymmetric
    # A yawed face (the tracks meet it 0.12 m apart) is still square.
    assert square_face(_preview(_track(1.2, 0.3), _track(1.32, 0.3)), 1.25, 0.3, S) is True


def test_a_ramp_and_a_rock_are_not_square() -> None:
    ramp = GROUND + np.clip(PREVIEW_X - 1.0, 0.0, None) * math.tan(math.radians(15.0))
    assert square_face(_preview(ramp, ramp), 1.05, 0.1, S) is False
    rock = _track(1.25, 0.15, length=0.4)
    assert square_face(_preview(rock, rock), 1.25, 0.15, S) is False


def test_drops_are_square_unless_turned_off_and_low_faces_never() -> None:
    drop = _track(1.25, -0.3)
    assert square_face(_preview(drop, drop), 1.25, -0.3, S) is True
    assert square_face(_preview(drop, drop), 1.25, -0.3, dataclasses.replace(S, drops=False)) is False
    low = _track(1.25, 0.04)
    assert square_face(_preview(low, low), 1.25, 0.04, S) is False


def test_an_unseen_face_is_not_judged() -> None:
    assert square_face(np.full((2, PREVIEW_X.size), np.nan), 1.25, 0.3, S) is None
    step = _track(1.25, 0.3)
    assert square_face(_preview(step, step), 1.9, 0.3, S) is None  # fewer than three cells beyond it


def _obs(distance: float, height: float, preview: np.ndarray | None, **kw: float) -> Observation:
    return Observation(
        t=0.0,
        pitch=kw.get("pitch", 0.0),
        roll=kw.get("roll", 0.0),
        pitch_rate=0.0,
        roll_rate=0.0,
        distance=distance,
        obstacle_height=height,
        preview_source=preview,
    )


def _at(face: float, height: float, both: bool = True) -> np.ndarray:
    """A preview with a face ``face`` m ahead on the left track, and on the right one too if ``both``."""
    return _preview(_track(face, height), _track(face, height if both else 0.0))


def test_the_gate_keeps_its_choice_through_the_face_and_judges_a_new_face_again() -> None:
    gate = FaceGate(S)
    assert gate.manoeuvre(_obs(NO_OBSTACLE_DISTANCE, 0.0, _at(0.5, 0.3))) is False  # no face
    assert gate.manoeuvre(_obs(0.5, 0.3, _at(0.5, 0.3, both=False))) is False  # asymmetric
    assert gate.manoeuvre(_obs(0.45, 0.3, _at(0.45, 0.3))) is False  # once not square, not switched back
    assert gate.manoeuvre(_obs(1.5, 0.3, _at(1.5, 0.3))) is True  # the distance jumped over 1 m: a new face
    assert gate.manoeuvre(_obs(0.6, 0.3, _at(0.6, 0.3, both=False))) is True  # within 1 m the choice is kept
    # The perception relocalises the face half a metre on (a wheel touched it): the same face, the same choice.
    assert gate.manoeuvre(_obs(0.95, 0.3, _at(0.95, 0.3, both=False))) is True
    # Lost for a period and found again where it was: still the same choice.
    assert gate.manoeuvre(_obs(NO_OBSTACLE_DISTANCE, 0.0, _at(0.9, 0.3))) is False
    assert gate.manoeuvre(_obs(0.9, 0.3, _at(0.9, 0.3, both=False))) is True


def test_the_gate_makes_no_choice_while_the_imu_is_distrusted() -> None:
    gate = FaceGate(S)
    assert gate.manoeuvre(_obs(1.5, 0.3, _at(1.5, 0.3)), trusted=False) is False  # no choice yet: none made
    assert gate.manoeuvre(_obs(1.45, 0.3, _at(1.45, 0.3))) is True
    # The preview (levelled by a stale attitude) now reads one track only: the choice stands.
    assert gate.manoeuvre(_obs(1.4, 0.3, _at(1.4, 0.3, both=False)), trusted=False) is True


def test_the_gate_makes_no_choice_on_stale_scans() -> None:
    from suspension.controllers.terrain_mode import SCAN_STALE_S

    gate = FaceGate(S)
    stale = dataclasses.replace(_obs(1.5, 0.3, _at(1.5, 0.3, both=False)), scan_age=SCAN_STALE_S + 0.02)
    assert gate.manoeuvre(stale) is False  # the fill reads one track: no choice made on it
    assert gate.manoeuvre(dataclasses.replace(_obs(0.8, 0.3, _at(0.8, 0.3)), scan_age=0.0)) is True  # fresh: judged
    # A choice made stands through a blackout, whatever the fill reads.
    assert gate.manoeuvre(dataclasses.replace(_obs(0.7, 0.3, _at(0.7, 0.3, both=False)), scan_age=1.0)) is True


def test_the_gate_is_the_old_controller_without_a_preview_or_when_off() -> None:
    assert FaceGate(S).manoeuvre(_obs(1.25, 0.3, None)) is True  # an env that skips the preview
    assert FaceGate(dataclasses.replace(S, gate=False)).manoeuvre(_obs(NO_OBSTACLE_DISTANCE, 0.0, None)) is True


def test_levelling_signs_deadband_and_limit() -> None:
    s = TerrainSettings(pitch_kp=1.0, roll_kp=1.0, deadband_deg=1.5, limit_deg=10.0)
    lev = Leveller(s)
    # Within the deadband (an IMU mount a degree off): no offset.
    np.testing.assert_array_equal(lev.rest(_obs(50.0, 0.0, None, pitch=math.radians(1.0)), 0.02), np.zeros(4))
    # Nose up 5 deg: front links up, rear links down by the 3.5 deg beyond the deadband.
    r = lev.rest(_obs(50.0, 0.0, None, pitch=math.radians(5.0)), 0.02)
    np.testing.assert_allclose(np.degrees(r), [-3.5, -3.5, 3.5, 3.5])
    # Left side up 5 deg: both left links up, both right ones down.
    r = Leveller(s).rest(_obs(50.0, 0.0, None, roll=math.radians(5.0)), 0.02)
    np.testing.assert_allclose(np.degrees(r), [3.5, -3.5, 3.5, -3.5])
    # 30 deg nose up: clipped to the 10 deg limit.
    r = Leveller(s).rest(_obs(50.0, 0.0, None, pitch=math.radians(30.0)), 0.02)
    np.testing.assert_allclose(np.degrees(r), [-10.0, -10.0, 10.0, 10.0])


def test_the_levelling_integrator_does_not_wind_up_on_its_limit() -> None:
    s = TerrainSettings(pitch_ki=10.0, deadband_deg=0.0, limit_deg=5.0)
    lev = Leveller(s)
    up = _obs(50.0, 0.0, None, pitch=math.radians(10.0))
    for _ in range(500):
        lev.rest(up, 0.02)
    down = _obs(50.0, 0.0, None, pitch=math.radians(-10.0))
    steps = 0
    while lev.rest(down, 0.02)[2] > 0.0:
        steps += 1
    assert steps < 10  # out of the limit within a few periods, not the 500 it sat there


def test_zero_gains_are_the_passive_springs_through_the_servo_with_its_integral_undone() -> None:
    """The servo applies ``t + (ki/kp) v``; the leveller's targets make that the spring law's command."""
    from suspension.sim.physics import PhysicsSettings

    p = PhysicsSettings()
    g = p.servo_ki / p.servo_kp
    mon, lev = FaultMonitor(), Leveller(TerrainSettings())
    rng = np.random.default_rng(0)
    v = np.zeros(4)  # the servo's own integral, as RoverSim.step keeps it
    for _ in range(50):
        obs = dataclasses.replace(
            _obs(50.0, 0.0, None, pitch=0.2, roll=-0.1),
            link_angles=rng.uniform(-0.3, 0.3, 4),
            link_rates=rng.uniform(-1.0, 1.0, 4),
        )
        target = lev.command(obs, mon)
        lev.sent(target, obs)
        v = v + (target - obs.link_angles) * obs.dt
        np.testing.assert_allclose(target + g * v, mon.spring_command(obs), atol=1e-12)


@pytest.mark.parametrize(
    "bad", [{"symmetry": -0.1}, {"spring_rate": -1.0}, {"pitch_kp": 101.0}, {"limit_deg": 40.0}, {"plateau": 2.0}]
)
def test_bad_terrain_settings_name_the_value_and_range(bad: dict[str, float]) -> None:
    with pytest.raises(SettingsError, match=next(iter(bad))):
        TerrainSettings(**bad)


ASYMMETRIC_TRAINING_WORLDS = (1011, 1020, 1029, 1038)
"""Asymmetric-step worlds of the terrain protocol's training split (family index 3 of 9)."""


@pytest.mark.parametrize("name", ["pid", "mpc"])
def test_roll_levelling_matters_on_the_asymmetric_step(name: str) -> None:
    """Zeroing the shipped levelling's roll feedback must raise the peak roll on every asymmetric-step world.

    Training worlds (the study saw them; a claim about the shipped feedback, not a reported number).
    """
    from suspension.controllers.mpc import MPCController, MPCSettings
    from suspension.controllers.pid import PIDController, PIDSettings
    from suspension.evaluation.harness import run_episode
    from suspension.task import Scenario
    from suspension.task.protocol import load

    proto = load("terrain")
    cls, settings_cls = (PIDController, PIDSettings) if name == "pid" else (MPCController, MPCSettings)
    shipped = settings_cls.load()
    assert shipped.terrain.roll_kp > 0.0 or shipped.terrain.roll_ki > 0.0
    off = dataclasses.replace(shipped, terrain=dataclasses.replace(shipped.terrain, roll_kp=0.0, roll_ki=0.0))
    diffs = []
    for seed in ASYMMETRIC_TRAINING_WORLDS:
        world = proto.world(Scenario(), seed)
        assert world.terrain == "asymmetric-step"
        with_fb = run_episode(cls(settings=shipped), world, seed).metrics  # type: ignore[arg-type]
        without = run_episode(cls(settings=off), world, seed).metrics  # type: ignore[arg-type]
        assert with_fb["success"] and without["success"]
        diffs.append(without["peak_roll_deg"] - with_fb["peak_roll_deg"])
    assert min(diffs) > 0.0 and float(np.mean(diffs)) > 1.0, diffs


def test_the_terrain_study_cost_ranks_worse_than_the_springs_above_better_and_a_lost_world_above_all() -> None:
    from suspension.training.tune_terrain import cost

    springs = {s: {"seed": s, "family": "slope", "crossed": True, "pitch": 10.0, "roll": 2.0} for s in (1, 2)}

    def runs(pitch: float, crossed: bool = True) -> list[dict[str, object]]:
        return [{"seed": s, "family": "slope", "crossed": crossed, "pitch": pitch, "roll": 2.0} for s in (1, 2)]

    better, same, worse = cost(runs(9.0), springs)[0], cost(runs(10.0), springs)[0], cost(runs(11.0), springs)[0]
    assert better < same == 0.0 < worse
    assert worse == pytest.approx(4.0)  # one degree worse weighs four times one degree better
    lost, info = cost(runs(5.0, crossed=False), springs)
    assert lost == 20.0 and info["lost"] == 2


@pytest.mark.parametrize(
    "argv, said",
    [(["--budget", "0"], "--budget 0 is out of range"), (["--train-seeds", "5-9"], "outside the train seeds")],
)
def test_the_terrain_study_refuses_bad_input_and_writes_nothing(argv: list[str], said: str, tmp_path, capsys) -> None:
    from suspension.training.tune_terrain import main

    out = tmp_path / "terrain.yaml"
    assert main([*argv, "--out", str(out), "--study", str(tmp_path / "s.db")]) == 2
    assert said in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "s.db").exists()


def test_the_mpc_builds_no_plan_for_a_face_the_gate_rejected_nor_one_too_low() -> None:
    from suspension.controllers.mpc import make_mpc

    ctrl = make_mpc(monitor=False)  # the frozen observations would read as stuck links
    ctrl.act(_obs(1.3, 0.3, np.full((2, PREVIEW_X.size), np.nan)))  # a face up, not yet judged: the build starts
    assert ctrl._build is not None and ctrl._build.calls == 1
    ctrl.act(_obs(1.25, 0.3, _at(1.25, 0.3, both=False)))  # judged: one track only, not square
    assert ctrl.gate.rejected and ctrl.mode == "levelling springs"
    ctrl.act(_obs(1.2, 0.3, _at(1.2, 0.3, both=False)))
    assert ctrl._build is None  # the plan would never be used: dropped
    ctrl.reset()
    ctrl.act(_obs(1.3, S.min_height - 0.01, np.full((2, PREVIEW_X.size), np.nan)))
    assert ctrl._build is None  # a face the gate leaves to the levelling springs
    ctrl.act(_obs(1.25, 0.3, _at(1.25, 0.3)))  # a square face: built
    assert ctrl._build is not None and not ctrl.gate.rejected


def test_no_mpc_call_compiles_imports_or_grids_anything(monkeypatch) -> None:
    """What a first call would pay for (a C compile, the solver's import, the search grid) is done at construction."""
    import subprocess
    import sys

    import suspension.controllers.mpc_model as mpc_model
    import suspension.sim.posture as posture
    from suspension.controllers.mpc import make_mpc

    # The solver's import, in a process of its own (taking a module out of this one's sys.modules would leave
    # its submodules behind for later tests).
    code = (
        "import sys; from suspension.controllers.mpc import make_mpc; assert 'osqp' not in sys.modules; "
        "make_mpc(monitor=False); assert 'osqp' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    # As in a fresh process: nothing compiled or gridded yet.
    monkeypatch.setattr(mpc_model, "_WHEELS_FUNCTIONS", {})
    monkeypatch.setattr(mpc_model, "_STAGE_FUNCTIONS", {})
    posture._shipped_solver.cache_clear()
    ctrl = make_mpc(monitor=False)
    assert posture._shipped_solver.cache_info().currsize == 1

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("work a control period should not do")

    monkeypatch.setattr(mpc_model, "_compiled", refuse)
    monkeypatch.setattr(posture.FloorSolver, "__init__", refuse)
    for k in range(3):  # a square face ahead, then on it: the plan's search and the QP both run
        ctrl.act(_obs(0.5 - 0.1 * k, 0.3, _at(0.5 - 0.1 * k, 0.3)))
    assert ctrl.mode == "qp" and ctrl._build is not None and ctrl._build.calls == 3
    fresh = make_mpc(monitor=False)  # a second controller in the process reuses the compiled functions
    fresh.act(_obs(0.5, 0.3, _at(0.5, 0.3)))
    assert fresh.mode == "qp"
