"""Linearised MPC on chassis pitch and roll with a terrain preview, solved as a sparse QP.

Three modules, each with the equations it implements in its docstring:
:mod:`suspension.controllers.mpc_model`, the quasi-static kinematic model, the
preview's planned wheel heights and the linearisation about the previous plan
(CasADi's exact Jacobians, the stage function compiled once per process);
:mod:`suspension.controllers.mpc_qp`, the QP over the horizon (cost,
constraints, the Riccati terminal weight; OSQP set up once, or any qpsolvers
backend); and this one, the settings, the controller (each step: the fault
monitor, the stages about the shifted previous plan, the reference, the solve,
the first move projected onto the hard limits) and its factories.

Reference. The QP's effort term pulls towards ``u_ref``: with ``reference: plan``
(the default) the MPC's own quasi-static posture plan (:mod:`suspension.sim.posture`:
the smoothest poses along the climb whose pitch stays within the floor, from the
floor's own search) at each stage's planned climb progress ``s = sum_i (lambda_i - r) / h``;
or the rest pose; or (``reference: schedule``) the PID's pose schedule. A plan is
built while the rover approaches the face, one climb point's least-pitch search per
control period from the moment a face up is perceived (:class:`~suspension.sim.posture.PlanBuild`:
135 periods, 2.7 s at 50 Hz; no period pays for a whole plan, 0.5 s, as it did when
the plan was built inside one call); a height within one 5 mm grid step of a ready plan
is not built (that plan serves); until it is handed over the nearest height's
ready plan stands in, or the rest pose.

Terrain (:mod:`suspension.controllers.terrain_mode`). The QP runs where the
preview shows a square face across both tracks; elsewhere (no face, one track
stepping up, a ramp, rocks) the servos act as levelling springs.

Faults (:mod:`suspension.controllers.monitor`). The MPC watches its links'
tracking and the IMU's health. A link found stuck is held at the angle
measured when it was flagged and the QP is no longer solved: the other three
links are driven as the passive rover's springs (the monitor's
``spring_command``; with a stuck rear link, planning around it pinned crossed
15 of 24 training worlds, the springs 22: the monitor's docstring). With
``MonitorSettings(springs=False)`` the held link is pinned in the QP instead
(its box bounds collapse to that angle at every stage, so the plan moves the
other three links knowing it will not move). One that does not follow but
moves (limp) is reported and planned for as before; an encoder step (a bias)
is measured and subtracted from the encoder before the model sees it. While
the IMU is stale or
implausible, the attitude feedback is dropped (``b = 0``: the plan runs on the
kinematic model alone) and the last trusted pitch and roll stand in for the
estimate in the preview. A solver failure falls back on the shifted previous
plan; a non-finite command is never returned.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from suspension.controllers.monitor import FaultMonitor, MonitorSettings
from suspension.controllers.mpc_model import _SIDES, STAGE_ROWS, KinematicModel, Stages, _view, planned_height
from suspension.controllers.mpc_qp import QP, lqr_terminal
from suspension.controllers.terrain_mode import FaceGate, Leveller, TerrainSettings, deadband
from suspension.settings import check_choice, check_range, load_yaml
from suspension.sim.kinematics import LINK_LIMIT
from suspension.sim.posture import PlanBuild, PosturePlan, shipped_search_grid
from suspension.sim.scene import WHEEL_RADIUS
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.types import Array

CONFIG_DIR = Path(__file__).with_name("configs")
DEFAULT_CONFIG = CONFIG_DIR / "mpc.yaml"
QP_SOLVERS = ("osqp", "clarabel", "daqp", "quadprog", "proxqp", "piqp", "highs", "cvxopt", "ecos", "scs")
"""Solver names accepted: ``osqp`` is OSQP's own API, the rest go through qpsolvers."""
TERMINALS = ("dare", "none")
REFERENCES = ("plan", "rest", "schedule")
_PARTNER = {0: 2, 2: 0, 1: 3, 3: 1}  # the other link of each link's five-bar
PLAN_HEIGHT_STEP_MM = 5
"""Grid of step heights, mm, the posture plans are built on (the paper's 320 mm lies on it)."""


@dataclass(frozen=True)
class MPCSettings:
    """Horizon, weights, limits and solver of the MPC."""

    horizon: int = 50
    """Prediction steps N (N * dt is the preview, s)."""
    dt: float | None = None
    """Model step, s; ``None`` (the default): the control period the closed loop hands over (``obs.dt``)."""
    q_pitch: float = 100.0
    """Weight on predicted pitch, per rad^2."""
    q_roll: float = 100.0
    """Weight on predicted roll, per rad^2."""
    q_contact: float = 300.0
    """Weight on wheels off their planned surfaces (the least-squares residual), per m^2."""
    r_effort: float = 0.05
    """Weight on link angles away from ``u_rest``, per rad^2."""
    r_rate: float = 2.0
    """Weight on the change of link angles per step, per rad^2."""
    rate_limit: float = 6.0
    """Largest link-angle rate, rad/s."""
    reach_margin: float = 0.01
    """Margin kept inside the five-bar's reachable |BD| interval, m."""
    ramp_length: float = 0.3
    """How far before the face (beyond a wheel radius) a wheel starts to be lifted, m."""
    ramp_end: float = 0.0
    """Where past the face the planned lift reaches the top, m."""
    bias_decay: float = 0.1
    """Time constant, s, over which the measured-minus-modelled attitude fades along the horizon (0: not used)."""
    reference: str = "plan"
    """What ``r_effort`` pulls the links towards: ``plan``, the MPC's own quasi-static posture plan
    (:func:`suspension.sim.posture.plan_postures`: the smoothest poses whose pitch stays within the
    floor) at each stage's planned climb progress; ``rest`` (zero); or ``schedule``, the pose schedule
    of ``configs/pid.yaml`` (the PID's feedforward on the obstacle distance) at each stage's predicted distance."""
    terminal: str = "dare"
    """Terminal weight: ``dare`` (Riccati solution of the unconstrained problem) or ``none``."""
    solver: str = "osqp"
    """QP solver: ``osqp`` (its own API, set up once) or a qpsolvers name (clarabel, daqp, quadprog, ...)."""
    max_iter: int = 200
    """OSQP iteration cap per solve."""
    time_limit: float = 0.0
    """OSQP wall-time cap per solve, s (0, the default: none, so reruns are bit for bit)."""
    eps_abs: float = 1e-4
    """OSQP absolute tolerance."""
    eps_rel: float = 1e-4
    """OSQP relative tolerance."""
    terrain: TerrainSettings = field(default_factory=TerrainSettings.load)
    """Where the QP runs (a square face on the preview) and the levelling springs elsewhere
    (:mod:`suspension.controllers.terrain_mode`)."""

    def __post_init__(self) -> None:
        check_range("horizon", self.horizon, 1, 500)
        if int(self.horizon) != self.horizon:
            raise ValueError(f"horizon={self.horizon!r} must be a whole number of steps")
        if self.dt is not None:
            check_range("dt", self.dt, 1e-3, 0.5, unit="s")
        for name in ("q_pitch", "q_roll", "q_contact", "r_effort"):
            check_range(name, getattr(self, name), 0.0, 1e8)
        check_range("r_rate", self.r_rate, 1e-9, 1e8)
        check_range("rate_limit", self.rate_limit, 0.01, 100.0, unit="rad/s")
        check_range("reach_margin", self.reach_margin, 0.0, 0.2, unit="m")
        check_range("ramp_length", self.ramp_length, 0.0, 2.0, unit="m")
        check_range("ramp_end", self.ramp_end, -0.15, 1.0, unit="m")
        check_range("bias_decay", self.bias_decay, 0.0, 100.0, unit="s")
        check_choice("terminal", self.terminal, TERMINALS)
        check_choice("reference", self.reference, REFERENCES)
        check_choice("solver", self.solver, QP_SOLVERS)
        check_range("max_iter", self.max_iter, 1, 100000)
        check_range("time_limit", self.time_limit, 0.0, 1.0, unit="s")
        check_range("eps_abs", self.eps_abs, 1e-12, 1.0)
        check_range("eps_rel", self.eps_rel, 0.0, 1.0)

    @classmethod
    def load(cls, path: str | Path = DEFAULT_CONFIG) -> MPCSettings:
        """Load settings from YAML (unknown keys are errors)."""
        return load_yaml(cls, path)


@dataclass
class MPCController:
    """Linearised MPC with a terrain preview (see module docstring)."""

    settings: MPCSettings = field(default_factory=MPCSettings.load)
    name: str = "mpc"
    actuation: str = "servo"

    def __post_init__(self) -> None:
        self.model = KinematicModel()
        # Everything a first call would otherwise pay for inside a control period is done here: the model's
        # functions (each a C compile of ~0.2 s), the solver's import (~0.4 s for OSQP) and the posture
        # plans' search grid (~30 ms).
        self.model.wheels_function()
        self.model.stage_function(self.settings.horizon + 1)
        if self.settings.solver == "osqp":
            import osqp  # noqa: F401
        else:
            import qpsolvers  # noqa: F401
        if self.settings.reference == "plan":
            shipped_search_grid()
        fb = self.model.fivebar
        self._bd_lo = fb.bd_min + self.settings.reach_margin
        self._bd_hi = fb.bd_max - self.settings.reach_margin
        # The model step is the loop's control period unless the settings fix one (bound in act()).
        self._loop_dt = self.settings.dt is None
        self.u_rest = np.zeros(4)
        self._schedule = None
        if self.settings.reference == "schedule":
            from suspension.controllers.pid import PIDController

            self._schedule = PIDController()
        self.solve_times: list[float] = []
        self.monitor = FaultMonitor()
        self.gate = FaceGate(self.settings.terrain)
        self.leveller = Leveller(self.settings.terrain)
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the plan and the solver's warm start (the controller is deterministic)."""
        del seed
        self.gate.reset()
        self.leveller.reset()
        self._plan: Array | None = None
        self._last = np.zeros(4)
        self._started = False
        self.qp: QP | None = QP(self.settings) if self.settings.dt is not None else None
        self.solve_times = []
        self.fallbacks = 0
        self.last_stages: Stages | None = None
        self.last_solution: Array | None = None
        self._xi_shift = np.zeros(6)
        self._eval: Any = None
        self._U = np.zeros((0, 4))
        self.monitor.reset()
        self._trusted: tuple[float, float] | None = None
        self._build: PlanBuild | None = None
        self._ready: dict[int, PosturePlan] = {}
        self.mode = ""
        """What the last :meth:`act` ran: ``qp``, ``levelling springs`` or ``fault springs``."""

    @property
    def _dt(self) -> float:
        """The model step (bound to the control period by the first :meth:`act`)."""
        if self.settings.dt is None:
            raise RuntimeError("the MPC's model step is bound by act(): no observation seen yet")
        return self.settings.dt

    # ----------------------------------------------------------------- model
    def stages(self, obs: Observation, u_lin: Array) -> Stages:
        """The linear model over the horizon about the link-angle sequence ``u_lin`` (N, 4)."""
        s = self.settings
        N = s.horizon
        ev = self._stage_eval()
        # Stage 0 is the links now (for the attitude feedback), stages 1..N the horizon; one compiled call.
        self._U[0] = obs.link_angles
        self._U[1:] = u_lin
        self._par_into(obs, self._P)
        ev()
        o = self._out[1:]
        u_now = self._U[0]
        pitch0 = float(self._out[0, 0] + self._out[0, 1:5] @ u_now)
        roll0 = float(self._out[0, 5] + self._out[0, 6:10] @ u_now)
        k = np.arange(1, N + 1)
        # The mismatch is mostly a support the model does not see (a wheel off its surface), which the
        # plan removes; so it fades along the horizon instead of being assumed constant.
        fade = np.exp(-k * self._dt / s.bias_decay) if s.bias_decay > 0.0 else np.zeros(N)
        if not self.monitor.imu_trusted:
            fade = np.zeros(N)  # no attitude feedback from an untrusted IMU
        self._lam = o[:, 50:56].copy()
        offs = o[:, 48:50]
        return Stages(
            a_pitch=(obs.pitch - pitch0) * fade + o[:, 0],
            J_pitch=o[:, 1:5],
            # The deadband: an IMU mount's error is not levelled (terrain_mode).
            a_roll=deadband(obs.roll - roll0, self.leveller.deadband) * fade + o[:, 5],
            J_roll=o[:, 6:10],
            a_contact=o[:, 10:16],
            J_contact=o[:, 16:40].reshape(N, 6, 4),
            reach_J=o[:, 40:48].reshape(N, 2, 4),
            reach_lo=self._bd_lo - offs,
            reach_hi=self._bd_hi - offs,
        )

    def _stage_eval(self) -> Any:
        """The compiled stage function bound to this controller's buffers (rows: stages 0..N, C order)."""
        N = self.settings.horizon
        if self._eval is None or self._U.shape[0] != N + 1:
            fn = self.model.stage_function(N + 1)
            self._U = np.zeros((N + 1, 4))  # C-order (N+1, 4) is CasADi's column-major (4, N+1): no copies
            self._P = np.zeros((N + 1, 11))
            self._out = np.zeros((N + 1, STAGE_ROWS))
            buf, ev = fn.buffer()
            buf.set_arg(0, _view(self._U))
            buf.set_arg(1, _view(self._P))
            buf.set_res(0, _view(self._out))
            self._eval = (buf, ev)  # the buffer must outlive its evaluator
        return self._eval[1]

    def _par_into(self, obs: Observation, par: Array) -> None:
        """The stage function's ``Par`` rows (stage ``k`` = 0..N; see :meth:`KinematicModel.stage_function`)."""
        s = self.settings
        par[:, 0] = math.cos(obs.pitch)
        par[:, 1] = -obs.distance + obs.speed * self._dt * np.arange(par.shape[0])
        par[:, 2:8] = self._xi_shift
        h = obs.obstacle_height
        if obs.distance >= NO_OBSTACLE_DISTANCE or h == 0.0:
            x0, x1, h = 0.0, 1.0, 0.0
        elif h > 0.0:
            x0, x1 = -WHEEL_RADIUS - s.ramp_length, s.ramp_end
        else:  # a drop: the wheel follows the edge down once past it
            x0, x1 = 0.0, WHEEL_RADIUS
        par[:, 8], par[:, 9], par[:, 10] = h, x0, max(x1, x0 + 1e-9)

    def _progress(self, obs: Observation) -> Array:
        """How far (m) each wheel is ahead of where the distance alone puts it on its planned lift.

        A wheel climbing the face stalls the chassis while it rises, so the
        distance stops telling how high it is. Its height follows from the
        measured pitch and links, taking the wheel farthest from it as on its
        surface (the rear one on the ground while the front or middle wheel
        climbs, the front one on top while the rear climbs); the planned-lift
        curve inverted at that height gives its effective position.
        """
        s = self.settings
        shift = np.zeros(6)
        h = obs.obstacle_height
        if obs.distance >= NO_OBSTACLE_DISTANCE or h <= 0.0:
            return shift
        r = WHEEL_RADIUS
        x, z = self.model.wheels_now(obs.link_angles)
        xi = x * math.cos(obs.pitch) - obs.distance
        x0, x1 = -r - s.ramp_length, s.ramp_end
        sp_, cp = math.sin(obs.pitch), math.cos(obs.pitch)
        for side in (0, 1):
            idx = np.arange(3) + 3 * side
            climbing = [i for i in idx if x0 < xi[i] < x1]
            if not climbing:
                continue
            w = climbing[0]
            ref = idx[2] if w != idx[2] else idx[0]
            ref_height = r if ref == idx[2] else h + r
            vx, vz = x[w] - x[ref], z[w] - z[ref]
            zw = ref_height + vx * sp_ + vz * cp
            y = float(np.clip((zw - r) / h, 0.0, 1.0))
            frac = 0.5 - math.sin(math.asin(1.0 - 2.0 * y) / 3.0)  # inverse smoothstep
            shift[w] = max(0.0, x0 + frac * (x1 - x0) - xi[w])
        return shift

    def reference(self, obs: Observation) -> Array:
        """Link angles the effort term pulls towards at each stage, (4,) or (N, 4).

        With ``reference: plan`` each stage's climb progress per side is the sum of its three wheels'
        planned lift fractions ``(lambda - r) / h`` (0..3; the wheels climb in turn), and the posture
        plan of this step height gives the links at that progress. Call after :meth:`stages`.
        """
        s = self.settings
        if s.reference == "plan":
            h = obs.obstacle_height
            if obs.distance >= NO_OBSTACLE_DISTANCE or h <= 0.0:
                return self.u_rest
            plan = self._plan_for(h)
            if plan is None:
                return self.u_rest
            y = np.clip((self._lam - WHEEL_RADIUS) / h, 0.0, 1.0)
            front_l, rear_l = plan.at(y[:, 0:3].sum(axis=1))
            front_r, rear_r = plan.at(y[:, 3:6].sum(axis=1))
            return np.stack([rear_l, rear_r, front_l, front_r], axis=1)
        if self._schedule is None:
            return self.u_rest
        d = obs.distance - obs.speed * self._dt * np.arange(1, s.horizon + 1)
        front, rear = self._schedule.schedule(d, obs.obstacle_height)
        return np.stack([rear, rear, front, front], axis=1)

    @staticmethod
    def _plan_mm(h: float) -> int:
        # A perceived height jitters by millimetres: plans on a 5 mm grid.
        return int(PLAN_HEIGHT_STEP_MM * round(h * 1000.0 / PLAN_HEIGHT_STEP_MM))

    def _build_plans(self, obs: Observation) -> None:
        """Advance a posture plan's build by one piece (:class:`PlanBuild`), from the first face up perceived.

        Called every period whatever the mode, so that a plan is ready (``PlanBuild.CALLS`` periods,
        2.7 s at 50 Hz) before the wheels reach the face, and no period pays for more than one
        least-pitch search (or a few points of the plan's dynamic programme). A build, once begun,
        runs to its end even if the perceived height moves on (a far face's height wanders by
        centimetres; restarting on every 5 mm would leave no plan at all); then the height perceived at
        that moment is built, if no ready plan lies within one grid step of it. None starts for a face
        below the gate's smallest height, and none runs (one under way is dropped) once the gate has
        judged the face not square: the QP never runs there, and on a slope or rough ground a perceived
        "face" wanders through heights, each a new build of 135 periods of searches.
        """
        h = obs.obstacle_height
        if self.gate.rejected:
            self._build = None  # a face the QP will not take on: its plan would never be used
            return
        if self._build is None:
            gate = self.gate.settings
            if self.settings.reference != "plan" or obs.distance >= NO_OBSTACLE_DISTANCE or h <= 0.0:
                return
            if gate.gate and h < gate.min_height:
                return  # the gate leaves faces this low to the levelling springs
            mm = self._plan_mm(h)
            if mm <= 0 or any(abs(k - mm) <= PLAN_HEIGHT_STEP_MM for k in self._ready):
                return  # a ready plan within one grid step serves (each build costs 135 periods' searches)
            self._build = PlanBuild(mm)
        plan = self._build.advance()
        if plan is not None:
            self._ready[self._build.height_mm] = plan
            self._build = None

    def _plan_for(self, h: float) -> PosturePlan | None:
        """The ready plan of this height, else the ready one of the nearest height (``None``: none yet)."""
        mm = self._plan_mm(h)
        plan = self._ready.get(mm)
        if plan is None and self._ready:
            plan = self._ready[min(self._ready, key=lambda k: (abs(k - mm), k))]
        return plan

    # ----------------------------------------------------------------- control
    def act(self, obs: Observation) -> Array:
        """Solve the QP and return its first move (rad, paper order)."""
        cmd = self._act(obs)
        self.leveller.sent(cmd, obs)  # the servo replay sees every target, whatever the mode
        return cmd

    def _act(self, obs: Observation) -> Array:
        self.mode = "fault springs"
        if self._loop_dt and self.settings.dt != obs.dt:
            self.settings = dataclasses.replace(self.settings, dt=obs.dt)
            self.qp = None
        if self.qp is None:
            self.qp = QP(self.settings)
        qp = self.qp
        s = self.settings
        N = s.horizon
        mon = self.monitor
        mon.observe(obs)
        obs = mon.clean(obs)
        if mon.springs:  # a stuck link: the servos act as the passive rover's springs, no plan
            cmd = mon.command(mon.spring_command(obs), obs)
            self._last = cmd.copy()
            self._plan = None
            return cmd
        self._build_plans(obs)
        self.mode = "levelling springs"
        if not self.gate.manoeuvre(obs, mon.imu_trusted):  # no square face ahead: the levelling springs, no plan
            cmd = self.leveller.command(obs, mon)
            self._last = cmd.copy()
            self._started = True
            self._plan = None
            return cmd
        self.mode = "qp"
        if mon.imu_trusted:
            self._trusted = (obs.pitch, obs.roll)
        else:
            pitch, roll = self._trusted if self._trusted is not None else (0.0, 0.0)
            obs = dataclasses.replace(obs, pitch=pitch, roll=roll, pitch_rate=0.0, roll_rate=0.0)
        if not self._started:
            self._last = np.asarray(obs.link_angles, float).copy()
            self._started = True
        u0 = self._last
        for i, angle in mon.held.items():
            u0[i] = angle
        if self._plan is None:
            u_lin = np.repeat(u0[None], N, axis=0)
            warm = None
        else:
            u_lin = np.vstack([self._plan[1:], self._plan[-1:]])
            warm = u_lin.reshape(-1)
        for i, angle in mon.held.items():
            u_lin[:, i] = angle
            # Linearise the held link's side about where it is: a pair the chain has reached.
            other = _PARTNER[i]
            u_lin[:, other] = np.asarray(obs.link_angles, float)[other]
        try:
            plan = self._solve(obs, qp, u0, u_lin, warm)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            # A model the faulted chain has left (e.g. a held link outside the kinematics' reach):
            # hold the last command rather than raise.
            mon.events.append((obs.t, f"mpc model failure ({type(exc).__name__})"))
            self.fallbacks += 1
            plan = np.repeat(u0[None], N, axis=0)
        self.last_solution = plan.copy()
        cmd = mon.command(self._project(plan[0], u0), obs)
        plan = plan.copy()
        plan[0] = cmd
        self._plan = plan
        self._last = cmd
        return cmd.copy()

    def _solve(self, obs: Observation, qp: QP, u0: Array, u_lin: Array, warm: Array | None) -> Array:
        """The plan (N, 4): the QP's solution about ``u_lin``, or ``u_lin`` when the solver fails."""
        s = self.settings
        N = s.horizon
        mon = self.monitor
        self._xi_shift = self._progress(obs)
        st = self.stages(obs, u_lin)
        P_term = None
        if s.terminal == "dare":
            Jp, Jr, Jc = st.J_pitch[-1], st.J_roll[-1], st.J_contact[-1]
            Q = (
                s.q_pitch * np.outer(Jp, Jp)
                + s.q_roll * np.outer(Jr, Jr)
                + s.q_contact * Jc.T @ Jc
                + s.r_effort * np.eye(4)
            )
            P_term = lqr_terminal(Q, s.r_rate)
        vals = qp.build(st, u0, self.reference(obs), P_term)
        if mon.held:
            lo, hi = vals[3], vals[4]
            for i, angle in mon.held.items():
                lo[i : 4 * N : 4] = angle  # the box rows of link i at every stage
                hi[i : 4 * N : 4] = angle
        sol, dt = qp.solve(vals, warm)
        self.solve_times.append(dt)
        self.last_stages = st
        if sol is None or not np.all(np.isfinite(sol)):
            self.fallbacks += 1
            return u_lin
        return np.asarray(sol.reshape(N, 4))

    def _project(self, u: Array, u0: Array) -> Array:
        """Enforce the hard limits on the first move exactly (a capped solve may be slightly off)."""
        s = self.settings
        step = s.rate_limit * self._dt
        cmd = np.clip(np.clip(u, u0 - step, u0 + step), -LINK_LIMIT, LINK_LIMIT)
        fb = self.model.fivebar
        for _, f, r in _SIDES:
            if not fb._reachable_scalar(float(cmd[f]), float(cmd[r]), LINK_LIMIT):
                # Shrink the move from the (reachable) last command until reachable: keeps the rate limit.
                lo, hi = 0.0, 1.0
                for _ in range(20):
                    mid = 0.5 * (lo + hi)
                    tf = u0[f] + mid * (cmd[f] - u0[f])
                    tr = u0[r] + mid * (cmd[r] - u0[r])
                    if fb._reachable_scalar(float(tf), float(tr), LINK_LIMIT):
                        lo = mid
                    else:
                        hi = mid
                cmd[f] = u0[f] + lo * (cmd[f] - u0[f])
                cmd[r] = u0[r] + lo * (cmd[r] - u0[r])
        return cmd


def make_mpc(
    config: str | Path | None = None, settings: MPCSettings | None = None, monitor: bool = True, **overrides: Any
) -> MPCController:
    """Build the MPC from ``settings``, a YAML ``config`` path or the shipped one, with field ``overrides``.

    ``monitor=False`` turns fault detection and the safe behaviour off (for comparison).
    """
    import dataclasses

    if settings is None:
        settings = MPCSettings.load(config or DEFAULT_CONFIG)
    elif config is not None:
        raise ValueError("give either config or settings, not both")
    if overrides:
        known = {f.name for f in dataclasses.fields(MPCSettings)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise TypeError(f"unknown MPC option(s): {', '.join(unknown)}; allowed: {', '.join(sorted(known))}")
        settings = dataclasses.replace(settings, **overrides)
    ctrl = MPCController(settings=settings)
    if not monitor:
        ctrl.monitor = FaultMonitor(MonitorSettings(enabled=False))
    return ctrl


def mpc_sources(
    config: str | Path | None = None, settings: MPCSettings | None = None, monitor: bool = True, **overrides: Any
) -> list[Path]:
    """The files :func:`make_mpc` reads with these options: its YAML, the terrain settings', the PID's.

    (The PID's only when it follows its schedule.)

    ``reference: schedule`` builds the shipped PID for its pose schedule (:class:`MPCController`), so that
    YAML decides the episode too.
    """
    from suspension.controllers.pid import DEFAULT_CONFIG as PID_CONFIG

    files = [] if settings is not None else [Path(config or DEFAULT_CONFIG)]
    if settings is None:
        try:
            settings = MPCSettings.load(files[0])
        except (OSError, ValueError):
            return files  # building fails with its own message; the file's bytes are still fingerprinted
    if files:
        from suspension.controllers import terrain_mode

        files.append(Path(terrain_mode.DEFAULT_CONFIG))  # the terrain block's default
    if overrides.get("reference", settings.reference) == "schedule":
        files.append(Path(PID_CONFIG))
    return files


__all__ = [
    "DEFAULT_CONFIG",
    "QP",
    "STAGE_ROWS",
    "KinematicModel",
    "MPCController",
    "MPCSettings",
    "Stages",
    "lqr_terminal",
    "make_mpc",
    "mpc_sources",
    "planned_height",
]
