"""The floor command: overrides, link range, the lifted-wheel floor, phases against the floor."""

import csv
import json
import math

import mujoco
import numpy as np
import pytest

from suspension.analysis.floor import (
    Mechanism,
    default_fivebar,
    floor_deg,
    least_link_limit,
    mechanism_floor,
)
from suspension.analysis.floor_lifted import Cut, _Problem, centre_of_mass, lifted_floor, mass_model
from suspension.analysis.floor_phases import phase_table
from suspension.evaluation.cli import main
from suspension.evaluation.commands.floor import read_trace_csv
from suspension.settings import SettingsError
from suspension.sim.scene import build_spec


def test_pinned_floor_values_on_the_shipped_geometry() -> None:
    assert round(floor_deg(0.32), 2) == 14.61
    assert round(floor_deg(0.25), 2) == 10.92
    fp = mechanism_floor(0.32, Mechanism())
    assert fp is not None and fp.pitch_deg == floor_deg(0.32) and fp.wheel == "middle"


def test_floor_falls_weakly_as_the_link_range_grows() -> None:
    values = [mechanism_floor(0.32, Mechanism(link_limit_deg=lim)).pitch_deg for lim in (30.0, 37.0, 45.0)]
    assert values[0] >= values[1] >= values[2]
    assert values[2] < values[1] - 0.5  # a wider range really helps: the front link sits on its limit


def test_least_link_limit_brackets_the_target() -> None:
    target = 14.0
    need = least_link_limit(target, 0.32, bounds=(37.0, 45.0))
    assert need is not None and 37.0 < need < 45.0
    assert mechanism_floor(0.32, Mechanism(link_limit_deg=need)).pitch_deg <= target
    assert mechanism_floor(0.32, Mechanism(link_limit_deg=need - 0.3)).pitch_deg > target
    assert least_link_limit(1.0, 0.32, bounds=(37.0, 45.0)) is None


def test_unscaled_geometry_reproduces_the_shipped_rest_pose() -> None:
    shipped = default_fivebar().geometry
    again = Mechanism().geometry()
    for name in "ABCDEFR":
        assert np.allclose(getattr(again, name), getattr(shipped, name), atol=1e-12), name
    longer = Mechanism(bogie_scale=1.2).geometry()
    assert np.linalg.norm(np.subtract(longer.C, longer.B)) == pytest.approx(
        1.2 * np.linalg.norm(np.subtract(shipped.C, shipped.B))
    )


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"bogie_scale": 0.5}, "cannot close"),
        ({"wheel_radius": 0.4}, "overlap"),
        ({"link_scale": 2.0, "bogie_scale": 0.8}, "beyond the bogies' reach"),
    ],
)
def test_broken_five_bars_are_refused_with_the_reason(kwargs, reason) -> None:
    with pytest.raises(SettingsError, match=reason):
        Mechanism(**kwargs).geometry()


def test_cli_refuses_bad_input_before_writing(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["floor", "--bogie-scale", "0.5", "--out", str(out)]) == 2
    assert "cannot close" in capsys.readouterr().err
    assert main(["floor", "--sweep", "link_limit=37:100:10", "--out", str(out)]) == 2
    assert "link_limit=97" in capsys.readouterr().err
    assert main(["floor", "--heights", "0.32", "--lifted", "--margin", "0.5", "--out", str(out)]) == 2
    assert "margin=0.5 is out of range" in capsys.readouterr().err
    assert not out.exists()


def test_cli_sweep_target_and_figure(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    code = main(["floor", "--heights", "0.32", "--sweep", "link_limit=37,45", "--target", "20", "--out", str(out)])
    assert code == 0
    text = (out / "floor.md").read_text()
    assert "| 37 | 0.32 | 14.61 | middle" in text
    row = next(line for line in text.splitlines() if line.startswith("| 0.32 | 20 | +/-"))
    assert 5.0 < float(row.split("+/-")[1].split()[0]) < 37.0  # 20 deg needs less than the shipped range
    assert (out / "floor.png").read_bytes()[:4] == b"\x89PNG"


# ---------------------------------------------------------------- lifted wheel


def test_centre_of_mass_matches_mujoco_posed() -> None:
    mm = mass_model(10.0)
    model = build_spec(None, payload_kg=10.0).compile()
    data = mujoco.MjData(model)
    fb = default_fivebar()
    for tf, tr in ((0.3, -0.2), (-0.5, 0.1), (0.0, 0.4)):
        pose = fb.pose(tf, tr)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        for side in ("left", "right"):
            for joint, val in (
                (f"link_front_{side}", tf),
                (f"link_rear_{side}", tr),
                (f"bogie_front_{side}", float(pose.front_bogie) - tf),
                (f"bogie_rear_{side}", float(pose.rear_bogie) - tr),
            ):
                data.qpos[model.jnt_qposadr[model.joint(joint).id]] = val
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        chassis = model.body("chassis").id
        rel = data.subtree_com[chassis] - data.xpos[chassis]
        com = centre_of_mass(mm, Mechanism(), fb, np.array(tf), np.array(tr))
        assert np.allclose(com, [rel[0], rel[2]], atol=1e-9)


def test_lifted_floor_never_exceeds_the_grounded_floor_and_grows_with_the_margin() -> None:
    low = lifted_floor(0.32, 0.0, grid=61, path_points=9)
    high = lifted_floor(0.32, 0.1, grid=61, path_points=9)
    assert low.lifted_deg <= floor_deg(0.32) + 0.05
    assert low.lifted_deg <= low.grounded_deg
    assert high.lifted_deg >= low.lifted_deg
    assert abs(low.grounded_deg - floor_deg(0.32)) < 0.05  # two implementations of the grounded class
    assert low.binding is not None and low.binding.wheel == "middle"


def test_a_lifted_class_tightens_with_the_margin() -> None:
    # The front wheel on the face with the rear wheels lifted: stable on the front and middle wheels.
    cut = Cut(0, -0.15, 0.214, -1.0, 0.0, "face")
    vals = [_Problem(0.32, Mechanism(), 0.0, m, 61).least(cut, "L2")[0] for m in (0.0, 0.1, 0.3)]
    assert math.isfinite(vals[0])
    assert vals[0] <= vals[1] <= vals[2]
    assert vals[2] > vals[0]  # 30 cm of margin cannot be had on two contacts this close


# ---------------------------------------------------------------- phases


def _binding_trace(extra_deg: float = 0.0) -> tuple[dict[str, np.ndarray], float]:
    """Two samples with the middle wheel at the corner's top in the floor's own pose (then tilted more)."""
    fp = mechanism_floor(0.32, Mechanism())
    assert fp is not None
    face_x = 5.0
    pose = default_fivebar().pose(fp.theta_front, fp.theta_rear)
    rows = {k: [] for k in ("t", "x", "z", "pitch_true", "link_fl", "link_rl")}
    for i, th in enumerate((math.radians(fp.pitch_deg), math.radians(fp.pitch_deg + extra_deg))):
        c, s = math.cos(th), math.sin(th)
        mx, mz = pose.C
        rows["t"].append(0.02 * i)
        rows["x"].append(face_x + 0.0 - (mx * c - mz * s))
        rows["z"].append(0.47 - (mx * s + mz * c))
        rows["pitch_true"].append(th)
        rows["link_fl"].append(fp.theta_front)
        rows["link_rl"].append(fp.theta_rear)
    return {k: np.array(v) for k, v in rows.items()}, face_x


def test_phase_table_reads_the_floor_where_the_middle_wheel_climbs() -> None:
    trace, face_x = _binding_trace(2.0)
    rows = phase_table(trace, face_x, 0.32)
    assert [r.phase for r in rows] == ["middle"]
    assert rows[0].floor_deg == pytest.approx(floor_deg(0.32), abs=0.05)
    assert rows[0].gap_deg == pytest.approx(2.0, abs=0.05)


def test_results_directory_in_the_unit_header_format(tmp_path, capsys) -> None:
    trace, face_x = _binding_trace(1.0)
    res = tmp_path / "results"
    (res / "traces").mkdir(parents=True)
    from suspension.sim.scene import front_axle_x

    approach = face_x - front_axle_x()
    (res / "results.json").write_text(
        json.dumps({"scenario": {"scenario": "step", "rover": "fivebar", "step_height": 0.32, "approach": approach}})
    )
    header = ["t_s", "x_m", "z_m", "speed_mps", "pitch_true_deg", "link_rl_deg", "link_fl_deg", "closure_violation_mm"]
    with (res / "traces" / "mpc_seed0.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(2):
            w.writerow(
                [
                    trace["t"][i],
                    trace["x"][i],
                    trace["z"][i],
                    0.7,
                    math.degrees(trace["pitch_true"][i]),
                    math.degrees(trace["link_rl"][i]),
                    math.degrees(trace["link_fl"][i]),
                    0.5,
                ]
            )
    back = read_trace_csv(res / "traces" / "mpc_seed0.csv")
    for k in ("x", "pitch_true", "link_fl", "link_rl"):
        np.testing.assert_allclose(back[k], trace[k], rtol=1e-12)
    out = tmp_path / "out"
    assert main(["floor", "--heights", "0.32", "--results", str(res), "--out", str(out)]) == 0
    text = (out / "floor.md").read_text()
    assert "| mpc seed 0 | middle | 15.61 | 14.61 | 1.00 |" in text
    assert (out / "phases.png").read_bytes()[:4] == b"\x89PNG"
