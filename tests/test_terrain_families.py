"""The terrain families: their draws stay in their stated ranges, each builds the ground its map says, the terrain
protocol cycles through them on the field's world, and the CLI restricts and reports them."""

import json

import mujoco
import numpy as np
import pytest

from suspension.evaluation.cli import main
from suspension.settings import SettingsError
from suspension.sim.heightfields import ISO_BAND, ISO_N0, RoadTerrain
from suspension.sim.rover import RoverSim
from suspension.sim.scene import front_axle_x
from suspension.sim.terrain import DitchTerrain
from suspension.task import terrains
from suspension.task.protocol import load
from suspension.task.scenario import Scenario

TERRAIN = load("terrain")
FIELD = load("field")
SEEDS = range(0, 9 * 30)  # 30 worlds of each family


def worlds():
    return [TERRAIN.world(Scenario(), s) for s in SEEDS]


@pytest.fixture(scope="module")
def drawn():
    return worlds()


def test_the_protocol_cycles_through_every_family(drawn):
    assert TERRAIN.terrains == tuple(terrains.FAMILIES)
    assert [w.terrain for w in drawn[:9]] == list(terrains.FAMILIES)
    assert {w.terrain for w in drawn[40:64]} == set(terrains.FAMILIES)  # README's 24 worlds from seed 40
    for name in terrains.FAMILIES:
        assert sum(w.terrain == name for w in drawn) == 30


def _params(w):
    return dict(w.terrain_params)


def test_each_familys_draws_stay_in_their_stated_ranges(drawn):
    by = {}
    for w in drawn:
        by.setdefault(w.terrain, []).append(w)
    for w in by["flat"]:
        assert w.step_height == 0.0 and w.terrain_params == ()
    for w in by["step"] + by["drop"]:
        assert 0.20 <= w.step_height <= 0.35
    for w in by["step"]:
        assert -10.0 <= w.face_yaw_deg <= 10.0 and 0.0 <= w.edge_radius <= 0.05
    assert {_params(w)["side"] for w in by["asymmetric-step"]} == {"left", "right"}
    for w in by["asymmetric-step"]:
        assert 0.10 <= w.step_height <= 0.25
    for w in by["ditch"]:
        assert 0.10 <= w.step_height <= 0.30 and 0.2 <= _params(w)["width"] <= 0.6
    bridged = [w.build_terrain().bridged() for w in by["ditch"]]
    assert any(bridged) and not all(bridged)  # the range holds ditches a wheel bridges and ditches it falls into
    for w in by["steps"]:
        assert 0.10 <= w.step_height <= 0.25 and 2 <= _params(w)["count"] <= 4
        faces = w.build_terrain().faces(front_axle_x())
        assert len(faces) == _params(w)["count"] and all(abs(f.height) <= w.step_height + 1e-12 for f in faces)
    for w in by["slope"]:
        p = _params(w)
        assert 5.0 <= p["angle_deg"] <= 20.0 and -10.0 <= p["cross_deg"] <= 10.0 and 1.5 <= p["length"] <= 3.0
    classes = {w.build_terrain().iso_class for w in by["rough"]}
    assert classes == {"A", "B", "C", "D"}
    for w in by["rough"]:
        assert 8e-6 <= _params(w)["gd_n0"] <= 2048e-6
    for w in by["rocks"]:
        rocks = _params(w)["rocks"]
        assert 2 <= len(rocks) <= 5
        for _u, y, h, length, width in rocks:
            assert 0.05 <= h <= 0.20 and 0.25 <= length <= 0.50
            assert (abs(abs(y) - 0.34) <= 0.05 and 0.25 <= width <= 0.45) or (abs(y) <= 0.1 and 1.0 <= width <= 1.4)
        gaps = np.diff([r[0] for r in rocks])
        assert np.all((gaps >= 1.0) & (gaps <= 2.0))


def test_the_terrain_protocol_keeps_the_field_protocols_world_draws(drawn):
    for seed in (0, 1, 5, 17):
        f, t = FIELD.world(Scenario(), seed), drawn[seed]
        for key in ("friction", "payload_kg", "payload_x", "approach", "servo_gain_scale", "imu_mount_deg"):
            assert getattr(f, key) == getattr(t, key)
        assert t.perception == f.perception == "lidar"
    assert FIELD.world(Scenario(), 3).terrain == "step" and FIELD.world(Scenario(), 3).terrain_params == ()
    assert TERRAIN.world(Scenario(), 123) == TERRAIN.world(Scenario(), 123)  # a value of the seed alone


@pytest.mark.parametrize("family", list(terrains.FAMILIES))
def test_each_family_builds_the_ground_its_map_gives(family):
    """MuJoCo's own rays, cast down on the built model, meet the ground where ``ground_height`` says."""
    w = TERRAIN.world(Scenario(), list(terrains.FAMILIES).index(family) + 9)
    terrain = w.build_terrain()
    sim = RoverSim(terrain, actuation="passive")
    fx = front_axle_x()
    xs = np.linspace(fx + 0.3, terrain.finish_x(fx), 150)
    errors = []
    # Off the heightfields' sample rows (y = 0 is one): a ray along a triangle's edge can slip through it.
    for y in (-0.34, 0.01, 0.34):
        for x, z in zip(xs, terrain.ground_height(xs, y, fx), strict=True):
            hit = np.zeros(1, dtype=np.int32)
            d = mujoco.mj_ray(sim.model, sim.data, np.array([x, y, 3.0]), np.array([0.0, 0.0, -1.0]),
                              np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8), 1, -1, hit)
            errors.append(abs(3.0 - d - z))
    # Boxes are exact; a heightfield's triangles differ from the bilinear map by at most a few mm where it curves.
    assert np.percentile(errors, 99) < 3e-3, family
    assert max(errors) < 0.02 or family in ("ditch", "drop", "step", "steps", "asymmetric-step"), family


def test_a_ditch_is_bridged_below_the_wheel_span():
    assert DitchTerrain(width=0.2, depth=0.3).bridged() and DitchTerrain(width=0.29, depth=0.3).bridged()
    assert not DitchTerrain(width=0.4, depth=0.1).bridged()
    # Shallow: a wide-ish gap is still bridged when the wheel's dip is less than the depth ...
    assert DitchTerrain(width=0.25, depth=0.1).bridged()
    # ... and not once the chord at the depth is narrower than the gap: 2 sqrt(2 r d - d^2) = 0.22 m at d = 5 cm.
    assert not DitchTerrain(width=0.23, depth=0.05).bridged()


def test_the_iso_road_has_the_variance_of_its_psd():
    """sum Gd(n) dn over the band, ~ Gd(n0) n0^2 (1/n_lo - 1/n_hi); the sample variance over 100 m is close."""
    gd = 256e-6
    expected = gd * ISO_N0**2 * (1.0 / ISO_BAND[0] - 1.0 / ISO_BAND[1])
    u = np.linspace(0.0, 200.0, 20001)
    var = np.mean([np.var(RoadTerrain(gd_n0=gd, seed=s).profiles(u)[k]) for s in range(6) for k in (0, 1)])
    assert var == pytest.approx(expected, rel=0.25)
    left, right = RoadTerrain(gd_n0=gd, seed=1).profiles(u)
    assert abs(np.corrcoef(left, right)[0, 1]) < 0.3  # the tracks are independent realisations
    assert RoadTerrain(gd_n0=20e-6).iso_class == "A" and RoadTerrain(gd_n0=600e-6).iso_class == "D"


def test_bad_terrain_parameters_are_refused_with_the_range():
    with pytest.raises(SettingsError, match="ditch width"):
        Scenario(terrain="ditch", step_height=0.2, terrain_params=(("width", 5.0),))
    with pytest.raises(SettingsError, match="asymmetric step side"):
        Scenario(terrain="asymmetric-step", step_height=0.2, terrain_params=(("side", "up"),))
    with pytest.raises(SettingsError, match="terrain family"):
        TERRAIN.restricted(("moon",))
    with pytest.raises(SettingsError, match="draws no terrain families"):
        FIELD.restricted(("step",))


def test_cli_restricts_the_families_and_names_each_world(capsys):
    code = main(["run", "--protocol", "terrain", "--terrain", "flat,ditch", "--controller", "passive",
                 "--episodes", "2", "--format", "json", "--no-progress"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    eps = doc["controllers"]["passive"]["episodes"]
    assert [e["world"]["terrain"] for e in eps] == ["flat", "ditch"]
    assert set(eps[1]["world"]["terrain_params"]) == {"width"} and eps[1]["world"]["step_height"] > 0.0
    assert set(doc["families"]) == {"flat", "ditch"}
    assert doc["families"]["ditch"]["passive"]["episodes"] == 1
    assert doc["protocol"]["terrains"] == ["flat", "ditch"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--terrain", "step,ditch"], "needs a protocol of families"),
        (["run", "--protocol", "terrain", "--terrain", "moon"], "unknown moon"),
        (["run", "--terrain", "moon"], "unknown moon"),
    ],
)
def test_cli_refuses_bad_terrain_lists(capsys, argv, message):
    assert main([*argv, "--controller", "passive", "--episodes", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_table_has_a_column_per_family_and_pairs_against_passive(capsys):
    code = main(["run", "--protocol", "terrain", "--terrain", "flat,asymmetric-step", "--controller",
                 "passive,pid", "--episodes", "4", "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.startswith("controller") and "flat" in line)
    assert header.split() == ["controller", "flat", "asymmetric-step"]
    assert "asymmetric-step: pid - passive:" in out and "flat: pid - passive:" in out


def test_the_suite_runs_any_terrain_and_refuses_an_unknown_one(capsys):
    assert main(["suite", "--terrain", "ditch,rocks", "--controller", "passive", "--seeds", "1", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| ditch: pitch / roll deg, crossed | rocks: pitch / roll deg, crossed |" in out
    assert "Suite terrains: ditch 0.40 m wide, 0.20 m deep, three rocks" in out
    assert main(["suite", "--terrain", "moon", "--seeds", "1", "--no-progress"]) == 2
    assert "unknown moon" in capsys.readouterr().err


def test_floor_prints_a_terrain_worlds_own_floor_the_episode_carries(capsys):
    """``floor --terrain ditch --seed 4`` is world 4 of the terrain protocol: its floor is the one the episode
    run on that world carries in its metrics."""
    from suspension.controllers import make
    from suspension.evaluation.harness import run_episode

    assert main(["floor", "--terrain", "ditch", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    assert first.startswith("world: ditch 0.53 m wide")
    world = TERRAIN.world(Scenario(), 4)
    assert world.terrain == "ditch"
    ep = run_episode(make("passive"), world, 4)
    assert f"pitch floor {ep.metrics['floor_deg']:.2f} deg" in out
    assert f"roll floor {ep.metrics['roll_floor_deg']:.2f} deg" in out
    assert "| chassis x m | pitch deg | roll deg |" in out
    assert main(["floor", "--terrain", "moon"]) == 2


def test_a_closed_pipe_is_no_traceback():
    import subprocess
    import sys

    code = "import sys; from suspension.evaluation.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        # `true` exits without reading: the command's output meets a closed pipe (EPIPE) every time.
        f"{sys.executable} -c '{code}' floor --terrain flat | true",
        shell=True, capture_output=True, text=True, timeout=120, check=False,
    )
    assert proc.returncode == 0
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr


def test_a_square_steps_episodes_carry_the_step_floor_bit_for_bit():
    from suspension.analysis.floor import floor_deg
    from suspension.analysis.world_floor import world_floor
    from suspension.controllers import make
    from suspension.evaluation.harness import run_episode

    ep = run_episode(make("passive"), Scenario(), 0)
    assert ep.metrics["floor_deg"] == floor_deg(Scenario())  # 14.61..., the tables' column
    assert ep.metrics["roll_floor_deg"] == 0.0
    assert abs(world_floor(Scenario().build_terrain()).pitch_deg - ep.metrics["floor_deg"]) < 1e-3
    assert ep.metrics["gap_to_floor_deg"] == ep.metrics["peak_pitch_deg"] - ep.metrics["floor_deg"]


def test_readme_terrain_claims_the_controllers_win_on_a_step_and_level_an_asymmetric_one():
    """README: the PID and the MPC pitch less than the springs on a step up; on an asymmetric step they pitch
    no more than the springs and roll less.

    Worlds 1 (step) and 3 (asymmetric step) of the terrain protocol. Before the face gate and the levelling
    springs, the second half was the other way round: 6 deg more pitch than the springs, and the same roll.
    """
    from suspension.controllers import make
    from suspension.evaluation.harness import run_episode

    for seed, family in ((1, "step"), (3, "asymmetric-step")):
        world = TERRAIN.world(Scenario(), seed)
        assert world.terrain == family
        peak = {c: run_episode(make(c), world, seed).metrics for c in ("passive", "pid", "mpc")}
        assert all(m["success"] for m in peak.values())
        for c in ("pid", "mpc"):
            if family == "step":
                assert peak[c]["peak_pitch_deg"] < peak["passive"]["peak_pitch_deg"] - 1.0, c
            else:
                assert peak[c]["peak_pitch_deg"] < peak["passive"]["peak_pitch_deg"] + 0.5, c
                assert peak[c]["peak_roll_deg"] < peak["passive"]["peak_roll_deg"] - 0.5, c
