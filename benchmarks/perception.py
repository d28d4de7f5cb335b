"""Terrain perception presets over the 32 cm step: error against range, at the wheels' arrival, and cost.

Drives the rover passively (torsion springs, 0.7 m/s) over the paper's 32 cm
step once, with the bmi088 IMU and the Kalman filter running in the closed
loop, and feeds the same sim to one :class:`TerrainPerception` per preset,
noise seed and attitude source: the true attitude, and the Kalman filter's
estimate (so the attitude error reaches the terrain estimate). The perception
reads the sim and never changes it, so every one sees the same traversal.

Reported, per preset and attitude source (median over seeds, worst in brackets):

* distance and height error (estimate - truth) at the moment the front, middle
  and rear wheel pairs reach the face (the pair's leading wheel centre within a
  wheel radius of it), and their RMS over the three moments;
* RMS distance and height error over the approach (true distance <= 3 m, until
  the front wheels reach the face), and steps in it with no face estimated;
* single-scan errors binned by the true distance to the face (0.5-3 m), and
  the fraction of scans in the bin that found the face;
* the cost of an update that takes a scan (ray cast, step estimator, fusion)
  and of one that only propagates, median microseconds.

Targets (``lidar`` with the Kalman attitude, median over seeds): distance RMS
over the approach <= 2 cm, distance error RMS over the three wheel pairs'
arrivals <= 2 cm (and over the front and middle ones), height error at each
arrival <= 1 cm, no approach step without a face. The face is out of the
scan's view by the middle and rear wheels' arrival and the wheels spin in the
stalls: the wheel contact sensing (relocalising the face when a wheel meets
it, contact-aware odometry; see the module docstring of
suspension.task.perception) is what holds the later arrivals.
Terrain preview (:mod:`suspension.task.preview`): on each of the existing
terrains (the 32 cm step square and yawed 10 deg with a 5 cm edge, the 32 cm
drop, the 20 cm asymmetric step, the seeded steps, 3 cm rough ground) one
passive traversal with the Kalman filter in the loop, and per preset and noise
seed a perception fed the filter's attitude: the preview's RMS error against
the map, ``perc_profile_rms_err_cm`` exactly as the episode metric computes it
(over the last 2.5 m of the approach to the first face; on rough ground every
step), median and worst over seeds; also the preview's own cost per scan (its
two ray casts and the returns' placement) and per update (map upkeep and query).
Target: ``lidar`` median <= 1 cm on every terrain.

Exits 1 when a target is missed, 2 on bad arguments.

    python benchmarks/perception.py [--seeds 5] [--out table.json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from suspension.evaluation.metrics import perception_errors
from suspension.sim.rover import RoverSim
from suspension.sim.scene import WHEEL_RADIUS
from suspension.task import rules
from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.perception import PRESETS, TerrainPerception
from suspension.task.preview import map_preview
from suspension.task.protocol import load as load_protocol
from suspension.task.scenario import Scenario

TARGET_PRESET = "lidar"
TARGET_ATTITUDE = "kalman"
TARGET_DISTANCE_RMS = 0.02
TARGET_HEIGHT = 0.01
RANGE_BINS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
PAIRS = {"front": (0, 3), "middle": (1, 4), "rear": (2, 5)}
"""Wheel indices of each pair, in the order of suspension.sim.scene.WHEELS."""
NO_FACE = 50.0
TARGET_PROFILE_RMS_CM = 1.0
PROFILE_TERRAINS: dict[str, dict[str, Any]] = {
    "step 32 cm": {"terrain": "step"},
    "step 32 cm, yaw 10 deg, edge 5 cm": {"terrain": "step", "face_yaw_deg": 10.0, "edge_radius": 0.05},
    "drop 32 cm": {"terrain": "drop"},
    "asymmetric step 20 cm": {"terrain": "asymmetric-step", "step_height": 0.2},
    "steps up to 25 cm": {"terrain": "steps", "step_height": 0.25},
    "rough 3 cm RMS": {"terrain": "rough", "roughness": 0.03},
    "ditch 40 cm wide, 20 cm deep": {"terrain": "ditch", "step_height": 0.2, "terrain_params": (("width", 0.4),)},
    "slope 15 deg, cross-slope 5 deg": {
        "terrain": "slope",
        "terrain_params": (("angle_deg", 15.0), ("cross_deg", 5.0), ("length", 2.0)),
    },
    "rocks (terrain world 8)": {"terrain_world": 8},
    "ISO road class C (terrain world 34)": {"terrain_world": 34},
}
"""The terrains the preview is measured on: Scenario fields, or ``terrain_world``: that terrain-protocol world's
terrain (its family and drawn parameters; the field's other draws, IMU mount error included, are not taken)."""


def _profile_scenario(terrain: dict[str, Any]) -> Scenario:
    """The scenario of a :data:`PROFILE_TERRAINS` entry (the bmi088 IMU and the Kalman filter as for all)."""
    if "terrain_world" not in terrain:
        return Scenario(**terrain)
    w = load_protocol("terrain").world(Scenario(), terrain["terrain_world"])
    return Scenario(terrain=w.terrain, step_height=w.step_height, terrain_params=w.terrain_params, seed=w.seed)


@dataclass
class Run:
    """One perception's record over the traversal."""

    preset: str
    attitude: str
    seed: int
    perception: TerrainPerception
    est: list[tuple[float, float]] = field(default_factory=list)
    scan_err: list[tuple[float, float, float]] = field(default_factory=list)  # true distance, d err, h err
    scan_miss: list[float] = field(default_factory=list)  # true distances of scans that missed the face
    cost_scan: list[float] = field(default_factory=list)
    cost_prop: list[float] = field(default_factory=list)


def traverse(seeds: int) -> tuple[list[Run], np.ndarray, dict[str, int], int]:
    """Run the passive traversal once with every perception attached."""
    sc = Scenario()  # the paper's 32 cm step, bmi088 IMU
    sim = RoverSim(sc.build_terrain(sc.seed), sc.plant(), actuation="passive")
    loop = ClosedLoop(sim, imu_noise=sc.imu_noise)
    runs = [Run("ideal", "truth", 0, TerrainPerception("ideal"))]
    for preset in PRESETS:
        if preset == "ideal":
            continue
        for attitude in ("truth", "kalman"):
            for seed in range(seeds):
                runs.append(Run(preset, attitude, seed, TerrainPerception(preset)))
    loop.reset(seed=sc.seed)
    for r in runs:
        r.perception.reset(seed=r.seed)
    face_x = sim.faces()[0].x
    truth: list[tuple[float, float]] = []
    moments = {k: -1 for k in PAIRS}
    steps = int(sc.limit() / sc.physics.control_dt)
    dt = 0.0
    for k in range(steps):
        if k > 0:
            loop.step(None)
            dt = sc.physics.control_dt
        true_pr = sim.chassis_pitch_roll()
        att = {"truth": true_pr, "kalman": (loop.estimate.pitch, loop.estimate.roll)}
        xw = sim.wheel_positions()[:, 0]
        for name, (a, b) in PAIRS.items():
            if moments[name] < 0 and max(xw[a], xw[b]) >= face_x - WHEEL_RADIUS:
                moments[name] = k
        nf = sim.next_face()
        d_true = nf.x - float(sim.chassis_position()[0]) if nf is not None else NO_FACE
        truth.append((d_true, nf.height if nf is not None else 0.0))
        for r in runs:
            before = r.perception.scans
            t0 = time.perf_counter_ns()
            out = r.perception.update(sim, *att[r.attitude], dt)
            cost = (time.perf_counter_ns() - t0) / 1e3
            r.est.append(out)
            if r.preset == "ideal":
                continue
            if r.perception.scans > before:
                r.cost_scan.append(cost)
                if nf is not None and 0.0 < d_true <= RANGE_BINS[-1]:
                    dets = [dd for dd in r.perception.last_detections if abs(dd.x - d_true) < 0.3]
                    if dets:
                        r.scan_err.append((d_true, dets[0].x - d_true, dets[0].height - nf.height))
                    else:
                        r.scan_miss.append(d_true)
            else:
                r.cost_prop.append(cost)
        if sim.next_face() is None and all(m >= 0 for m in moments.values()) and k > moments["rear"] + 25:
            break
    return runs, np.array(truth), moments, k + 1


def summarise(r: Run, truth: np.ndarray, moments: dict[str, int]) -> dict[str, Any]:
    est = np.array(r.est)
    n = len(truth)
    out: dict[str, Any] = {}
    for name, k in moments.items():
        if k < 0 or est[k, 0] >= NO_FACE:
            out[f"d_{name}"] = math.inf
            out[f"h_{name}"] = math.inf
        else:
            out[f"d_{name}"] = float(est[k, 0] - truth[k, 0])
            out[f"h_{name}"] = float(est[k, 1] - truth[k, 1])
    fm = [out["d_front"], out["d_middle"]]
    out["d_rms_front_middle"] = float(np.sqrt(np.mean(np.square(fm))))
    out["d_rms_moments"] = float(np.sqrt(np.mean(np.square([*fm, out["d_rear"]]))))
    window = np.arange(n)
    approach = (truth[:, 0] <= RANGE_BINS[-1]) & (window < moments["front"])
    seen = approach & (est[:, 0] < NO_FACE)
    err = est[seen] - truth[seen]
    out["d_rms_approach"] = float(np.sqrt(np.mean(err[:, 0] ** 2))) if len(err) else math.inf
    out["h_rms_approach"] = float(np.sqrt(np.mean(err[:, 1] ** 2))) if len(err) else math.inf
    out["missed_approach"] = int(approach.sum() - seen.sum())
    se = np.array(r.scan_err) if r.scan_err else np.zeros((0, 3))
    miss = np.array(r.scan_miss)
    bins = []
    for lo, hi in itertools.pairwise(RANGE_BINS):
        sel = se[(se[:, 0] >= lo) & (se[:, 0] < hi)] if len(se) else se
        nmiss = int(((miss >= lo) & (miss < hi)).sum()) if len(miss) else 0
        tot = len(sel) + nmiss
        bins.append(
            {
                "lo": lo,
                "hi": hi,
                "d_rms": float(np.sqrt(np.mean(sel[:, 1] ** 2))) if len(sel) else math.nan,
                "h_rms": float(np.sqrt(np.mean(sel[:, 2] ** 2))) if len(sel) else math.nan,
                "found": len(sel) / tot if tot else math.nan,
            }
        )
    out["bins"] = bins
    out["cost_scan_us"] = float(np.median(r.cost_scan)) if r.cost_scan else math.nan
    out["cost_prop_us"] = float(np.median(r.cost_prop)) if r.cost_prop else math.nan
    return out


def _timed(fn: Any, costs: list[float]) -> Any:
    """``fn`` recording each call's duration, us, into ``costs``."""

    def call(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter_ns()
        out = fn(*args, **kwargs)
        costs.append((time.perf_counter_ns() - t0) / 1e3)
        return out

    return call


def profile_traverse(terrain: dict[str, Any], seeds: int) -> dict[str, Any]:
    """One passive traversal of ``terrain`` with a lidar and a stereo perception per seed (Kalman attitude).

    Returns, per preset, the per-seed ``perc_profile_rms_err_cm`` (the episode metric's own function on a
    trace of this traversal) and the preview's cost per scan and per update, us.
    """
    sc = _profile_scenario(terrain)  # bmi088 IMU and the Kalman filter, ideal perception in the loop itself
    loop = build_loop(sc, "passive", sc.seed)
    loop.reset(seed=sc.seed, speed=sc.speed)
    sim = loop.sim
    perceptions = {(p, s): TerrainPerception(p) for p in PRESETS if p != "ideal" for s in range(seeds)}
    scan_cost: dict[str, list[float]] = {p: [] for p, _ in perceptions}
    update_cost: dict[str, list[float]] = {p: [] for p, _ in perceptions}
    for (preset, seed), perc in perceptions.items():
        perc.reset(seed=seed)
        pm = perc.preview_map
        pm.scan = _timed(pm.scan, scan_cost[preset])  # type: ignore[method-assign]
        pm.update = _timed(pm.update, update_cost[preset])  # type: ignore[method-assign]
    faces = sim.faces()
    face_x = faces[0].x if faces else None
    cols: dict[str, list[float]] = {k: [] for k in ("distance_true", "front_axle_x", "middle_axle_x", "rear_axle_x")}
    errs: dict[tuple[str, int], list[float]] = {k: [] for k in perceptions}
    # On a ditch, the error outside the cells whose ground lies in it (below the platforms): what the sensor can
    # see, apart from the floor no ray reaches until the sensor is within 0.53 w / d of the edge.
    ditch = getattr(sim.terrain, "name", "") == "ditch"
    errs_out: dict[tuple[str, int], list[float]] = {k: [] for k in perceptions}
    finish, cross, dt = sim.finish_x(), None, 0.0
    for k in range(int(sc.limit() / sc.physics.control_dt)):
        if k > 0:
            loop.step(None)
            dt = sc.physics.control_dt
        pos = sim.chassis_position()
        truth = map_preview(sim.terrain, pos)
        wx = sim.wheel_x()
        cols["distance_true"].append(face_x - float(pos[0]) if face_x is not None else NO_FACE)
        for name, (a, b) in zip(("front", "middle", "rear"), PAIRS.values(), strict=True):
            cols[f"{name}_axle_x"].append(max(wx[a], wx[b]))
        for key, perc in perceptions.items():
            perc.update(sim, loop.estimate.pitch, loop.estimate.roll, dt)
            e = perc.preview_map.preview - truth
            errs[key].append(math.sqrt(float(np.mean(e * e))))
            if ditch:
                errs_out[key].append(math.sqrt(float(np.mean(np.where(truth < truth.max() - 0.01, 0.0, e) ** 2))))
        if face_x is not None and cols["front_axle_x"][-1] >= face_x - WHEEL_RADIUS:
            break  # the approach is over
        if cross is None and all(x > finish for x in wx):
            cross = k
        if cross is not None and k - cross >= rules.SETTLE_TIME / sc.physics.control_dt:
            break
    trace = {c: np.array(v) for c, v in cols.items()}
    trace.update(distance_est=trace["distance_true"], height_est=np.zeros(len(trace["distance_true"])))
    trace["height_true"] = trace["height_est"]
    out: dict[str, Any] = {}
    for preset in scan_cost:
        rms = [
            perception_errors({**trace, "profile_err": np.array(errs[(preset, s)])}, face_x)["profile_rms"]
            for s in range(seeds)
        ]
        out[preset] = {
            "rms_cm": rms,
            "rms_outside_ditch_cm": [
                perception_errors({**trace, "profile_err": np.array(errs_out[(preset, s)])}, face_x)["profile_rms"]
                for s in range(seeds)
            ]
            if ditch
            else None,
            "scan_us": float(np.median(scan_cost[preset])),
            "update_us": float(np.median(update_cost[preset])),
        }
    return out


def profile_table(seeds: int) -> tuple[list[dict[str, Any]], list[str]]:
    """The preview's error on every terrain of :data:`PROFILE_TERRAINS`, printed; (rows, targets missed)."""
    rows, failures = [], []
    print(
        "\nTerrain preview, perc_profile_rms_err_cm (the episode metric: over the last 2.5 m of the approach; "
        f"rough: every step), Kalman attitude, median over {seeds} seeds [worst]"
    )
    print(f"{'terrain':36s} | {'lidar':>15s} | {'stereo':>15s}")
    costs: dict[str, list[tuple[float, float]]] = {}
    for name, terrain in PROFILE_TERRAINS.items():
        res = profile_traverse(terrain, seeds)
        cells = []
        for preset, r in res.items():
            med, worst = float(np.median(r["rms_cm"])), float(np.max(r["rms_cm"]))
            cells.append(f"{med:6.2f} [{worst:5.2f}]")
            rows.append({"terrain": name, "preset": preset, "median_cm": med, "worst_cm": worst, **r})
            costs.setdefault(preset, []).append((r["scan_us"], r["update_us"]))
            if preset == TARGET_PRESET and not med <= TARGET_PROFILE_RMS_CM:
                failures.append(f"preview RMS on {name} {med:.2f} cm > {TARGET_PROFILE_RMS_CM:.0f}")
        print(f"{name:36s} | {cells[0]:>15s} | {cells[1]:>15s}", flush=True)
        if res[TARGET_PRESET]["rms_outside_ditch_cm"] is not None:
            out = [float(np.median(res[p]["rms_outside_ditch_cm"])) for p in res]
            print(f"{'  the same outside the ditch cells':36s} | {out[0]:6.2f}          | {out[1]:6.2f}", flush=True)
    for preset, c in costs.items():
        scan, upd = np.median([a for a, _ in c]), np.median([b for _, b in c])
        print(f"preview cost, {preset:6s}: {scan:6.1f} us per scan (its rays and returns), {upd:5.1f} us per update")
    return rows, failures


def _nanmedian(v: list[float]) -> float:
    finite = [x for x in v if math.isfinite(x)]
    return float(np.median(finite)) if finite else math.nan


def _cm(x: float) -> str:
    return "  lost" if not math.isfinite(x) else f"{100 * x:+6.2f}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5, help="noise seeds per preset and attitude source (default 5)")
    p.add_argument("--out", default=None, help="write the table as JSON here")
    p.add_argument("--preview-only", action="store_true", help="only the terrain preview's table")
    args = p.parse_args(argv)
    if not 1 <= args.seeds <= 50:
        print(f"--seeds={args.seeds} is out of range: allowed 1 to 50", file=sys.stderr)
        return 2
    if args.preview_only:
        _, missed = profile_table(args.seeds)
        if missed:
            print("TARGETS MISSED (lidar): " + "; ".join(missed))
        return 1 if missed else 0
    t0 = time.time()
    runs, truth, moments, steps = traverse(args.seeds)
    print(
        f"passive traversal of the 32 cm step, {steps} control steps, {len(runs)} perceptions, "
        f"{time.time() - t0:.1f} s; wheels reach the face at steps {moments}",
        file=sys.stderr,
    )
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in runs:
        groups.setdefault((r.preset, r.attitude), []).append(summarise(r, truth, moments))
    keys = [
        "d_front",
        "h_front",
        "d_middle",
        "h_middle",
        "d_rear",
        "h_rear",
        "d_rms_front_middle",
        "d_rms_moments",
        "d_rms_approach",
        "h_rms_approach",
        "missed_approach",
        "cost_scan_us",
        "cost_prop_us",
    ]
    table: list[dict[str, Any]] = []
    for (preset, att), rows in groups.items():
        med = {k: float(np.median([r[k] for r in rows])) for k in keys}
        worst = {k: float(max((r[k] for r in rows), key=abs)) for k in keys}
        bins = []
        for i in range(len(RANGE_BINS) - 1):
            bins.append(
                {k: _nanmedian([r["bins"][i][k] for r in rows]) for k in ("lo", "hi", "d_rms", "h_rms", "found")}
            )
        table.append(
            {"preset": preset, "attitude": att, "seeds": len(rows), "median": med, "worst": worst, "bins": bins}
        )
    hdr = (
        f"{'preset':7s} {'attitude':8s} | error at arrival (cm), distance / height: {'front':>15s} {'middle':>15s} "
        f"{'rear':>15s} | approach RMS (cm): {'dist':>5s} {'height':>6s} {'missed':>6s}"
    )
    print(f"Median over {args.seeds} seeds (the target line below also gives the worst seed).")
    print(hdr)
    print("-" * len(hdr))
    for row in table:
        m = row["median"]
        arr = " ".join(f"{_cm(m['d_' + w])}/{_cm(m['h_' + w])}" for w in PAIRS)
        print(
            f"{row['preset']:7s} {row['attitude']:8s} | {'':42s}{arr} | {'':18s} {100 * m['d_rms_approach']:5.2f} "
            f"{100 * m['h_rms_approach']:6.2f} {m['missed_approach']:6.0f}"
        )
    print()
    print(
        "Single-scan error against the true distance to the face (median over seeds of the bin's RMS, cm; "
        "found: share of scans that saw the face)"
    )
    bh = " ".join(f"{b:>17s}" for b in (f"{lo:.1f}-{hi:.1f} m" for lo, hi in itertools.pairwise(RANGE_BINS)))
    print(f"{'preset':7s} {'attitude':8s} | {bh}   (dist / height / found)")
    for row in table:
        if row["preset"] == "ideal":
            continue
        cells = " ".join(f"{100 * b['d_rms']:5.2f}/{100 * b['h_rms']:5.2f}/{b['found']:4.2f}" for b in row["bins"])
        print(f"{row['preset']:7s} {row['attitude']:8s} | {cells}")
    print()
    for row in table:
        if row["preset"] != "ideal" and row["attitude"] == "truth":
            m = row["median"]
            print(
                f"cost per update, {row['preset']:6s}: with a scan {m['cost_scan_us']:6.1f} us, "
                f"propagating only {m['cost_prop_us']:5.1f} us (median)"
            )
    target = next(r for r in table if r["preset"] == TARGET_PRESET and r["attitude"] == TARGET_ATTITUDE)
    m, w = target["median"], target["worst"]
    print(
        f"\n{TARGET_PRESET}/{TARGET_ATTITUDE}: distance RMS over the approach {100 * m['d_rms_approach']:.2f} cm "
        f"(worst {100 * w['d_rms_approach']:.2f}); over the front and middle arrivals "
        f"{100 * m['d_rms_front_middle']:.2f} cm (worst {100 * abs(w['d_rms_front_middle']):.2f}); over all three "
        f"{100 * m['d_rms_moments']:.2f} cm (worst {100 * abs(w['d_rms_moments']):.2f}); height at the arrivals "
        + ", ".join(f"{w_}: {_cm(m['h_' + w_])}" for w_ in PAIRS)
        + " cm"
    )
    failures = []
    if not m["d_rms_approach"] <= TARGET_DISTANCE_RMS:
        failures.append(f"approach distance RMS {100 * m['d_rms_approach']:.2f} cm > {100 * TARGET_DISTANCE_RMS:.0f}")
    if not m["d_rms_front_middle"] <= TARGET_DISTANCE_RMS:
        failures.append(
            f"front/middle arrival distance RMS {100 * m['d_rms_front_middle']:.2f} cm > "
            f"{100 * TARGET_DISTANCE_RMS:.0f}"
        )
    if not m["d_rms_moments"] <= TARGET_DISTANCE_RMS:
        failures.append(
            f"arrival distance RMS over all three pairs {100 * m['d_rms_moments']:.2f} cm > "
            f"{100 * TARGET_DISTANCE_RMS:.0f}"
        )
    for w_ in PAIRS:
        if not abs(m["h_" + w_]) <= TARGET_HEIGHT:
            failures.append(f"height error at the {w_} arrival {_cm(m['h_' + w_])} cm > {100 * TARGET_HEIGHT:.0f}")
    if m["missed_approach"] > 0:
        failures.append(f"{m['missed_approach']:.0f} approach steps without a face")
    ideal = next(r for r in table if r["preset"] == "ideal")["median"]
    if any(ideal[k] != 0.0 for k in ("d_front", "h_front", "d_middle", "d_rear", "d_rms_approach")):
        failures.append("ideal preset is not exact")
    profile_rows, profile_failures = profile_table(args.seeds)
    failures += profile_failures
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"table": table, "moments": moments, "preview": profile_rows}, fh, indent=1)
    if failures:
        print("TARGETS MISSED (lidar): " + "; ".join(failures))
        return 1
    print(
        f"targets met (lidar, Kalman attitude: distance RMS <= {100 * TARGET_DISTANCE_RMS:.0f} cm over the approach "
        f"and over the front, middle and rear arrivals, height <= {100 * TARGET_HEIGHT:.0f} cm at each arrival; "
        f"preview RMS <= {TARGET_PROFILE_RMS_CM:.0f} cm on every terrain)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
