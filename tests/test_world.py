"""The world fields of a scenario and the protocols that draw them per episode seed."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from suspension.controllers import make
from suspension.estimation.imu import ImuMount
from suspension.evaluation.harness import run_episode
from suspension.evaluation.report import settings_lines
from suspension.settings import SettingsError
from suspension.sim.physics import PhysicsSettings
from suspension.sim.rover import RoverSim
from suspension.sim.terrain import StepTerrain
from suspension.task import Scenario, build_loop
from suspension.task import protocol as protocols
from suspension.task.protocol import Protocol, Range
from suspension.task.scenario import WORLD_DEFAULTS, WORLD_FIELDS


@pytest.fixture(scope="module")
def field() -> Protocol:
    return protocols.load("field")


# ---------------------------------------------------------------- protocols
def test_packaged_protocols_load_and_are_named_by_their_files():
    assert protocols.available() == ["paper", "field", "terrain"]
    for name in protocols.available():
        assert protocols.load(name).name == name


def test_paper_world_is_the_base_scenario():
    paper = protocols.load("paper")
    assert paper.randomised == ()
    for base in (Scenario(), Scenario(step_height=0.25, payload_kg=5.0, seed=7)):
        for seed in (0, 1, 12345):
            assert paper.world(base, seed) is base


def test_field_randomises_every_quantity_and_uses_lidar(field):
    assert field.randomised == tuple(protocols.RANGES)
    assert field.perception == "lidar"
    world = field.world(Scenario(), 0)
    assert world.perception == "lidar"
    for key in protocols.RANGES:
        r = getattr(field, key)
        values = getattr(world, key)
        for v in values if isinstance(values, tuple) else (values,):
            assert r.low <= v <= r.high, key
    assert len(set(world.servo_gain_scale)) == 4 and len(set(world.imu_mount_deg)) == 2  # drawn per link, per axis


def test_same_seed_same_world_different_seeds_different_worlds(field):
    base = Scenario()
    assert field.world(base, 3) == field.world(base, 3)
    a, b = field.world(base, 3), field.world(base, 4)
    for key in ("friction", "payload_kg", "payload_x", "approach", *WORLD_FIELDS):
        assert getattr(a, key) != getattr(b, key), key


def test_world_depends_on_the_seed_only_not_on_the_process_or_the_other_ranges(field):
    base = Scenario()
    code = (
        "import json; from suspension.task import Scenario; from suspension.task.protocol import load; "
        "print(json.dumps(load('field').world(Scenario(), 11).as_dict()))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == json.loads(json.dumps(field.world(base, 11).as_dict()))
    # Switching the other ranges off leaves friction's draw as it was.
    only_friction = Protocol(name="f", perception="lidar", friction=field.friction)
    assert only_friction.world(base, 11).friction == field.world(base, 11).friction
    assert only_friction.world(base, 11).payload_kg == base.payload_kg


def test_field_episodes_are_bit_identical_for_a_seed(field):
    world = field.world(Scenario(), 5)
    a = run_episode(make("passive"), world, 5)
    b = run_episode(make("passive"), world, 5)
    assert a.trace.keys() == b.trace.keys()
    for key in a.trace.keys() - {"ctrl_time"}:  # the controller's wall-clock time is the one measured column
        assert np.array_equal(a.trace[key], b.trace[key], equal_nan=True), key


def test_face_fields_apply_to_step_terrains_only(field):
    world = field.world(Scenario(terrain="drop"), 2)
    assert (world.face_yaw_deg, world.edge_radius) == (0.0, 0.0)
    assert world.friction != 1.0
    flat = field.world(Scenario(step_height=0.0), 2)
    assert flat.edge_radius == 0.0
    low = field.world(Scenario(step_height=0.01), 0)  # seed 0 draws a 47 mm radius: cut to the step
    assert low.edge_radius == 0.01


def test_protocol_dict_round_trips_and_lines_state_every_range(field):
    d = field.as_dict()
    assert json.loads(json.dumps(d)) == d
    assert Protocol(**d) == field
    (line,) = field.lines()
    for text in (
        "friction 0.6-1",
        "payload 0-10 kg at -0.2..0.2 m",
        "approach 2-5 m",
        "face yaw -10..10 deg",
        "edge radius 0-50 mm",
        "servo gains x0.85-1.15",
        "imu mount -1..1 deg",
        "lidar",
    ):
        assert text in line
    assert protocols.load("paper").lines() == ["protocol paper: nothing drawn; terrain perception ideal"]


def _write(tmp_path: Path, body: str) -> str:
    path = tmp_path / "p.yaml"
    path.write_text("name: p\n" + body)
    return str(path)


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ("fricton: [0.6, 1.0]\n", ("fricton", "unknown")),
        ("friction: [1.0, 0.6]\n", ("friction", "inverted")),
        ("payload_kg: [0, .nan]\n", ("payload_kg", "finite")),
        ("approach: [.inf, 3]\n", ("approach", "finite")),
        ("imu_mount_deg: [-1, nan]\n", ("imu_mount_deg", "finite")),
        ("payload_kg: [0, 50]\n", ("payload_kg", "out of range")),
        ("face_yaw_deg: 5\n", ("face_yaw_deg", "[low, high]")),
        ("servo_gain_scale: [1, 1, 1]\n", ("servo_gain_scale", "[low, high]")),
        ("edge_radius: [true, 0.01]\n", ("edge_radius", "finite number")),
        ("perception: radar\n", ("perception", "radar")),
    ],
)
def test_protocol_yaml_errors_name_the_key(tmp_path, body, words):
    path = _write(tmp_path, body)
    with pytest.raises(SettingsError) as info:
        protocols.load(path)
    for w in words:
        assert w in str(info.value)


def test_unknown_protocol_names_the_choices():
    with pytest.raises(SettingsError, match="paper, field, terrain or a path"):
        protocols.load("lab")


def test_range_draws_between_its_ends():
    r = Range(0.5, 1.5)
    assert (r.at(0.0), r.at(0.5)) == (0.5, 1.0)
    with pytest.raises(SettingsError):
        Range(1.0, 0.0)
    with pytest.raises(SettingsError):
        Range(math.nan, 1.0)


# ---------------------------------------------------------------- the world fields
def test_defaults_are_the_papers_world_and_its_caption():
    s = Scenario()
    assert {k: getattr(s, k) for k in WORLD_FIELDS} == WORLD_DEFAULTS
    assert s.world_lines() == []
    assert len(settings_lines(s, 3)) == 3
    # Today's step is one box, exactly as before the world fields existed.
    model = RoverSim(StepTerrain()).model
    names = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name.startswith("step")]
    assert names == ["step"]


def test_world_caption_line_appears_when_a_field_differs():
    s = Scenario(face_yaw_deg=5.0, imu_mount_deg=(1.0, 0.0))
    lines = settings_lines(s, 3)
    assert len(lines) == 4
    assert lines[-1] == "world: face yaw +5.00 deg, imu mount pitch +1.00 roll +0.00 deg"
    assert s.as_dict()["face_yaw_deg"] == 5.0 and s.as_dict()["imu_mount_deg"] == [1.0, 0.0]


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"edge_radius": 0.2}, "edge radius"),
        ({"step_height": 0.02, "edge_radius": 0.03}, "edge radius"),
        ({"terrain": "drop", "face_yaw_deg": 5.0}, "step terrain only"),
        ({"face_yaw_deg": math.nan}, "face yaw"),
        ({"payload_x": 0.5}, "payload x"),
        ({"servo_gain_scale": (1.0, 1.0, 1.0)}, "servo gain scale"),
        ({"servo_gain_scale": (1.0, 1.0, 3.0, 1.0)}, "servo_front_left"),
        ({"imu_mount_deg": (0.0, 9.0)}, "imu mount roll"),
    ],
)
def test_scenario_refuses_bad_world_fields(kwargs, words):
    with pytest.raises(SettingsError, match=words):
        Scenario(**kwargs)


def _passive_climb(**kwargs: object) -> tuple[np.ndarray, float]:
    """50 Hz samples (t, front-left x past the face, front-left z, front-right z, roll deg) of a passive climb."""
    loop = build_loop(Scenario(approach=0.5, imu_noise="ideal", **kwargs), "passive", 0)  # type: ignore[arg-type]
    loop.reset(seed=0, speed=0.7)
    face = loop.sim.faces()[0].x
    rows = []
    for _ in range(80):
        loop.step(None)
        w = loop.sim.wheel_positions()
        rows.append((loop.sim.time, w[0, 0] - face, w[0, 2], w[3, 2], math.degrees(loop.sim.chassis_pitch_roll()[1])))
    return np.array(rows), float(rows[0][2])


def _rise_time(t: np.ndarray, z: np.ndarray, rest: float) -> float:
    return float(t[np.argmax(z > rest + 0.01)])


def test_a_yawed_face_meets_the_left_wheels_first_and_rolls_the_chassis():
    square, rest = _passive_climb()
    assert _rise_time(square[:, 0], square[:, 2], rest) == _rise_time(square[:, 0], square[:, 3], rest)
    assert np.abs(square[:, 4]).max() < 0.5
    for yaw, first, second in ((10.0, 2, 3), (-10.0, 3, 2)):
        a, _ = _passive_climb(face_yaw_deg=yaw)
        # 2 * 0.34 m * tan(10 deg) = 0.12 m of travel between the two wheels, more in time as the rover slows.
        assert _rise_time(a[:, 0], a[:, second], rest) - _rise_time(a[:, 0], a[:, first], rest) > 0.15
        assert np.abs(a[:, 4]).max() > 1.0


def test_a_yawed_step_is_its_own_mirror_image():
    left = run_episode(make("passive"), Scenario(face_yaw_deg=10.0), 0)
    right = run_episode(make("passive"), Scenario(face_yaw_deg=-10.0), 0)
    for m in (left.metrics, right.metrics):
        assert m["outcome"] == "crossed" and m["max_closure_violation_mm"] < 1.0 and m["peak_roll_deg"] > 3.0
    assert left.metrics["peak_pitch_deg"] == pytest.approx(right.metrics["peak_pitch_deg"], abs=1e-6)
    np.testing.assert_allclose(left.trace["roll_true"], -right.trace["roll_true"], atol=1e-6)


def test_a_rounded_edge_lowers_the_wheel_over_it_and_shortens_the_climb():
    sharp, _ = _passive_climb()
    round_, _ = _passive_climb(edge_radius=0.05)

    def z_over_edge(a: np.ndarray) -> float:
        return float(np.interp(0.0, a[:, 1], a[:, 2]))  # front-left centre height as it passes the face's x

    # Over a sharp corner the centre is a wheel radius above it (0.47 m); over a 5 cm rounding it is
    # h - r + sqrt((R + r)^2 - r^2) = 0.4636 m.
    assert z_over_edge(sharp) == pytest.approx(0.47, abs=2e-3)
    assert z_over_edge(round_) == pytest.approx(0.4636, abs=2e-3)
    t_top = [float(a[np.argmax(a[:, 1] > 0.02), 0]) for a in (sharp, round_)]
    assert t_top[1] < t_top[0]


def test_a_rounded_edge_climbs_cleanly():
    ep = run_episode(make("pid"), Scenario(edge_radius=0.05, face_yaw_deg=5.0), 0)
    assert ep.metrics["outcome"] == "crossed"
    assert ep.metrics["max_closure_violation_mm"] < 1.0


def test_servo_gain_scale_changes_that_servos_tracking():
    def track(scale: tuple[float, float, float, float]) -> np.ndarray:
        loop = build_loop(Scenario(servo_gain_scale=scale), "servo", 0)
        loop.reset(seed=0, speed=0.0)
        for _ in range(5):
            obs = loop.step(np.array([0.2, 0.2, 0.0, 0.0]))
        return obs.link_angles

    nominal, soft, stiff = track((1.0,) * 4), track((0.5, 1.0, 1.0, 1.0)), track((2.0, 1.0, 1.0, 1.0))
    assert soft[0] < nominal[0] - 0.005 < stiff[0] - 0.01  # the rear-left link follows its target slower / faster
    assert abs(soft[1] - nominal[1]) < abs(soft[0] - nominal[0])  # its neighbour only through the chassis


def test_servo_gain_scale_is_written_into_the_actuators():
    sim = RoverSim(servo_gain_scale=(0.5, 1.0, 1.5, 2.0))
    kp = [sim.model.actuator(a).gainprm[0] for a in ("servo_rear_left", "servo_rear_right", "servo_front_left")]
    kd = -sim.model.actuator("servo_front_right").biasprm[2]
    assert kp == [550.0, 1100.0, 1650.0] and kd == 200.0


def test_servo_gain_scale_scales_the_integral_torque_clamp():
    # A 1 N m effort limit keeps the links from reaching their targets, so the integrators saturate.
    sim = RoverSim(physics=PhysicsSettings(servo_torque_limit=1.0), servo_gain_scale=(0.5, 1.0, 1.0, 1.0))
    for _ in range(150):
        sim.step([0.5, 0.5, 0.5, 0.5], 0.0)
    torque = np.array([0.5, 1.0]) * sim.physics.servo_ki * sim.snapshot().integral[:2]
    np.testing.assert_allclose(np.abs(torque), sim.physics.servo_integral_limit)


@pytest.mark.parametrize("mount", [(1.0, 0.0), (-1.5, 0.0), (0.0, 1.0), (2.0, -1.0)])
def test_imu_mount_shifts_the_estimated_attitude_by_its_angle_at_rest(mount):
    loop = build_loop(Scenario(imu_mount_deg=mount, imu_noise="ideal"), "servo", 0)
    loop.reset(seed=0, speed=0.0)
    # The estimator's first reading, at power-up, comes through the mount too.
    np.testing.assert_array_equal(loop.last_imu, ImuMount(*mount).rotate(loop.sim.imu()[None, :]))
    for _ in range(50):
        obs = loop.step(np.zeros(4))
    truth = loop.truth()
    assert math.degrees(obs.pitch - truth.pitch) == pytest.approx(mount[0], abs=0.02)
    assert math.degrees(obs.roll - truth.roll) == pytest.approx(mount[1], abs=0.02)


def test_imu_mount_rotates_the_gyro_and_the_accelerometer_alike():
    r = math.radians(4.0)
    sample = np.array([[0.0, 1.0, 0.0, 0.0, 1.0, 0.0]])  # a pitch rate, and a specific force along y
    out = ImuMount(0.0, 4.0).rotate(sample)
    np.testing.assert_allclose(out, [[0.0, math.cos(r), -math.sin(r), 0.0, math.cos(r), -math.sin(r)]], atol=1e-12)
    assert ImuMount().rotate(sample) is sample


def test_payload_x_moves_the_centre_of_mass():
    def com_x(**kw: float) -> float:
        sim = RoverSim(payload_kg=10.0, **kw)  # type: ignore[arg-type]
        mujoco.mj_forward(sim.model, sim.data)
        return float(sim.data.subtree_com[sim.model.body("chassis").id][0] - sim.chassis_position()[0])

    sim = RoverSim(payload_kg=10.0)
    total = float(sim.model.body_subtreemass[sim.model.body("chassis").id])
    assert com_x(payload_x=0.2) - com_x(payload_x=0.0) == pytest.approx(10.0 * 0.2 / total, rel=1e-6)
    assert com_x(payload_x=-0.2) < com_x() < com_x(payload_x=0.2)


def test_protocol_worlds_keep_other_fields(field):
    base = Scenario(step_height=0.28, speed=0.5, imu_noise="adis16470", seed=9)
    world = field.world(base, 9)
    assert (world.step_height, world.speed, world.imu_noise, world.seed) == (0.28, 0.5, "adis16470", 9)
    assert dataclasses.replace(world, **{k: getattr(base, k) for k in (*protocols.RANGES, "perception")}) == base
