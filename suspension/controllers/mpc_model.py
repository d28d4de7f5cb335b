"""The MPC's quasi-static kinematic model, its terrain preview and its linearisation about the previous plan.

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
attitude now (offset-free feedback through the estimate, which the controller adds:
:meth:`~suspension.controllers.mpc.MPCController.stages`). The QP over these stages is
:mod:`suspension.controllers.mpc_qp`.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.sim.kinematics import FiveBar, casadi_pose, shipped_fivebar, shipped_track_half
from suspension.sim.scene import WHEEL_RADIUS
from suspension.types import Array

_SIDES = (("left", 2, 0), ("right", 3, 1))  # side, index of its front link, of its rear link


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
            fn = self.wheels_function()
            self._wheels_in, self._wheels_out = np.zeros(4), np.zeros(12)
            buf, ev = fn.buffer()
            buf.set_arg(0, _view(self._wheels_in))
            buf.set_res(0, _view(self._wheels_out))
            self._wheels_eval = (fn, buf, ev)
        self._wheels_in[:] = u
        self._wheels_eval[2]()
        return self._wheels_out[:6].copy(), self._wheels_out[6:].copy()

    def wheels_function(self) -> Any:
        """The compiled CasADi function behind :meth:`wheels_now` (built once per geometry and process)."""
        key = (self.fivebar.geometry, tuple(self.y.tolist()))
        fn = _WHEELS_FUNCTIONS.get(key)
        if fn is None:
            import casadi as ca

            sym = ca.SX.sym("u", 4)
            xs, zs = [], []
            for _, f, r in _SIDES:
                w, _ = casadi_pose(self.fivebar, sym[f], sym[r])
                xs.append(w[:, 0])
                zs.append(w[:, 1])
            fn = _compiled(ca.Function("mpc_wheels", [sym], [ca.densify(ca.vertcat(*xs, *zs))]))
            _WHEELS_FUNCTIONS[key] = fn
        return fn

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
_WHEELS_FUNCTIONS: dict[tuple[Any, ...], Any] = {}
"""Compiled wheel-position functions by geometry (each compiled once per process)."""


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


@functools.cache
def _build_dir() -> str:
    import atexit
    import shutil
    import tempfile

    tmp = tempfile.mkdtemp(prefix="suspension-casadi-")
    atexit.register(shutil.rmtree, tmp, True)
    return tmp


__all__ = [
    "STAGE_ROWS",
    "KinematicModel",
    "Stages",
    "planned_height",
]
