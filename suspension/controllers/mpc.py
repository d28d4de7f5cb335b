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
previous plan shifted by one step, ``u_lin,k``:
``zl(u_k) ~ zl(u_lin,k) + G_k (u_k - u_lin,k)``, so

    theta_k = b_theta + M_theta,k (r_k - G_k u_k),   r_k = lambda_k - zl(u_lin,k) + G_k u_lin,k,

and likewise ``phi_k`` and ``e_k``; ``b`` is the measured minus the modelled
attitude now (offset-free feedback through the estimate).

QP over ``U = (u_1 .. u_N)``:

    min  sum_k  q_p theta_k^2 + q_r phi_k^2 + q_c |e_k|^2 + r_u |u_k - u_ref,k|^2 + r_d |u_k - u_{k-1}|^2
    s.t. |u_k| <= 37 deg,   |u_k - u_{k-1}| <= rate_limit dt,
         bd_min + m <= |BD|(u_lin,k) + grad |BD| (u_k - u_lin,k) <= bd_max - m   (each side),

with ``u_0`` the last command and ``u_ref`` the rest pose or, with ``reference:
schedule``, the PID's tuned pose schedule at each stage's predicted obstacle
distance (a terrain-conditioned reference the QP improves on); with ``terminal: dare`` the last stage's quadratic
weight is the Riccati solution ``P`` of the unconstrained problem
``x_{k+1} = x_k + v_k`` (state the link angles, input their change), so with no
preview and no active constraint the first move equals the LQR law
``u_1 - u_0 = -K u_0`` (``tests/test_mpc.py`` checks this against
``control.dlqr``). The Hessian is block tridiagonal (4x4 blocks): OSQP gets it
sparse, is set up once, and each step only its values (``Px``, ``Ax``) and
vectors are updated and the shifted solution warm-starts it, under
``max_iter``/``time_limit`` caps. Any solver that qpsolvers offers can be
selected by name instead.

Faults (:mod:`suspension.controllers.monitor`). The MPC watches its links'
tracking and the IMU's health. A link found stuck is held at the angle
measured when it was flagged, and pinned there in the QP (its box bounds
collapse to that angle at every stage, so the plan moves the other three
links knowing it will not move); one that does not follow but moves (limp, or
a biased encoder) is reported and planned for as before. While the IMU is stale or
implausible, the attitude feedback is dropped (``b = 0``: the plan runs on the
kinematic model alone) and the last trusted pitch and roll stand in for the
estimate in the preview. A solver failure falls back on the shifted previous
plan; a non-finite command is never returned.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from suspension.controllers.monitor import FaultMonitor, MonitorSettings
from suspension.settings import check_choice, check_range, load_yaml
from suspension.sim.kinematics import LINK_LIMIT, FiveBar, shipped_fivebar, shipped_track_half
from suspension.sim.scene import WHEEL_RADIUS
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.types import Array

CONFIG_DIR = Path(__file__).with_name("configs")
DEFAULT_CONFIG = CONFIG_DIR / "mpc.yaml"
QP_SOLVERS = ("osqp", "clarabel", "daqp", "quadprog", "proxqp", "piqp", "highs", "cvxopt", "ecos", "scs")
"""Solver names accepted: ``osqp`` is OSQP's own API, the rest go through qpsolvers."""
TERMINALS = ("dare", "none")
REFERENCES = ("rest", "schedule")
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
    reference: str = "rest"
    """What ``r_effort`` pulls the links towards: ``rest`` (zero) or ``schedule``, the pose schedule of
    ``configs/pid.yaml`` (its feedforward on the obstacle distance) at each stage's predicted distance."""
    terminal: str = "dare"
    """Terminal weight: ``dare`` (Riccati solution of the unconstrained problem) or ``none``."""
    solver: str = "osqp"
    """QP solver: ``osqp`` (its own API, set up once) or a qpsolvers name (clarabel, daqp, quadprog, ...)."""
    max_iter: int = 200
    """OSQP iteration cap per solve."""
    time_limit: float = 0.004
    """OSQP wall-time cap per solve, s (0: none)."""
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

    def wheels(self, u: Array) -> tuple[Array, Array]:
        """Chassis-frame wheel ``x`` and ``z`` for link angles ``u`` (..., 4): each (..., 6)."""
        u = np.asarray(u, float)
        xs, zs = [], []
        for _, f, r in _SIDES:
            w = self.fivebar.pose(u[..., f], u[..., r]).wheels  # (..., 3, 2)
            xs.append(w[..., 0])
            zs.append(w[..., 1])
        return np.concatenate(xs, axis=-1), np.concatenate(zs, axis=-1)

    def linearise(self, u: Array, eps: float = 1e-5) -> tuple[Array, Array, Array]:
        """Wheel ``x`` (N, 6), ``z`` (N, 6) and ``dz/du`` (N, 6, 4) at link angles ``u`` (N, 4)."""
        u = np.atleast_2d(np.asarray(u, float))
        n = u.shape[0]
        pert = np.repeat(u[:, None, :], 5, axis=1)  # (N, 5, 4): base and one per angle
        pert[:, 1:, :] += eps * np.eye(4)[None]
        x, z = self.wheels(pert)
        G = np.transpose((z[:, 1:, :] - z[:, :1, :]) / eps, (0, 2, 1))  # (N, 6, 4)
        return x[:, 0, :], z[:, 0, :], G.reshape(n, 6, 4)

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

    def bd(self, u: Array) -> Array:
        """|BD| of each side (N, 2) for link angles (N, 4)."""
        u = np.atleast_2d(np.asarray(u, float))
        out = np.empty((u.shape[0], 2))
        for j, (_, f, r) in enumerate(_SIDES):
            p = self.fivebar.pose(u[:, f], u[:, r])
            out[:, j] = np.linalg.norm(p.D - p.B, axis=-1)
        return out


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
            H[-1] = P_term  # the LQR cost-to-go replaces the last stage's state weight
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


def lqr_terminal(stage_Q: Array, r_rate: float) -> Array:
    """Riccati solution P of ``x+ = x + v`` with stage cost ``x'Qx + r_rate |v|^2``.

    With ``A = B = I`` and ``R = r I`` the DARE ``P = Q + P - P (P + R)^-1 P``
    reduces to ``P (P + r I)^-1 P = Q``, so ``P`` shares ``Q``'s eigenvectors and
    each eigenvalue solves ``p^2 - q p - q r = 0``: ``p = (q + sqrt(q^2 + 4 q r)) / 2``.
    Closed form, exact, and ~50x cheaper than a general DARE solver every control step
    (``tests/test_classical.py`` checks it against ``control.dlqr``).
    """
    q_eig, vecs = np.linalg.eigh(0.5 * (stage_Q + stage_Q.T))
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
        x, z, G = self.model.linearise(u_lin)
        M, E = self.model.ls_maps(x)
        lam = self._preview(obs, x)
        # Offset-free feedback: the model's attitude now against the estimate.
        x0, z0 = self.model.wheels(obs.link_angles)
        M0, _ = self.model.ls_maps(x0[None])
        pose0 = M0[0] @ (self._preview(obs, x0[None], steps=np.zeros(1))[0] - z0)
        # The mismatch is mostly a support the model does not see (a wheel off its surface), which the
        # plan removes; so it fades along the horizon instead of being assumed constant.
        k = np.arange(1, N + 1)
        fade = np.exp(-k * self._dt / s.bias_decay) if s.bias_decay > 0.0 else np.zeros(N)
        if not self.monitor.imu_trusted:
            fade = np.zeros(N)  # no attitude feedback from an untrusted IMU
        b_pitch = (obs.pitch - pose0[1]) * fade
        b_roll = (obs.roll - pose0[2]) * fade
        r = lam - z + np.einsum("kci,ki->kc", G, u_lin)
        MG = M @ G  # (N, 3, 4)
        EG = E @ G
        Mr = np.einsum("kpc,kc->kp", M, r)
        bd0 = self.model.bd(u_lin)
        gb = self._bd_grad(u_lin, bd0)
        offs = bd0 - np.einsum("kji,ki->kj", gb, u_lin)
        return Stages(
            a_pitch=b_pitch + Mr[:, 1],
            J_pitch=-MG[:, 1, :],
            a_roll=b_roll + Mr[:, 2],
            J_roll=-MG[:, 2, :],
            a_contact=np.einsum("kcd,kd->kc", E, r),
            J_contact=-EG,
            reach_J=gb,
            reach_lo=np.full((N, 2), self._bd_lo) - offs,
            reach_hi=np.full((N, 2), self._bd_hi) - offs,
        )

    def _bd_grad(self, u: Array, bd0: Array, eps: float = 1e-5) -> Array:
        out = np.zeros((u.shape[0], 2, 4))
        for j, (_, f, r) in enumerate(_SIDES):
            for idx in (f, r):
                up = u.copy()
                up[:, idx] += eps
                out[:, j, idx] = (self.model.bd(up)[:, j] - bd0[:, j]) / eps
        return out

    def _preview(self, obs: Observation, x: Array, steps: Array | None = None) -> Array:
        """Planned wheel-centre heights (N, 6) at wheel chassis-x ``x`` (N, 6) over the horizon."""
        s = self.settings
        k = np.arange(1, s.horizon + 1) if steps is None else steps
        if obs.distance >= NO_OBSTACLE_DISTANCE or obs.obstacle_height == 0.0:
            return np.full((len(k), 6), WHEEL_RADIUS)
        xi = x * math.cos(obs.pitch) - obs.distance + obs.speed * self._dt * k[:, None] + self._xi_shift
        return planned_height(xi, obs.obstacle_height, ramp_length=s.ramp_length, ramp_end=s.ramp_end)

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
        x, z = self.model.wheels(obs.link_angles)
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
        """Link angles the effort term pulls towards at each stage, (4,) or (N, 4)."""
        if self._schedule is None:
            return self.u_rest
        s = self.settings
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
            if not fb.reachable(cmd[f], cmd[r], LINK_LIMIT):
                # Shrink the move from the (reachable) last command until reachable: keeps the rate limit.
                lo, hi = 0.0, 1.0
                for _ in range(20):
                    mid = 0.5 * (lo + hi)
                    tf = u0[f] + mid * (cmd[f] - u0[f])
                    tr = u0[r] + mid * (cmd[r] - u0[r])
                    if fb.reachable(tf, tr, LINK_LIMIT):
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


__all__ = [
    "DEFAULT_CONFIG",
    "QP",
    "KinematicModel",
    "MPCController",
    "MPCSettings",
    "Stages",
    "make_mpc",
    "planned_height",
]
