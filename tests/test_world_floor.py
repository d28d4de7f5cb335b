"""Every world's own floor (suspension.analysis.world_floor): the step's value, flat ground, roll, a lower bound."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import ArrayLike

from suspension.analysis.floor import floor_deg
from suspension.analysis.floor_check import check_trace
from suspension.analysis.world_floor import WorldFloor, centre_curve, solve, world_floor
from suspension.controllers import make
from suspension.evaluation.harness import run_episode
from suspension.sim.scene import WHEEL_RADIUS, front_axle_x
from suspension.sim.terrain import AsymmetricStepTerrain, StepTerrain
from suspension.task.scenario import Scenario
from suspension.types import Array

AGREEMENT_DEG = 0.01
"""How close the general method must come to the step's own on a square step, deg: both search the same
0.41 deg link grid and interpolate the same way, so they differ by the pinned points' placement only
(measured: 1e-4 deg at 25 and 32 cm); each is within about 0.04 deg of the exact floor."""
LEVEL_DEG = 0.01
"""The floor on level ground, deg: the coarse grid's interpolation leaves 0.004 deg where the exact value is 0
(points under 0.01 deg are not refined: ``world_floor.LEVEL_DEG``)."""
BELOW_FLOOR_DEG = 0.05
"""How far below its world's floor an episode's peak |pitch| may lie, deg. The floor's poses have rigid
wheels exactly on the terrain; MuJoCo's soft contacts let a loaded tyre sink into it, and a 0.5 mm
difference between wheels 0.68 m apart is 0.04 deg. Measured: at most 0.028 deg below, over the five
worlds here and the 120 episodes of ``benchmarks/world_floor_bound.py`` (MPC on a field world)."""
POINTWISE_DEG = 0.1
"""How far below the least pitch at its position one sample with six wheels down may lie, deg. Looser than
the peak's: a wheel landing on the step's top sinks further under the impact for a few samples (1.2 mm
over 0.68 m is 0.1 deg). Measured: at most 0.03 deg here, 0.061 deg over the 120 episodes (the PID's
front wheels landing, field world 16)."""


def test_square_step_floor_is_unchanged() -> None:
    """``floor_deg`` keeps its own path: the paper's step is 14.61 deg, to the last digit measured on main."""
    assert floor_deg(Scenario()) == pytest.approx(14.61390213371025, abs=1e-12)
    assert round(floor_deg(Scenario()), 2) == 14.61


@pytest.mark.parametrize("height", [0.25, 0.32])
def test_general_floor_agrees_with_the_step_floor(height: float) -> None:
    general = world_floor(StepTerrain(height=height))
    assert general.pitch_deg == pytest.approx(floor_deg(height), abs=AGREEMENT_DEG)
    binding = general.binding
    assert binding is not None and binding.wheel == "middle"  # the step's binding wheel too
    assert general.roll_deg < LEVEL_DEG  # both sides alike: no roll is forced


def test_points_without_a_grounded_pose_are_left_out() -> None:
    """A 45 cm step: at some points of the climb no reachable pose keeps all wheels down (the step floor is inf).

    There a wheel must lift, and the grounded bound says nothing: those points are counted, not maxed.
    """
    assert floor_deg(0.45) == math.inf
    f = world_floor(StepTerrain(height=0.45))
    assert f.ungrounded_points > 0 and math.isfinite(f.pitch_deg)
    assert f.pitch_deg > world_floor(StepTerrain(height=0.32)).pitch_deg  # still the largest over the rest
    assert any("must lift" in line for line in f.lines())


def test_flat_ground_has_no_floor() -> None:
    for flat in (StepTerrain(height=0.0), AsymmetricStepTerrain(height=0.0)):
        f = world_floor(flat)
        assert f.pitch_deg < LEVEL_DEG and f.roll_deg < LEVEL_DEG
        assert f.ungrounded_points == 0 and len(f.points) > 100
        assert np.all(f.pitch_at_x < LEVEL_DEG)


@dataclass(frozen=True)
class _RightStep:
    """A step under the right wheels only, known to the floor by its map alone (no such terrain is registered)."""

    height: float = 0.2
    approach: float = 3.0
    name = "right-step"
    start_height = 0.0

    def finish_x(self, front_axle_x: float) -> float:
        return front_axle_x + self.approach + 0.05

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        x = np.asarray(x, dtype=float)
        face = front_axle_x + self.approach
        return np.where((x >= face) & (y <= 0.0), self.height, 0.0)


def test_a_step_under_one_side_forces_roll_and_either_side_alike() -> None:
    left = world_floor(AsymmetricStepTerrain(height=0.2))
    right = solve(_RightStep(height=0.2))  # type: ignore[arg-type]
    assert left.roll_deg > 5.0  # 20 cm across 0.68 m is 17 deg; the links take up less than half of it
    assert right.roll_deg == pytest.approx(left.roll_deg, abs=0.05)
    assert right.pitch_deg == pytest.approx(left.pitch_deg, abs=AGREEMENT_DEG)
    # One side climbs 20 cm as on a 20 cm step, the other rolls along: the pitch floor is that step's.
    assert left.pitch_deg == pytest.approx(floor_deg(0.2), abs=AGREEMENT_DEG)


def test_a_face_gives_the_wheel_centre_a_vertical_segment() -> None:
    x = np.arange(-1.0, 1.0, 0.001)
    z = np.where(x >= 0.0, 0.32, 0.0)
    curve = centre_curve(x, z, WHEEL_RADIUS)
    on_face = (curve.cx > -WHEEL_RADIUS - 0.002) & (curve.cx < -WHEEL_RADIUS + 0.002)
    # Every height from the ground (r) to the corner (h) is on the curve within one sample of x = -r ...
    assert curve.cz[on_face].min() <= WHEEL_RADIUS + 1e-9 and curve.cz[on_face].max() >= 0.32 - 1e-9
    assert np.max(np.diff(curve.cz[on_face])) <= 0.001 + 1e-9  # ... with vertices a millimetre apart
    # ... and the corner's arc of radius r, then the top at h + r.
    top = curve.cx > 0.0
    assert np.allclose(curve.cz[top & (curve.cx < 0.9)], 0.32 + WHEEL_RADIUS)
    u = curve.cx[(curve.cx > -0.1) & (curve.cx < -0.01)]
    arc = curve.cz[(curve.cx > -0.1) & (curve.cx < -0.01)]
    assert np.allclose(arc, 0.32 + np.sqrt(WHEEL_RADIUS**2 - u**2), atol=2e-4)


def test_floor_is_cached_by_terrain_value() -> None:
    a = world_floor(StepTerrain(height=0.32))
    assert world_floor(StepTerrain(height=0.32)) is a  # an equal terrain, not the same object
    assert world_floor(StepTerrain(height=0.32, yaw_deg=5.0)) is not a


@pytest.mark.parametrize("seed", [4, 6, 8])  # a ditch, a slope with a cross-slope, rocks (terrain protocol)
def test_the_windowed_refinement_finds_what_the_whole_fine_grid_does(seed: int) -> None:
    """The fine pass searches only around the coarse crossings: every point's least pitch as the whole grid's."""
    from suspension.task.protocol import load

    world = load("terrain").world(Scenario(), seed)
    terrain = world.build_terrain(world.seed)
    a, b = solve(terrain), solve(terrain, window=False)
    # The window computes the same per-pose arithmetic on a subset of the poses; equal on this machine (and
    # on 49 worlds measured), but numpy may take a vector or a scalar path for trigonometry depending on an
    # array's length, so another CPU may differ in the last digit: 1e-9 deg, far below any figure printed.
    assert a.pitch_deg > 1.0
    assert a.pitch_deg == pytest.approx(b.pitch_deg, abs=1e-9) and a.roll_deg == pytest.approx(b.roll_deg, abs=1e-9)
    assert [p.pitch_deg for p in a.points] == pytest.approx([p.pitch_deg for p in b.points], abs=1e-9)


# ------------------------------------------------------------------ a lower bound

_WORLDS = [
    Scenario(face_yaw_deg=8.0, edge_radius=0.03),
    Scenario(step_height=0.25, face_yaw_deg=-10.0),
    Scenario(terrain="asymmetric-step", step_height=0.2),
    Scenario(terrain="drop", step_height=0.3),
    Scenario(terrain="rough", roughness=0.03),
]


def _check_episode(floor: WorldFloor, trace: dict[str, Array], metrics: dict[str, float]) -> tuple[int, bool]:
    """Assert the floor bounds the episode; return (grounded samples checked, whether the peak was checked)."""
    assert metrics["floor_deg"] == floor.pitch_deg and metrics["roll_floor_deg"] == floor.roll_deg
    assert metrics["gap_to_floor_deg"] == pytest.approx(metrics["peak_pitch_deg"] - floor.pitch_deg, abs=1e-12)
    c = check_trace(floor, trace, BELOW_FLOOR_DEG)
    # Pointwise: with every wheel down the chassis is never more level than the least pitch at its position.
    assert c.worst_below_deg >= -POINTWISE_DEG and c.worst_roll_below_deg >= -POINTWISE_DEG, c
    # The peak: a traversal that kept its wheels down where the floor binds cannot beat the floor. One that
    # had a wheel in the air there (a stiff passive side on a one-sided step does) is not bound by it.
    if c.grounded_at_binding:
        assert c.peak_below_deg >= -BELOW_FLOOR_DEG, c
    # The roll floor against the peak roll: on the one-sided step every controller rolls 5 deg past it
    # (measured), wheels down or not; elsewhere it is 0 and this only checks the metric is consistent.
    assert metrics["peak_roll_deg"] >= floor.roll_deg - BELOW_FLOOR_DEG, (metrics["peak_roll_deg"], floor.roll_deg)
    return c.grounded_samples, c.grounded_at_binding


def test_no_grounded_pose_of_the_classical_controllers_lies_below_its_world_floor() -> None:
    """Passive, PID and MPC on five worlds: the floor bounds every sample with six wheels down, and the peak."""
    samples, peaks = 0, 0
    for scenario in _WORLDS:
        floor = world_floor(scenario.build_terrain(scenario.seed))
        assert floor.pitch_deg > 1.0  # each world forces some pitch: the check is not against zero
        for name in ("passive", "pid", "mpc"):
            ep = run_episode(make(name), scenario, scenario.seed)
            assert ep.metrics["crossed"], (scenario.caption(), name)
            n, peak = _check_episode(floor, ep.trace, ep.metrics)
            samples, peaks = samples + n, peaks + peak
    # Not vacuous: about 2000 grounded samples, and the peaks of all six episodes on the two steps (measured).
    assert samples > 1500 and peaks >= 6


def test_a_rover_that_leaves_the_tracks_is_not_held_to_their_floor() -> None:
    """Terrain world 26 (rocks): the MPC without its face gate steers round the rocks, 0.84 m off the path.

    (Measured before the gate; the shipped MPC is the levelling springs on rocks and stays on its tracks.)

    Its grounded samples beside the rocks lie up to 5.5 deg below the least pitch of the rocks' own profile:
    held to it they would break the bound. With the lateral limit they are left out and counted, and the
    samples still on the tracks keep the bound.
    """
    from suspension.analysis.floor_check import track_offset
    from suspension.task.protocol import load

    world = load("terrain").world(Scenario(), 26)
    floor = world_floor(world.build_terrain(world.seed))
    from suspension.controllers.mpc import make_mpc
    from suspension.controllers.terrain_mode import TerrainSettings

    trace = run_episode(make_mpc(terrain=TerrainSettings(gate=False)), world, world.seed).trace
    assert float(np.max(track_offset(trace))) > 0.5
    held = check_trace(floor, trace, BELOW_FLOOR_DEG)
    assert held.worst_below_deg < -1.0  # the claim this test guards: off the tracks the floor is no bound
    c = check_trace(floor, trace, BELOW_FLOOR_DEG, lateral_tol=0.05)
    assert c.off_track_samples > 100 and c.grounded_samples > 100
    assert c.worst_below_deg >= -POINTWISE_DEG and c.worst_roll_below_deg >= -POINTWISE_DEG, c


def test_the_rocker_bogie_gets_no_floor() -> None:
    m = run_episode(make("passive"), Scenario(rover="rocker-bogie", approach=0.5), 0).metrics
    assert math.isnan(m["floor_deg"]) and math.isnan(m["roll_floor_deg"]) and math.isnan(m["gap_to_floor_deg"])


def test_front_axle_rest_is_the_chassis_origin_offset() -> None:
    """The floor places the chassis at x = 0 at the start (front axle at its rest x): check that premise."""
    from suspension.sim.kinematics import shipped_fivebar

    assert front_axle_x() == pytest.approx(shipped_fivebar().geometry.F[0], abs=1e-9)
