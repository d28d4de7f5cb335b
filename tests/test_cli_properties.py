"""Property tests: every flag of every subcommand, fed bad values, exits 2 without a traceback and writes nothing."""

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from suspension.evaluation.cli import main

# Numeric flags and their allowed ranges (inclusive); values outside, NaN, inf and text must be refused.
NUMERIC = {
    "--step-height": (0.0, 0.45),
    "--roughness": (0.0, 0.1),
    "--speed": (0.05, 2.0),
    "--friction": (0.05, 3.0),
    "--payload-kg": (0.0, 30.0),
    "--spring-rate": (0.0, 1e4),
    "--seed": (0, 2**31 - 1),
}
COUNTS = {"--episodes": (1, 1000), "--seeds": (1, 1000), "--jobs": (1, 256)}
VALID_WORDS = {"step", "drop", "rough", "steps", "fivebar", "ideal", "bmi088", "kalman", "table", "json", "csv"}
VALID_WORDS |= {"markdown", "local", "ray", "truth", "mpu6050", "adis16470", "accel_tilt"}
VALID_WORDS |= {"paper", "field"}
CHOICES = ("--protocol", "--scenario", "--rover", "--imu-noise", "--estimator", "--format", "--backend", "--metric")

# (subcommand argv prefix, flags it takes)
SUBCOMMANDS = {
    ("run",): [
        *NUMERIC,
        "--episodes",
        "--jobs",
        "--protocol",
        "--scenario",
        "--rover",
        "--imu-noise",
        "--estimator",
        "--format",
    ],
    ("sweep", "speed=0.5,0.7"): [*NUMERIC, "--seeds", "--jobs", "--scenario", "--rover", "--backend", "--metric"],
    ("suite",): ["--speed", "--friction", "--payload-kg", "--spring-rate", "--seed", "--seeds", "--jobs", "--backend"],
    ("video", "v.png"): [*NUMERIC, "--scenario", "--rover", "--imu-noise"],
    ("view",): [*NUMERIC, "--scenario", "--imu-noise", "--realtime", "--max-seconds"],
}
EXTRA_RANGES = {"--realtime": (0.01, 100.0), "--max-seconds": (0.1, 86400.0)}

CASES = [(prefix, flag) for prefix, flags in SUBCOMMANDS.items() for flag in flags]


def _outside(lo: float, hi: float, integer: bool) -> st.SearchStrategy[str]:
    if integer:
        nums = st.one_of(st.integers(max_value=int(lo) - 1), st.integers(min_value=int(hi) + 1))
        return st.one_of(nums.map(str), st.sampled_from(["1.5", "x", "", "--", "1e3x"]))
    span = max(hi - lo, 1.0)
    below = st.floats(min_value=lo - 1e6 * span, max_value=lo, exclude_max=True, allow_nan=False)
    above = st.floats(min_value=hi, max_value=hi + 1e6 * span, exclude_min=True, allow_nan=False)
    return st.one_of(
        below.filter(lambda v: v < lo).map(repr),
        above.filter(lambda v: v > hi).map(repr),
        st.sampled_from(["nan", "inf", "-inf", "abc", "", "1,5"]),
    )


def bad_value(flag: str) -> st.SearchStrategy[str]:
    """A value that flag must refuse."""
    if flag in CHOICES:
        return st.text(alphabet="abcxyz-_019", min_size=1, max_size=12).filter(lambda s: s not in VALID_WORDS)
    lo, hi = {**NUMERIC, **COUNTS, **EXTRA_RANGES}[flag]
    return _outside(lo, hi, integer=flag in COUNTS or flag == "--seed")


class Simulated(AssertionError):
    """Bad input reached a simulation."""


@pytest.fixture(autouse=True)
def no_simulation(monkeypatch):
    """Bad input must be refused before any episode runs: running one fails the test at once."""

    def refuse(*args, **kwargs):
        raise Simulated("a simulation started on bad input")

    monkeypatch.setattr("suspension.evaluation.commands.common.evaluate", refuse)
    monkeypatch.setattr("suspension.evaluation.sweep.run_jobs", refuse)
    monkeypatch.setattr("suspension.evaluation.suite.run_jobs", refuse)
    monkeypatch.setattr("suspension.task.loop.build_loop", refuse)


@pytest.mark.parametrize(("prefix", "flag"), CASES, ids=[f"{p[0]}{f}" for p, f in CASES])
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_flag_refuses_bad_values(capsys, tmp_path_factory, prefix, flag, data):
    value = data.draw(bad_value(flag), label=flag)
    workdir = tmp_path_factory.mktemp("cli")
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        argv = [*prefix, f"{flag}={value}"]
        if prefix[0] in ("run", "sweep", "suite"):
            argv += ["--out", "out", "--no-progress"]
        code = main(argv)
        err = capsys.readouterr().err
    finally:
        os.chdir(cwd)
    assert code == 2, (argv, err)
    assert "Traceback" not in err
    assert "error" in err
    assert list(workdir.iterdir()) == [], "nothing may be written on bad input"


@pytest.mark.parametrize("flag", sorted(NUMERIC))
def test_the_ranges_here_are_the_codes(capsys, flag):
    # The property above assumes these ranges: their edges must pass validation (the fixture then
    # stops the run), and a step past an edge must not, so a range changed in the code fails here.
    lo, hi = NUMERIC[flag]
    for edge in (lo, hi):
        with pytest.raises(Simulated):
            main(["run", f"{flag}={edge}", "--no-progress"])
    past = hi + 1 if flag == "--seed" else hi * 1.01 + 0.01
    assert main(["run", f"{flag}={past}", "--no-progress"]) == 2
    capsys.readouterr()
