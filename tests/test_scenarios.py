"""Issue 7: the rocker-bogie, bogie overturn, and every scenario."""

import math

import mujoco
import numpy as np
import pytest

from suspension.evaluation.harness import evaluate
from suspension.sim.rover import RoverSim
from suspension.sim.scene import asset_path, build_model
from suspension.sim.terrain import AsymmetricStepTerrain, StepsTerrain, StepTerrain
from suspension.task.scenario import Scenario
from suspension.task.terrains import available as terrain_names


def test_rocker_bogie_matches_the_fivebar_rover():
    rb = mujoco.MjModel.from_xml_path(str(asset_path("rocker_bogie.xml")))
    fb = mujoco.MjModel.from_xml_path(str(asset_path("rover.xml")))
    assert math.isclose(rb.body_mass.sum(), fb.body_mass.sum())
    d_rb, d_fb = mujoco.MjData(rb), mujoco.MjData(fb)
    for m, d in ((rb, d_rb), (fb, d_fb)):
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_kinematics(m, d)
    for w in ("wheel_front_left", "wheel_middle_right", "wheel_rear_left"):
        assert np.allclose(d_rb.body(w).xpos, d_fb.body(w).xpos, atol=1e-9)  # same wheelbase and track


def test_rocker_bogie_differential_holds_on_an_asymmetric_step():
    sim = RoverSim(AsymmetricStepTerrain(height=0.2), actuation="passive", rover="rocker-bogie")
    worst, swing = 0.0, 0.0
    for _ in range(450):
        sim.step(None, 0.7)
        left, right = sim.rocker_angles()
        worst = max(worst, abs(left + right))
        swing = max(swing, abs(left))
    assert math.degrees(worst) < 0.5
    assert math.degrees(swing) > 2.0  # the rockers really moved


def test_rocker_bogie_crosses_a_20cm_step():
    m = evaluate("passive", Scenario(step_height=0.2, rover="rocker-bogie")).episodes[0].metrics
    assert m["success"] and not m["overturned"]


def test_rocker_bogie_refuses_servo_actuation():
    with pytest.raises(ValueError, match="only passive"):
        build_model(StepTerrain(), actuation="servo", rover="rocker-bogie")


@pytest.mark.parametrize("rover", ["fivebar", "rocker-bogie"])
def test_overturn_detection_on_a_hand_built_pose(rover):
    sim = RoverSim(StepTerrain(height=0.0), actuation="passive", rover=rover)
    assert not sim.overturned()
    bogie = "bogie_left" if rover == "rocker-bogie" else "bogie_rear_left"
    sim.data.qpos[sim.model.jnt_qposadr[sim.model.joint(bogie).id]] = math.radians(100.0)
    assert sim.overturned()


@pytest.mark.parametrize("rover", ["fivebar", "rocker-bogie"])
def test_no_overturn_on_a_normal_traversal(rover):
    res = evaluate("passive", Scenario(step_height=0.25, rover=rover))
    assert not res.episodes[0].metrics["overturned"]


@pytest.mark.parametrize("name", terrain_names())
def test_each_scenario_runs_for_three_seeds(name):
    scen = Scenario(terrain=name, step_height=0.2, approach=1.0)
    res = evaluate("passive", scen, episodes=3)
    for ep in res.episodes:
        assert np.isfinite(ep.metrics["peak_pitch_deg"])
        assert ep.metrics["max_closure_violation_mm"] < 1.0
    if name in ("steps", "rough"):  # seeded terrains differ between seeds
        assert scen.build_terrain(0) != scen.build_terrain(1)
        assert scen.build_terrain(0) == scen.build_terrain(0)


def test_steps_terrain_is_seeded_and_above_ground():
    a, b = StepsTerrain(seed=1), StepsTerrain(seed=1)
    assert a.faces(0.65) == b.faces(0.65)
    level = np.cumsum([f.height for f in a.faces(0.65)])
    assert np.all(level >= -1e-12)


def test_distance_and_height_refer_to_the_next_obstacle():
    from suspension.task.loop import ClosedLoop

    terrain = StepsTerrain(seed=2, approach=1.0)
    loop = ClosedLoop(RoverSim(terrain, actuation="passive"))
    obs = loop.reset(seed=0)
    faces = loop.sim.faces()
    assert obs.obstacle_height == pytest.approx(faces[0].height)
    assert obs.distance == pytest.approx(faces[0].x - loop.sim.chassis_position()[0])
