"""Linearised MPC on chassis pitch and roll with a terrain preview, solved as a sparse QP.

Quasi-static model. With link angles ``u`` (paper order ``[rl, rr, fl, fr]``)
the five-bar kinematics (:class:`~suspension.sim.kinematics.FiveBar`) place the
six wheel centres at chassis-frame heights ``zl(u)`` and fore-aft positions
``x_i``; wheel ``i`` sits at lateral ``y_i``. A chassis at height ``Z``, pitch
``theta`` (nose up) and roll ``phi`` (left up) puts wheel ``i`` at world height
``Z + theta x_i + phi y_i + zl_i(u)``; asking every wheel to be on its
(planned) surface ``lambda_i`` gives, in the least-squares sense,

    [Z, theta, phi]^T = M (lambda - zl(u)),   M = pinv([1, x_i, y_i]),
    e = (I - [1, x, y] M)(lambda - zl(u))     (what no chassis pose can absorb:
                                               wheels off their surfaces).

Preview. Wheel ``i`` is ``xi_i(k) = x_i - d + v k dt`` past the next face at
step ``k`` (``d`` the observed distance, ``v`` the commanded speed). Its
planned centre height ``lambda(xi)`` rises smoothly from ``r`` to ``h + r``
over ``[-r - ramp_length, ramp_end]``: a wheel is asked to be lifted *before*
it meets the face, so it arrives above the corner and rolls over it (a rigid
rover whose links are held stalls with its middle wheel under the corner).

Linearisation (one real-time SQP iteration per control step). About the
previous plan shifted by one step, ``u_lin,k``, with ``G_k`` the exact Jacobian
of the five-bar (CasADi's automatic differentiation of
:func:`~suspension.sim.kinematics.casadi_pose`, the whole stage model mapped over
the horizon with ``Function.map`` and JIT-compiled with the system C compiler,
evaluated into numpy buffers without copies):
``zl(u_k) ~ zl(u_lin,k) + G_k (u_k - u_lin,k)``, so

    theta_k = b_theta + M_theta,k (r_k - G_k u_k),   r_k = lambda_k - zl(u_lin,k) + G_k u_lin,k,

and likewise ``phi_k`` and ``e_k``; ``b`` is the measured minus the modelled
attitude now (offset-free feedback through the estimate).

QP over ``U = (u_1 .. u_N)``:

    min  sum_k  q_p theta_k^2 + q_r phi_k^2 + q_c |e_k|^2 + r_u |u_k - u_ref,k|^2 + r_d |u_k - u_{k-1}|^2
    s.t. |u_k| <= 37 deg,   |u_k - u_{k-1}| <= rate_limit dt,
         bd_min + m <= |BD|(u_lin,k) + grad |BD| (u_k - u_lin,k) <= bd_max - m   (each side),

with ``u_0`` the last command and ``u_ref`` (``reference: plan``, the default) the
MPC's own quasi-static posture plan (:mod:`suspension.sim.posture`: the smoothest
poses along the climb whose pitch stays within the floor, from the floor's own
search) at each stage's planned climb progress ``s = sum_i (lambda_i - r) / h``;
or the rest pose; or (``reference: schedule``) the PID's pose schedule. With
``terminal: dare`` the last stage's cost ``u'Hu + 2g'u`` is replaced by the
Riccati cost-to-go ``(u_N - u*)' P (u_N - u*)`` centred on that stage's own
minimiser ``u* = -H^-1 g`` (so it pulls towards what the stage asks for, not
towards zero), ``P`` the solution of the unconstrained problem
``x_{k+1} = x_k + v_k`` (state the link angles, input their change), so with no
preview and no active constraint the first move equals the LQR law
``u_1 - u_0 = -K u_0`` (``tests/test_mpc.py`` checks this against
``control.dlqr``). The Hessian is block tridiagonal (4x4 blocks): OSQP gets it
sparse, is set up once, and each step only its values (``Px``, ``Ax``) and
vectors are updated and the shifted solution warm-starts it, under an
iteration cap (``time_limit`` is 0, no wall-clock cap, by default: reruns are
bit for bit). Any solver that qpsolvers offers can be
selected by name instead.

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
import functools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from suspension.controllers.monitor import FaultMonitor, MonitorSettings
from suspension.settings import check_choice, check_range, load_yaml
from suspension.sim.kinematics import LINK_LIMIT, FiveBar, casadi_pose, shipped_fivebar, shipped_track_half
from suspension.sim.posture import shipped_posture_plan
from suspension.sim.scene import WHEEL_RADIUS
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.types import Array

CONFIG_DIR = Path(__file__).with_name("configs")
DEFAULT_CONFIG = CONFIG_DIR / "mpc.yaml"
QP_SOLVERS = ("osqp", "clarabel", "daqp", "quadprog", "proxqp", "piqp", "highs", "cvxopt", "ecos", "scs")
"""Solver names accepted: ``osqp`` is OSQP's own API, the rest go through qpsolvers."""
TERMINALS = ("dare", "none")
REFERENCES = ("plan", "rest", "schedule")
_SIDES = (("left", 2, 0), ("right", 3, 1))  # side, index of its front link, of its rear link
_PARTNER = {0: 2, 2: 0, 1: 3, 3: 1}  # the other link of each link's five-bar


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
class Stages:
    """The linear model over the horizon: every stage's affine maps from ``u_k``.

    ``value = a + J @ u_k`` for pitch, roll and the six contact residuals; the
    reach rows bound ``reach_J @ u_k`` between ``reach_lo`` and ``reach_hi``.
    """

    a_pitch: Array
    """(N,) rad."""
    J_pitch: Array
    """(N, 4) rad/rad."""
    a_roll: Array
    """(N,) rad."""
    J_roll: Array
    """(N, 4)."""
    a_contact: Array
    """(N, 6) m."""
    J_contact: Array
    """(N, 6, 4) m/rad."""
    reach_J: Array
    """(N, 2, 4) m/rad, one row per side."""
    reach_lo: Array
    """(N, 2) m."""
    reach_hi: Array
    """(N, 2) m."""


def planned_height(xi: Array, height: float, *, ramp_length: float, ramp_end: float, r: float = WHEEL_RADIUS) -> Array:
    """Planned wheel-centre height above the ground before the face, m.

    Args:
        xi: Wheel centre's x past the face, m (negative: before it).
        height: Height change across the face, m (negative: a drop).
        ramp_length: Lift starts this far before the wheel meets the face, m.
        ramp_end: Lift is complete this far past the face, m.
        r: Wheel radius, m.
    """
    if height >= 0.0:
        x0, x1 = -r - ramp_length, ramp_end
    else:  # a drop: the wheel follows the edge down once past it
        x0, x1 = 0.0, r
    s = np.clip((np.asarray(xi, float) - x0) / max(x1 - x0, 1e-9), 0.0, 1.0)
    return np.asarray(r + height * s * s * (3.0 - 2.0 * s))


class KinematicModel:
    """Wheel positions of both sides and their sensitivities to the four link angles."""

    def __init__(self, fivebar: FiveBar | None = None, track_half: float | None = None) -> None:
        """Build the model.

        Args:
            fivebar: One side's five-bar (both sides are alike; default: the shipped rover).
            track_half: Lateral offset of the wheel centres, m (default: read from the model).
        """
        self.fivebar = fivebar or shipped_fivebar()
        if track_half is None:
            track_half = shipped_track_half()
        self.y = np.array([track_half] * 3 + [-track_half] * 3)
        self._wheels_eval: Any = None

    def wheels(self, u: Array) -> tuple[Array, Array]:
        """Chassis-frame wheel ``x`` and ``z`` for link angles ``u`` (..., 4): each (..., 6)."""
        u = np.asarray(u, float)
        xs, zs = [], []
        for _, f, r in _SIDES:
            w = self.fivebar.pose(u[..., f], u[..., r]).wheels  # (..., 3, 2)
            xs.append(w[..., 0])
            zs.append(w[..., 1])
        return np.concatenate(xs, axis=-1), np.concatenate(zs, axis=-1)

    def ls_maps(self, x: Array) -> tuple[Array, Array]:
        """Least-squares pose map ``M`` (N, 3, 6) and residual map ``E`` (N, 6, 6) for wheel x (N, 6)."""
        x = np.atleast_2d(x)
        A = np.stack([np.ones_like(x), x, np.broadcast_to(self.y, x.shape)], axis=-1)  # (N, 6, 3)
        M = np.linalg.pinv(A)
        E = np.eye(6)[None] - A @ M
        return M, E

    def attitude(self, u: Array, lam: Array) -> tuple[float, float]:
        """Quasi-static (pitch, roll) for link angles ``u`` (4,) on planned heights ``lam`` (6,)."""
        x, z = self.wheels(np.asarray(u, float))
        M, _ = self.ls_maps(x[None])
        pose = M[0] @ (np.asarray(lam, float) - z)
        return float(pose[1]), float(pose[2])

    def wheels_now(self, u: Array) -> tuple[Array, Array]:
        """:meth:`wheels` for one pose (4,), through a compiled CasADi function (a few us instead of ~0.3 ms)."""
        if self._wheels_eval is None:
            import casadi as ca

            sym = ca.SX.sym("u", 4)
            xs, zs = [], []
            for _, f, r in _SIDES:
                w, _ = casadi_pose(self.fivebar, sym[f], sym[r])
                xs.append(w[:, 0])
                zs.append(w[:, 1])
            fn: Any = _compiled(ca.Function("mpc_wheels", [sym], [ca.densify(ca.vertcat(*xs, *zs))]))
            self._wheels_in, self._wheels_out = np.zeros(4), np.zeros(12)
            buf, ev = fn.buffer()
            buf.set_arg(0, _view(self._wheels_in))
            buf.set_res(0, _view(self._wheels_out))
            self._wheels_eval = (fn, buf, ev)
        self._wheels_in[:] = u
        self._wheels_eval[2]()
        return self._wheels_out[:6].copy(), self._wheels_out[6:].copy()

    def stage_function(self, horizon: int) -> Any:
        """The linear model of one stage as a CasADi function, mapped over ``horizon`` stages (built once).

        Inputs: ``U`` (4, N) link angles to linearise about; ``Par`` (11, N) per stage
        ``[cos pitch, -d + v dt k, shift_1..6, h, x0, x1]`` (the preview of the module
        docstring: wheel ``i`` at ``xi = x_i cos(pitch) - d + v dt k + shift_i`` past the
        face, its planned height a smoothstep from ``r`` to ``r + h`` over ``[x0, x1]``).
        Output (:data:`STAGE_ROWS`, N): per stage ``a_pitch, J_pitch (4), a_roll,
        J_roll (4), a_contact (6), J_contact (6x4, row-major), reach_J (2x4, row-major),
        reach offset (2), lambda (6)``. The Jacobians ``dz/du`` and ``d|BD|/du`` are
        CasADi's automatic derivatives of :func:`~suspension.sim.kinematics.casadi_pose`.
        """
        key = (self.fivebar.geometry, self.fivebar.min_knee, tuple(self.y.tolist()), horizon)
        fn = _STAGE_FUNCTIONS.get(key)
        if fn is None:
            fn = _build_stage_function(self, horizon)
            _STAGE_FUNCTIONS[key] = fn
        return fn

    def bd(self, u: Array) -> Array:
        """|BD| of each side (N, 2) for link angles (N, 4)."""
        u = np.atleast_2d(np.asarray(u, float))
        out = np.empty((u.shape[0], 2))
        for j, (_, f, r) in enumerate(_SIDES):
            p = self.fivebar.pose(u[:, f], u[:, r])
            out[:, j] = np.linalg.norm(p.D - p.B, axis=-1)
        return out


STAGE_ROWS = 56
"""Rows of the stage function's output (see :meth:`KinematicModel.stage_function`)."""
_STAGE_FUNCTIONS: dict[tuple[Any, ...], Any] = {}
"""Compiled stage functions by geometry and horizon (each compiled once per process)."""


def _build_stage_function(model: KinematicModel, horizon: int) -> Any:
    import casadi as ca

    u = ca.SX.sym("u", 4)
    par = ca.SX.sym("par", 11)
    xs, zs, bds = [], [], []
    for _, f, r in _SIDES:
        wheels, d = casadi_pose(model.fivebar, u[f], u[r])
        xs.append(wheels[:, 0])
        zs.append(wheels[:, 1])
        bds.append(d)
    x, z, bd = ca.vertcat(*xs), ca.vertcat(*zs), ca.vertcat(*bds)
    G = ca.jacobian(z, u)  # (6, 4), exact
    gb = ca.jacobian(bd, u)  # (2, 4)
    xi = x * par[0] + par[1] + par[2:8]
    h, x0, x1 = par[8], par[9], par[10]
    sfrac = ca.fmin(ca.fmax((xi - x0) / (x1 - x0), 0.0), 1.0)
    lam = WHEEL_RADIUS + h * sfrac * sfrac * (3.0 - 2.0 * sfrac)
    A = ca.horzcat(ca.DM.ones(6), x, ca.DM(model.y.tolist()))
    M = ca.solve(A.T @ A, A.T)  # pinv of a full-column-rank (6, 3)
    E = ca.DM.eye(6) - A @ M
    res = lam - z + G @ u
    Mr, MG = M @ res, M @ G
    out = ca.vertcat(
        Mr[1], -MG[1, :].T, Mr[2], -MG[2, :].T, E @ res, ca.vec((-E @ G).T), ca.vec(gb.T), bd - gb @ u, lam
    )
    # Dense: the buffer interface writes nonzeros only (left wheels do not depend on right links).
    stage = ca.Function("mpc_stage", [u, par], [ca.densify(out)])
    return _compiled(stage.map(f"mpc_stages_{horizon}", "serial", horizon, [], []))


def _view(a: Array) -> Any:
    """A C-contiguous float64 array as the memoryview CasADi's buffer interface reads and writes in place."""
    if not (a.flags.c_contiguous and a.dtype == np.float64):
        raise ValueError("CasADi buffers need C-contiguous float64 arrays")
    return memoryview(a)  # type: ignore[arg-type]


def _compiled(fn: Any) -> Any:
    """``fn`` generated as C, compiled with the system C compiler into a private directory, loaded back.

    Five times faster than CasADi's virtual machine here. Without a compiler (or with
    ``SUSPENSION_CASADI_JIT=0``) ``fn`` itself is returned: the same numbers, slower.
    """
    import shutil
    import subprocess

    import casadi as ca

    cc = shutil.which("gcc") or shutil.which("cc")
    if os.environ.get("SUSPENSION_CASADI_JIT", "1") == "0" or cc is None:
        return fn
    tmp = Path(_build_dir())
    name = fn.name()
    src = f"{name}.c"
    gen = ca.CodeGenerator(src)
    gen.add(fn)
    gen.generate(str(tmp) + os.sep)  # the prefix: written straight into the private directory
    lib = tmp / f"{name}.so"
    subprocess.run([cc, "-O2", "-fPIC", "-shared", str(tmp / src), "-o", str(lib)], check=True, capture_output=True)
    return ca.external(name, str(lib))


PLAN_HEIGHT_STEP_MM = 5
"""Grid of step heights, mm, the posture plans are built on (the paper's 320 mm lies on it)."""


@functools.cache
def _build_dir() -> str:
    import atexit
    import shutil
    import tempfile

    tmp = tempfile.mkdtemp(prefix="suspension-casadi-")
    atexit.register(shutil.rmtree, tmp, True)
    return tmp


class QP:
    """The MPC's QP with a fixed sparsity pattern; OSQP set up once or a qpsolvers solver per call."""

    def __init__(self, settings: MPCSettings) -> None:
        if settings.dt is None:
            raise ValueError("the QP needs the model step: bind MPCSettings.dt to the control period first")
        self.s = settings
        self.dt: float = settings.dt
        N = self.N = settings.horizon
        n = self.n = 4 * N
        # P: upper triangle of each 4x4 diagonal block + the -r_d coupling between consecutive stages.
        rows, cols = [], []
        for k in range(N):
            for i in range(4):
                for j in range(i, 4):
                    rows.append(4 * k + i)
                    cols.append(4 * k + j)
        for k in range(N - 1):
            for i in range(4):
                rows.append(4 * k + i)
                cols.append(4 * (k + 1) + i)
        self._p_rows, self._p_cols = np.array(rows), np.array(cols)
        self._p_perm = self._csc_perm(self._p_rows, self._p_cols, (n, n))
        self._P_pattern = sp.csc_matrix((np.ones(len(rows)), (self._p_rows, self._p_cols)), shape=(n, n))
        # A: box (I), rate (difference), reach (2 rows per stage, 2 entries each).
        a_rows, a_cols = list(range(n)), list(range(n))
        for k in range(N):
            for i in range(4):
                a_rows.append(n + 4 * k + i)
                a_cols.append(4 * k + i)
                if k > 0:
                    a_rows.append(n + 4 * k + i)
                    a_cols.append(4 * (k - 1) + i)
        self._reach_start = len(a_rows)
        for k in range(N):
            for j, (_, f, r) in enumerate(_SIDES):
                for idx in (f, r):
                    a_rows.append(2 * n + 2 * k + j)
                    a_cols.append(4 * k + idx)
        self.m = 2 * n + 2 * N
        self._a_rows, self._a_cols = np.array(a_rows), np.array(a_cols)
        self._a_perm = self._csc_perm(self._a_rows, self._a_cols, (self.m, n))
        base = np.ones(len(a_rows))
        n_rate = self._reach_start - n
        rate_vals = np.ones(n_rate)
        # The second entry of a rate row (k > 0) is -1: entries come in (+1, -1) pairs after the first stage.
        rate_vals[4:][1::2] = -1.0
        base[n : self._reach_start] = rate_vals
        self._a_base = base
        self._osqp: Any = None
        self._pattern_A = sp.csc_matrix((base, (self._a_rows, self._a_cols)), shape=(self.m, n))
        self.last_info: dict[str, Any] = {}

    @staticmethod
    def _csc_perm(rows: Array, cols: Array, shape: tuple[int, int]) -> NDArray[np.int64]:
        """Order in which COO entries appear in CSC data (the pattern has no duplicates)."""
        mat = sp.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)), shape=shape)
        mat.sort_indices()
        return np.asarray(mat.data, dtype=np.int64) - 1

    def build(
        self, st: Stages, u0: Array, u_rest: Array, P_term: Array | None
    ) -> tuple[Array, Array, Array, Array, Array]:
        """Values of P (COO order), q, A (COO order), l, u for one solve."""
        s, N, n = self.s, self.N, self.n
        Jp, Jr, Jc = st.J_pitch, st.J_roll, st.J_contact
        H = (
            s.q_pitch * Jp[:, :, None] * Jp[:, None, :]
            + s.q_roll * Jr[:, :, None] * Jr[:, None, :]
            + s.q_contact * np.einsum("kci,kcj->kij", Jc, Jc)
            + s.r_effort * np.eye(4)[None]
        )
        g = (
            s.q_pitch * st.a_pitch[:, None] * Jp
            + s.q_roll * st.a_roll[:, None] * Jr
            + s.q_contact * np.einsum("kc,kci->ki", st.a_contact, Jc)
            - s.r_effort * np.broadcast_to(u_rest, (N, 4))
        )
        if P_term is not None:
            # The LQR cost-to-go (u_N - u*)' P (u_N - u*) replaces the last stage's cost u'H u + 2 g'u, centred
            # where that stage cost is least (u* = -H^-1 g, the stage's own target: reference and preview),
            # so it pulls the last stage towards what the stage asks for, not towards zero.
            try:
                u_star = -np.linalg.solve(H[-1], g[-1])
            except np.linalg.LinAlgError:  # no effort weight and a rank-deficient stage: any minimiser
                u_star = -np.linalg.lstsq(H[-1], g[-1], rcond=None)[0]
            H[-1] = P_term
            g[-1] = -P_term @ u_star
        # Rate weight: r_d (u_k - u_{k-1})^2 adds 2 r_d on interior diagonals, r_d on the last, -r_d coupling.
        dia = np.full(N, 2.0 * s.r_rate)
        dia[-1] = s.r_rate
        H = H + dia[:, None, None] * np.eye(4)[None]
        g[0] -= s.r_rate * u0
        iu = np.triu_indices(4)
        p_vals = np.concatenate([2.0 * H[:, iu[0], iu[1]].reshape(-1), np.full(4 * (N - 1), -2.0 * s.r_rate)])
        q = 2.0 * g.reshape(-1)
        a_vals = self._a_base.copy()
        a_vals[self._reach_start :] = self._reach_vals(st)
        lim = LINK_LIMIT
        step = s.rate_limit * self.dt
        lo = np.concatenate([np.full(n, -lim), np.full(n, -step), st.reach_lo.reshape(-1)])
        hi = np.concatenate([np.full(n, lim), np.full(n, step), st.reach_hi.reshape(-1)])
        lo[n : n + 4] += u0
        hi[n : n + 4] += u0
        return p_vals, q, a_vals, lo, hi

    @staticmethod
    def _reach_vals(st: Stages) -> Array:
        out = np.empty((st.reach_J.shape[0], 2, 2))
        for j, (_, f, r) in enumerate(_SIDES):
            out[:, j, 0] = st.reach_J[:, j, f]
            out[:, j, 1] = st.reach_J[:, j, r]
        return out.reshape(-1)

    def solve(self, vals: tuple[Array, Array, Array, Array, Array], warm: Array | None) -> tuple[Array | None, float]:
        """Solve; returns (solution or None, solve wall time in s)."""
        p_vals, q, a_vals, lo, hi = vals
        if self.s.solver == "osqp":
            return self._solve_osqp(p_vals, q, a_vals, lo, hi, warm)
        return self._solve_qpsolvers(p_vals, q, a_vals, lo, hi, warm)

    def _solve_osqp(
        self, p_vals: Array, q: Array, a_vals: Array, lo: Array, hi: Array, warm: Array | None
    ) -> tuple[Array | None, float]:
        import osqp

        s = self.s
        px = p_vals[self._p_perm]
        ax = a_vals[self._a_perm]
        t0 = time.perf_counter()
        if self._osqp is None:
            P = self._P_pattern.copy()
            P.data = px
            A = self._pattern_A.copy()
            A.data = ax
            caps: dict[str, Any] = {"time_limit": s.time_limit} if s.time_limit > 0.0 else {}
            self._osqp = osqp.OSQP()
            self._osqp.setup(
                P,
                q,
                A,
                lo,
                hi,
                verbose=False,
                warm_starting=True,
                polishing=False,
                max_iter=s.max_iter,
                **caps,
                eps_abs=s.eps_abs,
                eps_rel=s.eps_rel,
                adaptive_rho=True,
                # A fixed interval: the default adapts rho on a wall-clock fraction, which breaks bit-for-bit runs.
                adaptive_rho_interval=25,
            )
            t0 = time.perf_counter()
        else:
            self._osqp.update(q=q, l=lo, u=hi, Px=px, Ax=ax)
        if warm is not None:
            self._osqp.warm_start(x=warm)
        res = self._osqp.solve(raise_error=False)
        dt = time.perf_counter() - t0
        status = str(res.info.status)
        self.last_info = {"status": status, "iter": int(res.info.iter)}
        x = res.x
        if x is None or not np.all(np.isfinite(x)) or "infeasible" in status or "non_cvx" in status:
            return None, dt
        return np.asarray(x, float), dt

    def _solve_qpsolvers(
        self, p_vals: Array, q: Array, a_vals: Array, lo: Array, hi: Array, warm: Array | None
    ) -> tuple[Array | None, float]:
        import qpsolvers

        n = self.n
        upper = sp.csc_matrix((p_vals, (self._p_rows, self._p_cols)), shape=(n, n))
        P = (upper + upper.T - sp.diags(upper.diagonal())).tocsc()
        A = sp.csc_matrix((a_vals, (self._a_rows, self._a_cols)), shape=(self.m, n))
        G_rows = A[n:]
        G = sp.vstack([G_rows, -G_rows]).tocsc()
        h = np.concatenate([hi[n:], -lo[n:]])
        dense = self.s.solver in ("quadprog", "daqp", "cvxopt")
        t0 = time.perf_counter()
        try:
            x = qpsolvers.solve_qp(
                P.toarray() if dense else P,
                q,
                G.toarray() if dense else G,
                h,
                lb=lo[:n],
                ub=hi[:n],
                solver=self.s.solver,
                initvals=warm,
            )
        except Exception as exc:  # a solver's own failure is a failed step, handled by the caller's fallback
            self.last_info = {"status": f"error: {exc}"}
            return None, time.perf_counter() - t0
        dt = time.perf_counter() - t0
        self.last_info = {"status": "solved" if x is not None else "failed"}
        if x is None or not np.all(np.isfinite(x)):
            return None, dt
        return np.asarray(x, float), dt


def lqr_terminal(stage_Q: Array, r_rate: float, A: Array | None = None, B: Array | None = None) -> Array:
    """Riccati solution P of ``x+ = A x + B v`` with stage cost ``x'Qx + r_rate |v|^2``.

    The general case (``A`` or ``B`` given and not the identity) is python-control's
    ``control.dlqr``. The MPC's own model is ``A = B = I`` (state the link angles,
    input their change), for which the closed form below is used:

    With ``A = B = I`` and ``R = r I`` the DARE ``P = Q + P - P (P + R)^-1 P``
    reduces to ``P (P + r I)^-1 P = Q``, so ``P`` shares ``Q``'s eigenvectors and
    each eigenvalue solves ``p^2 - q p - q r = 0``: ``p = (q + sqrt(q^2 + 4 q r)) / 2``.
    Closed form, exact, and ~50x cheaper than a general DARE solver every control step
    (``tests/test_classical.py`` checks it against ``control.dlqr``).
    """
    n = stage_Q.shape[0]
    Qs = 0.5 * (stage_Q + stage_Q.T)
    eye = np.eye(n)
    if (A is not None and not np.array_equal(A, eye)) or (B is not None and not np.array_equal(B, eye)):
        import control

        _, P, _ = control.dlqr(eye if A is None else A, eye if B is None else B, Qs, r_rate * eye)
        return np.asarray(P)
    q_eig, vecs = np.linalg.eigh(Qs)
    q_eig = np.clip(q_eig, 0.0, None)
    p_eig = 0.5 * (q_eig + np.sqrt(q_eig * q_eig + 4.0 * q_eig * r_rate))
    return np.asarray((vecs * p_eig) @ vecs.T)


@dataclass
class MPCController:
    """Linearised MPC with a terrain preview (see module docstring)."""

    settings: MPCSettings = field(default_factory=MPCSettings.load)
    name: str = "mpc"
    actuation: str = "servo"

    def __post_init__(self) -> None:
        self.model = KinematicModel()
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
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the plan and the solver's warm start (the controller is deterministic)."""
        del seed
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
            a_roll=(obs.roll - roll0) * fade + o[:, 5],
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
            # A perceived height jitters by millimetres: plans on a 5 mm grid, each built once (0.4 s).
            plan = shipped_posture_plan(PLAN_HEIGHT_STEP_MM * round(h * 1000.0 / PLAN_HEIGHT_STEP_MM))
            y = np.clip((self._lam - WHEEL_RADIUS) / h, 0.0, 1.0)
            front_l, rear_l = plan.at(y[:, 0:3].sum(axis=1))
            front_r, rear_r = plan.at(y[:, 3:6].sum(axis=1))
            return np.stack([rear_l, rear_r, front_l, front_r], axis=1)
        if self._schedule is None:
            return self.u_rest
        d = obs.distance - obs.speed * self._dt * np.arange(1, s.horizon + 1)
        front, rear = self._schedule.schedule(d, obs.obstacle_height)
        return np.stack([rear, rear, front, front], axis=1)

    # ----------------------------------------------------------------- control
    def act(self, obs: Observation) -> Array:
        """Solve the QP and return its first move (rad, paper order)."""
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
    """The files :func:`make_mpc` reads with these options: its YAML, and the PID's when it follows its schedule.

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
    if overrides.get("reference", settings.reference) == "schedule":
        files.append(Path(PID_CONFIG))
    return files


__all__ = [
    "DEFAULT_CONFIG",
    "QP",
    "KinematicModel",
    "MPCController",
    "MPCSettings",
    "Stages",
    "make_mpc",
    "mpc_sources",
    "planned_height",
]
