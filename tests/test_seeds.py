"""Several seeds: parsing, per-seed records that count failures, rliable's aggregate, the CLI's refusals."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from suspension.settings import SettingsError
from suspension.training.cli import main as train_main
from suspension.training.seeds import (
    TestWorlds,
    parse_seeds,
    rliable_aggregate,
    seed_record,
    ship,
    summary_markdown,
)


def _rows(peaks, outcome="stalled"):
    return [
        {
            "seed": i,
            "outcome": "crossed" if math.isfinite(p) else outcome,
            "crossed": math.isfinite(p),
            "peak_pitch_deg": p,
            "peak_roll_deg": 0.1,
            "floor_deg": 14.61,
        }
        for i, p in enumerate(peaks)
    ]


def test_parse_seeds_forms_and_refusals():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("3") == [3]
    assert parse_seeds("0,2, 5-6") == [0, 2, 5, 6]
    for bad in ("", "a", "4-2", "0,0", "-1", "0-100"):
        with pytest.raises(SettingsError, match="--seeds"):
            parse_seeds(bad)


def test_test_worlds_are_test_seeds_only():
    assert TestWorlds(episodes=20).text() == "field protocol, 0.32 m, test worlds 0-19"
    with pytest.raises(SettingsError, match="test episodes"):
        TestWorlds(episodes=1001)


def test_seed_record_counts_failures_and_pairs_only_shared_crossings():
    passive = _rows([17.0] * 20)
    pid = _rows([15.0] * 20)
    policy = _rows([14.5] * 19 + [float("nan")])
    rec = seed_record(policy, {"passive": passive, "pid": pid})
    assert rec["crossed"] == 19 and rec["failures"] == {"stalled": 1}
    assert rec["mean_peak_pitch_deg"] == pytest.approx(14.5)
    assert rec["minus_pid"]["mean"] == pytest.approx(-0.5) and rec["minus_pid"]["excluded"] == 1
    assert rec["meets_success"] and rec["meets_peak"]  # 19/20 = 95 %, under 1.05 x 14.61 = 15.34 deg
    assert rec["at_or_below_pid"]


@pytest.mark.parametrize(
    "peaks, success, peak",
    [([14.5] * 18 + [float("nan")] * 2, False, True), ([15.4] * 20, True, False), ([15.3] * 20, True, True)],
)
def test_seed_targets_flip_with_the_claim(peaks, success, peak):
    rec = seed_record(_rows(peaks), {"passive": _rows([17.0] * 20), "pid": _rows([15.0] * 20)})
    assert (rec["meets_success"], rec["meets_peak"]) == (success, peak)
    assert rec["peak_target_deg"] == pytest.approx(1.05 * 14.61)


def test_rliable_aggregate_is_seeded_and_skips_failures():
    rng = np.random.default_rng(0)
    m = 14.0 + rng.random((5, 20))
    m[0, 3] = np.nan
    a, b = rliable_aggregate(m), rliable_aggregate(m)
    assert a == b
    assert a["success"]["value"] == pytest.approx(99 / 100)
    iqm = a["iqm_peak_pitch_deg"]
    assert 14.0 < iqm["interval"][0] <= iqm["value"] <= iqm["interval"][1] < 15.0
    # One seed: the bootstrap over seeds has nothing to resample; no interval rather than a zero-width one.
    one = rliable_aggregate(m[:1])
    assert all(math.isnan(v) for v in one["iqm_peak_pitch_deg"]["interval"] + one["success"]["interval"])
    assert 14.0 < one["iqm_peak_pitch_deg"]["value"] < 15.0


def test_summary_says_missed_for_a_seed_below_target():
    from suspension.training.seeds import aggregate

    refs = {"passive": _rows([17.0] * 4), "pid": _rows([15.0] * 4)}
    runs = [
        {"seed": 0, "rows": _rows([14.0] * 4), "wall_s": 60.0, "policy": "a"},
        {"seed": 1, "rows": _rows([14.0, 14.0, float("nan"), 14.0]), "wall_s": 60.0, "policy": "b"},
    ]
    s = aggregate("sac", runs, refs, TestWorlds(episodes=4))
    md = summary_markdown(s)
    assert s["targets"]["seeds_meeting"] == 1
    assert "| 1 | final | 3/4 | stalled 1 |" in md and "MISSED" in md and "1/2 seeds" in md


def test_comparison_states_each_runs_kept_step_and_minutes(tmp_path):
    from suspension.training.seeds import aggregate, compare_markdown

    refs = {"passive": _rows([17.0] * 4), "pid": _rows([15.0] * 4)}
    runs = []
    for seed, (step, wall) in enumerate(((30_000, 600.0), (50_000, 1200.0), (70_000, 3000.0))):
        policy = tmp_path / f"s{seed}" / "best_model.zip"
        policy.parent.mkdir()
        policy.write_bytes(b"")
        policy.with_suffix(".json").write_text(json.dumps({"timesteps": step}))
        runs.append({"seed": seed, "rows": _rows([14.0] * 4), "wall_s": wall, "policy": str(policy)})
    md = compare_markdown({"runs/x": aggregate("sac", runs, refs, TestWorlds(episodes=4))})
    row = next(line for line in md.splitlines() if line.startswith("| runs/x |"))
    # Medians over the three seeds: kept at 50,000 steps, 20.0 minutes per seed.
    assert "| 3 | 0/3 | 50,000 | 20.0 |" in row


@pytest.mark.parametrize(
    "flags, match",
    [
        (["--seeds", "0-1", "--seed", "3"], "--seed and --seeds"),
        (["--algo", "td3", "--seeds", "0-1", "--ship"], "--ship ships the SAC policy"),
        (["--jobs", "2"], "need --seeds"),
        (["--seeds", "x"], "--seeds 'x'"),
        (["--seeds", "0", "--test-episodes", "0"], "test episodes"),
        (["--seeds", "0", "--jobs", "0"], "--jobs 0"),
    ],
)
def test_cli_refuses_bad_seed_flags_writing_nothing(flags, match, tmp_path, capsys):
    out = tmp_path / "run"
    assert train_main([*flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not out.exists()


def test_ship_writes_the_runs_own_record(tmp_path):
    run = tmp_path / "seed_0"
    run.mkdir()
    (run / "best_model.zip").write_bytes(b"zip")
    record = {"command": ["suspension-train", "--algo", "sac", "--seeds", "0"], "config": {"train": {"seed": 0}}}
    (run / "best_model.json").write_text(json.dumps(record))
    (run / "test.json").write_text(json.dumps({"rows": []}))
    dest = tmp_path / "policies"
    dest.mkdir()
    paths = ship(run, dest)
    meta = json.loads(Path(paths[1]).read_text())
    assert meta["command"] == "suspension-train --algo sac --seeds 0" and meta["seed"] == 0
    assert meta["kept"] == "best_model.zip" and meta["test"] == {"rows": []}
    assert (dest / "sac_step.zip").read_bytes() == b"zip"


@pytest.mark.slow
def test_two_seeds_train_test_and_aggregate_end_to_end(tmp_path, capsys):
    from test_training import _tiny_yaml

    conf = _tiny_yaml(tmp_path)
    out = tmp_path / "runs"
    flags = ["--config", str(conf), "--seeds", "0-1", "--jobs", "2", "--test-episodes", "1", "--out", str(out)]
    assert train_main(flags) == 0
    stdout = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["seeds"]) == {"0", "1"} and set(summary["references"]) == {"passive", "pid"}
    for k in (0, 1):
        test = json.loads((out / f"seed_{k}" / "test.json").read_text())
        assert [r["seed"] for r in test["rows"]] == [0] and test["worlds"].endswith("test worlds 0-0")
        assert json.loads((out / f"seed_{k}" / "config.json").read_text())["config"]["train"]["seed"] == k
    assert "| passive | | 1/1 |" in stdout and (out / "summary.md").is_file()
    assert "train seeds 1000-9999; validation seeds 10000-19999; test seeds 0-999" in stdout


@pytest.mark.slow
def test_the_same_seed_trains_the_same_policy_bit_for_bit(tmp_path):
    import csv

    import torch
    from test_training import _tiny

    from suspension.controllers.sac import load_model
    from suspension.training.train import train

    cfg = _tiny("sac")

    def run(name):
        out = tmp_path / name
        train("sac", cfg, out, argv=["test"], progress=False)
        with (out / "curves.csv").open() as fh:
            rows = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]
        return rows, load_model(out / "final_model.zip").policy.state_dict()

    (rows_a, params_a), (rows_b, params_b) = run("a"), run("b")
    assert rows_a == rows_b and len(rows_a) > 2
    assert all(torch.equal(params_a[k], params_b[k]) for k in params_a)
