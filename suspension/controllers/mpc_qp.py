"""The MPC's QP over the horizon: its sparse construction, its terminal weight and its solvers.

QP over ``U = (u_1 .. u_N)``:

    min  sum_k  q_p theta_k^2 + q_r phi_k^2 + q_c |e_k|^2 + r_u |u_k - u_ref,k|^2 + r_d |u_k - u_{k-1}|^2
    s.t. |u_k| <= 37 deg,   |u_k - u_{k-1}| <= rate_limit dt,
         bd_min + m <= |BD|(u_lin,k) + grad |BD| (u_k - u_lin,k) <= bd_max - m   (each side),

with ``u_0`` the last command and ``u_ref`` the reference the controller hands
over (:mod:`suspension.controllers.mpc`: by default the MPC's own posture plan);
``theta_k``, ``phi_k`` and ``e_k`` are the stages' affine maps of ``u_k``
(:class:`~suspension.controllers.mpc_model.Stages`). With
``terminal: dare`` the last stage's cost ``u'Hu + 2g'u`` is replaced by the
Riccati cost-to-go ``(u_N - u*)' P (u_N - u*)`` centred on that stage's own
minimiser ``u* = -H^-1 g`` (so it pulls towards what the stage asks for, not
towards zero), ``P`` the solution of the unconstrained problem
``x_{k+1} = x_k + v_k`` (state the link angles, input their change), so with no
preview and no active constraint the first move equals the LQR law
``u_1 - u_0 = -K u_0`` (``tests/test_classical.py`` checks this against
``control.dlqr``). The Hessian is block tridiagonal (4x4 blocks): OSQP gets it
sparse, is set up once, and each step only its values (``Px``, ``Ax``) and
vectors are updated and the shifted solution warm-starts it, under an
iteration cap (``time_limit`` is 0, no wall-clock cap, by default: reruns are
bit for bit). Any solver that qpsolvers offers can be
selected by name instead.
"""

from __future__ import annotations

import time
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from suspension.controllers.mpc_model import _SIDES, Stages
from suspension.sim.kinematics import LINK_LIMIT
from suspension.types import Array


class QPSettings(Protocol):
    """What the QP reads of the MPC's settings (the fields of :class:`~suspension.controllers.mpc.MPCSettings`)."""

    @property
    def horizon(self) -> int:
        """Stages N."""

    @property
    def dt(self) -> float | None:
        """Model step, s (bound before the QP is built)."""

    @property
    def q_pitch(self) -> float:
        """Pitch weight."""

    @property
    def q_roll(self) -> float:
        """Roll weight."""

    @property
    def q_contact(self) -> float:
        """Contact-residual weight."""

    @property
    def r_effort(self) -> float:
        """Weight on the links away from the reference."""

    @property
    def r_rate(self) -> float:
        """Weight on the links' change per step."""

    @property
    def rate_limit(self) -> float:
        """Largest link rate, rad/s."""

    @property
    def solver(self) -> str:
        """``osqp`` or a qpsolvers name."""

    @property
    def max_iter(self) -> int:
        """OSQP's iteration cap."""

    @property
    def time_limit(self) -> float:
        """OSQP's wall-time cap, s (0: none)."""

    @property
    def eps_abs(self) -> float:
        """OSQP's absolute tolerance."""

    @property
    def eps_rel(self) -> float:
        """OSQP's relative tolerance."""


class QP:
    """The MPC's QP with a fixed sparsity pattern; OSQP set up once or a qpsolvers solver per call."""

    def __init__(self, settings: QPSettings) -> None:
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


__all__ = ["QP", "QPSettings", "lqr_terminal"]
