"""The sim layer: traversal, closure, determinism, servos, refusal of bad input."""

import math

import mujoco
import numpy as np
import pytest

from suspension.settings import SettingsError
from suspension.sim import scene
from suspension.sim.physics import PhysicsSettings
from suspension.sim.rover import RoverSim, SimulationError, euler_from_xmat
from suspension.sim.scene import build_model
from suspension.sim.terrain import StepTerrain


def passive_traversal(steps=600):
    sim = RoverSim(StepTerrain(height=0.32), actuation="passive")
    worst = 0.0
    pitches = []
    for _ in range(steps):
        sim.step(None, 0.7)
        worst = max(worst, sim.closure_violation())
        pitches.append(sim.chassis_pitch_roll()[0])
    return sim, worst, np.array(pitches)


def test_passive_crosses_the_32cm_step_with_closure_held():
    sim, worst, pitches = passive_traversal()
    face = sim.faces()[0].x
    wheels = sim.wheel_positions()
    assert np.all(wheels[:, 0] > face + 0.05), wheels
    assert np.all(wheels[:, 2] > 0.32 + 0.15 - 0.03), wheels
    assert worst < 1e-3
    assert np.max(pitches) > math.radians(10)  # it really climbed


def test_same_seed_same_trace():
    def trace(seed):
        sim = RoverSim(StepTerrain(height=0.32), actuation="servo")
        sim.reset(seed=seed)
        rows = []
        for k in range(300):
            cmd = np.radians([10.0 * math.sin(0.05 * k), 0.0, -5.0, 5.0])
            res = sim.step(cmd, 0.7)
            rows.append(np.concatenate([sim.data.qpos, res.imu.ravel()]))
        return np.array(rows)

    a, b = trace(3), trace(3)
    assert np.array_equal(a, b)


def test_servo_tracks_a_20_degree_step():
    sim = RoverSim(StepTerrain(height=0.0))
    for _ in range(50):
        sim.step(np.zeros(4), 0.0)
    target = np.array([0.0, 0.0, math.radians(20.0), 0.0])
    angles = []
    for _ in range(50):
        sim.step(target, 0.0)
        angles.append(math.degrees(sim.link_angles()[2]))
    angles = np.array(angles)
    # Settling time 0.4 s (20 control steps) to within 5% of the step, overshoot under 10%.
    assert np.all(np.abs(angles[20:] - 20.0) < 1.0), angles
    assert angles.max() < 22.0


def test_commands_are_clipped_into_the_reachable_set():
    sim = RoverSim(StepTerrain(height=0.0))
    wild = np.radians([50.0, 37.0, -60.0, -37.0])
    clipped = sim.clip_links(wild)
    assert np.all(np.abs(clipped) <= math.radians(37.0) + 1e-12)
    for side, (rear, front) in (("left", (0, 2)), ("right", (1, 3))):
        assert sim.fivebar[side].reachable(clipped[front], clipped[rear])
    for _ in range(100):
        sim.step(wild, 0.0)
    assert sim.closure_violation() < 1e-3


@pytest.mark.parametrize("height", [-0.1, 0.46, float("nan")])
def test_out_of_range_step_height_is_refused(height):
    with pytest.raises(SettingsError, match=r"step height=.* allowed 0 to 0.45 m"):
        StepTerrain(height=height)


@pytest.mark.parametrize("speed", [2.5, -3.0, float("inf")])
def test_out_of_range_speed_is_refused(speed):
    sim = RoverSim(StepTerrain(height=0.0))
    with pytest.raises(SettingsError, match=r"speed=.* allowed -2 to 2 m/s"):
        sim.step(None, speed)


def test_bad_physics_settings_are_refused():
    with pytest.raises(SettingsError, match="timestep"):
        PhysicsSettings(timestep=0.5)
    with pytest.raises(ValueError, match="whole number"):
        PhysicsSettings(timestep=0.002)  # 500 Hz physics cannot sample a 200 Hz IMU evenly


def test_divergence_is_detected():
    sim = RoverSim(StepTerrain(height=0.0))
    sim.data.qvel[:] = np.nan
    # MuJoCo itself flags the bad state (and resets it): either way the sim raises.
    with pytest.raises(SimulationError, match=r"non-finite|BADQVEL"):
        sim.step(None, 0.7)


def test_reads_are_consistent_at_rest():
    sim = RoverSim(StepTerrain(height=0.0), actuation="passive")
    for _ in range(100):
        sim.step(None, 0.0)
    pitch, roll, yaw = sim.chassis_pitch_roll_yaw()
    assert abs(roll) < 1e-3 and abs(yaw) < 1e-3 and abs(pitch) < math.radians(3)
    imu = sim.imu()
    assert np.linalg.norm(imu[:3]) < 0.05
    assert abs(np.linalg.norm(imu[3:]) - 9.81) < 0.1
    assert sim.wheel_contacts().all()
    assert abs(sim.forward_speed()) < 0.01
    assert sim.next_face() is None


def test_scalar_reads_equal_the_array_reads_while_driving():
    """``chassis_x`` and ``wheel_x`` (Python floats for the hot path) are the array reads' values."""
    sim = RoverSim(StepTerrain(height=0.32, approach=0.5), actuation="passive")
    for _ in range(60):
        sim.step(None, 0.7)
        assert sim.chassis_x() == float(sim.chassis_position()[0])
        assert sim.wheel_x() == tuple(sim.wheel_positions()[:, 0].tolist())
    assert sim.next_face() is not None  # the reads were taken in front of the step, where they matter


def test_restore_continues_bit_for_bit_on_another_height():
    cmd = np.radians([5.0, 5.0, -5.0, -5.0])
    a = RoverSim(StepTerrain(height=0.25, approach=1.5))
    for _ in range(40):
        a.step(cmd, 0.7)
    snap = a.snapshot()
    rows_a = [a.step(cmd, 0.7).imu for _ in range(20)]
    # The step is still 0.5 m ahead of the front wheel: its height cannot have mattered.
    b = RoverSim(StepTerrain(height=0.32, approach=1.5))
    b.restore(snap)
    rows_b = [b.step(cmd, 0.7).imu for _ in range(20)]
    assert np.array_equal(np.array(rows_a), np.array(rows_b))
    assert np.array_equal(a.data.qpos, b.data.qpos)


def test_restore_refuses_a_snapshot_of_another_model():
    snap = RoverSim(StepTerrain(height=0.25), actuation="passive").snapshot()
    rocker = RoverSim(StepTerrain(height=0.25), actuation="passive", rover="rocker-bogie")
    with pytest.raises(ValueError, match="different sizes"):
        rocker.restore(snap)


def _contacts_by_scan(sim):
    """Which wheels touch anything: a plain scan of MuJoCo's contact list by geom name."""
    from suspension.sim.scene import WHEELS

    names = set()
    for i in range(sim.data.ncon):
        c = sim.data.contact[i]
        names.update(sim.model.geom(int(g)).name for g in (c.geom1, c.geom2))
    return np.array([w in names for w in WHEELS])


def test_wheel_contacts_match_a_scan_of_the_contact_list():
    sim = RoverSim(StepTerrain(height=0.32, approach=0.5), actuation="passive")
    seen = set()
    for _ in range(250):  # climbs the step: wheels leave and regain the ground
        sim.step(None, 0.7)
        got = sim.wheel_contacts()
        assert np.array_equal(got, _contacts_by_scan(sim))
        seen.add(tuple(got))
    assert len(seen) > 2 and (True,) * 6 in seen  # not a constant: the check saw wheels off the ground


def test_cached_euler_angles_are_those_of_the_current_state():
    def fresh(sim):
        return euler_from_xmat(sim.data.xmat[sim._chassis])

    sim = RoverSim(StepTerrain(height=0.32, approach=0.5), actuation="passive")
    at_rest = sim.chassis_pitch_roll_yaw()
    assert at_rest == fresh(sim)
    values = []
    for _ in range(120):
        sim.step(None, 0.7)
        values.append(sim.chassis_pitch_roll_yaw())
        assert values[-1] == fresh(sim) and sim.chassis_pitch_roll() == values[-1][:2]
    assert len(set(values)) > 100  # a new value every step, not a stale cache
    snap = sim.snapshot()
    sim.step(None, 0.7)
    sim.restore(snap)
    assert sim.chassis_pitch_roll_yaw() == values[-1]
    sim.reset()
    assert sim.chassis_pitch_roll_yaw() == at_rest


def test_scene_is_parsed_once_and_each_build_edits_its_own_copy():
    def saved(model):
        buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
        mujoco.mj_saveModel(model, None, buf)
        return buf.tobytes()

    scene._scene_spec.cache_clear()
    flat = build_model(None, actuation="passive")
    stepped = build_model(StepTerrain(height=0.32), actuation="servo", payload_kg=3.0)
    assert stepped.ngeom > flat.ngeom
    assert saved(build_model(None, actuation="passive")) == saved(flat)  # the step and payload did not stick
    assert scene._scene_spec.cache_info().misses == 1


def test_closure_violation_is_that_of_the_current_state():
    def fresh(sim):
        x = sim.data.site_xpos
        return max(float(np.linalg.norm(x[a] - x[b])) for a, b in sim._closure_pairs)

    # np.linalg.norm sums the squares through BLAS (its kernel, chosen for the CPU, sets the order of the sums
    # and whether multiply-adds fuse), the sim in Python floats: the two agree to a few ulps, not bit for bit on
    # every CPU. 1e-12 relative is ~4,500 ulps; a stale value (the previous step's) is at least 2.7e-6 relative
    # away here.
    def same(a, b):
        return a == pytest.approx(b, rel=1e-12, abs=1e-18)

    sim = RoverSim(StepTerrain(height=0.32, approach=0.5), actuation="passive")
    at_rest = sim.closure_violation()
    assert same(at_rest, fresh(sim))
    values = []
    for _ in range(120):
        sim.step(None, 0.7)
        values.append(sim.closure_violation())
        assert same(values[-1], fresh(sim))
    assert len(set(values)) > 100  # a new value every step, not a stale cache
    snap = sim.snapshot()
    sim.step(None, 0.7)
    sim.restore(snap)
    assert sim.closure_violation() == values[-1]
    sim.reset()
    assert sim.closure_violation() == at_rest
    rocker = RoverSim(StepTerrain(height=0.0), actuation="passive", rover="rocker-bogie")
    rocker.step(None, 0.7)
    assert rocker.closure_violation() == 0.0
