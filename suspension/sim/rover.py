"""The rover simulation: owns MjModel/MjData and nothing else.

:class:`RoverSim` resets to the ``home`` keyframe, steps the physics for one
control period with a command for the four control-link angles and the wheel
speed, and offers named reads. Indices are looked up once at construction.

Conventions (SI units, radians):

* pitch is positive nose-up, roll positive left-side-up, yaw positive to the
  left (Z-Y-X Euler angles of the chassis with the pitch sign flipped so that
  climbing a step reads positive);
* link angles are in the paper's action order ``[rear_left, rear_right,
  front_left, front_right]``; a positive angle swings the link's lower end
  backwards;
* IMU readings are ``[gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z]`` in
  the chassis frame, clean (noise is the estimation layer's business), sampled
  at ``PhysicsSettings.imu_hz`` within each control period.

The control-link servos are MuJoCo position actuators (P and D at the physics
rate, implicit in the integrator). The paper's integral term is added here at
the control rate as a target offset ``ki/kp * integral(error)``, clamped for
anti-windup: with ki/kp = 0.18 /s it is slow enough that 50 Hz sampling is
exact for practical purposes and costs nothing per substep. A per-link gain
scale ``s`` (a unit's scatter about the nominal servo) multiplies that link's
P, I and D: MuJoCo's kp and kv are scaled, the offset ratio
``(s ki) / (s kp)`` is unchanged, and the clamp holds ``s ki * integral`` at
the integral torque limit.

A diverging simulation (non-finite state, a MuJoCo warning, or the five-bar
closure opening past ``closure_tolerance``) raises :class:`SimulationError`.

Cost: the reads are indexed with arrays looked up at construction, the closure
violation (computed by the health check) and the chassis Euler angles are
computed once per control period and cached until the state changes through
:meth:`RoverSim.step`, :meth:`RoverSim.reset` or :meth:`RoverSim.restore` (code
that writes ``data`` directly must step, reset or restore before reading
them again), and the wheel contacts are
one vectorised look-up over MuJoCo's contact list (``benchmarks/sim_speed.py``
measures the sim against raw ``mj_step``).
"""

from __future__ import annotations

import copy
import math
import operator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension.settings import check_range
from suspension.sim.kinematics import LINK_LIMIT, FiveBar, FiveBarGeometry
from suspension.sim.physics import PhysicsSettings
from suspension.sim.scene import (
    DEFAULT_SERVO_GAIN_SCALE,
    DRIVES,
    LINK_JOINTS,
    SERVOS,
    WHEEL_RADIUS,
    WHEELS,
    build_model,
    front_axle_x,
)
from suspension.sim.terrain import Face, StepTerrain, Terrain
from suspension.types import Array

OVERTURN_ANGLE = math.radians(90.0)
"""Bogie rotation relative to its parent link that counts as an overturn."""
SPEED_RANGE = (0.05, 2.0)
"""Allowed commanded forward speed, m/s."""


def _as_slice(index: Array) -> slice | Array:
    """``index`` as the slice it spans if its entries are consecutive and ascending, else itself.

    A slice writes into an array without numpy's advanced-indexing machinery, which costs more
    than the write on a hot path.
    """
    ids = index.tolist()
    if ids and ids == list(range(ids[0], ids[0] + len(ids))):
        return slice(ids[0], ids[0] + len(ids))
    return index


class SimulationError(RuntimeError):
    """The simulation diverged (NaN, MuJoCo warning, or an open closure)."""


@dataclass(frozen=True)
class StepResult:
    """What one control period produced."""

    imu: Array
    """Clean IMU samples taken during the period, shape (imu_per_control, 6)."""
    applied: Array | None
    """Link-angle targets actually applied after clipping (None when passive)."""


@dataclass(frozen=True)
class SimSnapshot:
    """The state :meth:`RoverSim.restore` continues from."""

    data: mujoco.MjData
    """A full copy of the MjData (derived quantities and solver warm start included)."""
    integral: Array
    """The servos' integrated angle errors, rad s."""
    targets: Array
    """The last applied link targets, rad."""


def euler_from_xmat(xmat: ArrayLike) -> tuple[float, float, float]:
    """(pitch nose-up, roll left-up, yaw left) of a 3x3 body-to-world rotation."""
    # Python floats: the same values as numpy scalars, at a fraction of the cost per read.
    r: list[float] = np.asarray(xmat, dtype=float).ravel().tolist()
    if len(r) != 9:
        raise ValueError(f"a rotation matrix has 9 entries, got {len(r)}")
    pitch = math.asin(max(-1.0, min(1.0, r[6])))
    roll = math.atan2(r[7], r[8])
    yaw = math.atan2(r[3], r[0])
    return pitch, roll, yaw


class RoverSim:
    """The rover on its terrain, stepped one control period at a time."""

    def __init__(
        self,
        terrain: Terrain | None = None,
        physics: PhysicsSettings | None = None,
        *,
        actuation: str = "servo",
        payload_kg: float = 0.0,
        rover: str = "fivebar",
        payload_x: float = 0.0,
        servo_gain_scale: tuple[float, float, float, float] = DEFAULT_SERVO_GAIN_SCALE,
    ) -> None:
        """Build and compile the scene.

        Args:
            terrain: The terrain (default: the 0.32 m step).
            physics: Plant settings (default: :class:`PhysicsSettings`).
            actuation: ``"servo"`` (active) or ``"passive"`` (torsion springs).
            payload_kg: Extra mass on the chassis, kg.
            rover: ``"fivebar"`` (default) or ``"rocker-bogie"`` (passive only).
            payload_x: Fore-aft position of the payload on the chassis, m (+ forward).
            servo_gain_scale: Per-link multiplier on the servos' P/I/D gains (paper order).
        """
        self.terrain: Terrain = terrain if terrain is not None else StepTerrain()
        self.physics = physics or PhysicsSettings()
        self.actuation = actuation
        self.payload_kg = payload_kg
        self.rover = rover
        self.payload_x = payload_x
        self.servo_gain_scale = servo_gain_scale
        self.model = build_model(
            self.terrain,
            self.physics,
            actuation=actuation,
            payload_kg=payload_kg,
            rover=rover,
            payload_x=payload_x,
            servo_gain_scale=servo_gain_scale,
        )
        self.data = mujoco.MjData(self.model)
        self._bind_views()
        m = self.model
        self._key = m.key("home").id
        self._chassis = m.body("chassis").id
        self._imu_gyro = self._sensor_slice("imu_gyro")
        self._imu_accel = self._sensor_slice("imu_accel")
        # Gyro and accelerometer are adjacent in sensordata (in that order): one slice reads both.
        self._imu_both = (
            slice(self._imu_gyro.start, self._imu_accel.stop) if self._imu_gyro.stop == self._imu_accel.start else None
        )
        self._drive = np.array([m.actuator(a).id for a in DRIVES])
        self._drive_ctrl = _as_slice(self._drive)
        self._wheel_body = np.array([m.body(w).id for w in WHEELS])
        # The six wheel centres' x out of a list of every body's x (no fancy index on the hot path).
        self._wheel_x_of = operator.itemgetter(*self._wheel_body.tolist())
        self._wheel_geom = np.array([m.geom(w).id for w in WHEELS])
        # Geom id -> wheel index (-1 for every other geom), for the vectorised contact scan.
        self._wheel_of_geom = np.full(m.ngeom + 1, -1, dtype=np.intp)
        self._wheel_of_geom[self._wheel_geom] = np.arange(len(WHEELS))
        self.fivebar: dict[str, FiveBar] = {}
        if rover == "fivebar":
            # Index arrays as intp (MuJoCo's address arrays are int32): numpy's fancy indexing is several times
            # cheaper with intp indices, and these run every control step.
            self._link_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in LINK_JOINTS], dtype=np.intp)
            self._link_dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in LINK_JOINTS], dtype=np.intp)
            self._servo = np.array([m.actuator(a).id for a in SERVOS])
            self._servo_ctrl = _as_slice(self._servo)
            bogies: tuple[str, ...] = ("bogie_front_left", "bogie_rear_left", "bogie_front_right", "bogie_rear_right")
            # The two halves of each side's closure (site ids): closure_violation subtracts them.
            self._closure_pairs = tuple(
                (m.site(f"closure_front_{side}").id, m.site(f"closure_rear_{side}").id) for side in ("left", "right")
            )
            mujoco.mj_resetDataKeyframe(m, self.data, self._key)
            mujoco.mj_kinematics(m, self.data)
            self.fivebar = {side: FiveBar(FiveBarGeometry.from_data(self.data, side)) for side in ("left", "right")}
        else:
            # No control links: the link reads are zeros, and there is no loop to close.
            self._link_qpos = self._link_dof = self._servo = np.zeros(0, dtype=int)
            self._servo_ctrl = _as_slice(self._servo)
            bogies = ("bogie_left", "bogie_right")
            self._closure_pairs = ()
            self._rocker_qpos = np.array(
                [m.jnt_qposadr[m.joint(j).id] for j in ("rocker_left", "rocker_right")], dtype=np.intp
            )
        self._bogie_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in bogies], dtype=np.intp)
        # The terrain is frozen: its faces and finish line are read every control step, so look them up once.
        self._faces = self.terrain.faces(front_axle_x())
        self._finish_x = self.terrain.finish_x(front_axle_x())
        self._substeps = self.physics.substeps
        self._imu_per_control = self.physics.imu_per_control
        self._imu_every = self._substeps // self._imu_per_control
        self._integral = np.zeros(4)
        # The I term's torque, ki * scale * integral, is clamped per link at the integral limit; its target
        # offset (ki * scale) / (kp * scale) * integral = ki / kp * integral does not depend on the scale.
        ki = self.physics.servo_ki
        # Per link, the largest |integral| (rad s) as Python floats for the servo step; None without an I term.
        limit = (
            self.physics.servo_integral_limit / (ki * np.asarray(servo_gain_scale, dtype=float)) if ki > 0.0 else None
        )
        self._integral_limits = np.broadcast_to(limit, (4,)).tolist() if limit is not None else None
        self._warnings = 0
        self._closure: float | None = None  # closure violation of the current state, once computed
        self._euler: tuple[float, float, float] | None = None  # chassis (pitch, roll, yaw) of the current state
        self._vel6 = np.zeros(6)  # mj_objectVelocity's output buffer
        # Injected link faults (suspension.task.faults): the servos' own gains, to restore on reset.
        self._servo_gains = (
            (m.actuator_gainprm[self._servo, 0].copy(), m.actuator_biasprm[self._servo, 1:3].copy())
            if rover == "fivebar"
            else None
        )
        self._stuck: dict[int, float] = {}
        self.link_faults: list[str] = ["", "", "", ""]
        """Each link's injected fault: ``""``, ``"limp"`` or ``"stuck"`` (cleared by :meth:`reset`)."""
        self.reset()

    def _sensor_slice(self, name: str) -> slice:
        sid = self.model.sensor(name).id
        adr = int(self.model.sensor_adr[sid])
        return slice(adr, adr + int(self.model.sensor_dim[sid]))

    # ------------------------------------------------------------------ control
    def reset(self, *, seed: int | None = None) -> None:
        """Reset to the ``home`` keyframe.

        The physics has no randomness, so ``seed`` changes nothing here; it is
        accepted so that every layer shares one reset signature.
        """
        del seed
        if any(self.link_faults):
            self.clear_link_faults()
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._key)
        self.data.ctrl[:] = 0.0
        self._integral[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._warnings = self._warning_count()
        self._closure = None
        self._euler = None

    def _bind_views(self) -> None:
        # A view into MjData's warning counters (the data object lives as long as the sim), read every step.
        self._warning_number = self.data.warning.number
        # Views of the arrays read every control step: each attribute access on MjData builds a new numpy
        # view (about 0.3 us, more with cold caches after the physics), and the buffers never move.
        self._sensordata = self.data.sensordata
        self._qpos = self.data.qpos
        self._qvel = self.data.qvel
        self._xpos = self.data.xpos
        self._site_xpos = self.data.site_xpos
        self._xmat = self.data.xmat
        self._qfrc_spring = self.data.qfrc_spring
        self._qfrc_damper = self.data.qfrc_damper

    def __deepcopy__(self, memo: dict[int, Any]) -> RoverSim:
        """An independent sim in the same state: model and data copied whole, the views bound to the new data.

        (A plain deep copy would leave the views as free arrays, read by the copy but no longer written by
        its physics.)
        """
        new = object.__new__(type(self))
        memo[id(self)] = new
        model = copy.deepcopy(self.model, memo)
        data = mujoco.MjData(model)
        mujoco.mj_copyData(data, model, self.data)
        memo[id(self.data)] = data
        views = {"_warning_number", "_sensordata", "_qpos", "_qvel", "_xpos", "_site_xpos", "_xmat"}
        views |= {"_qfrc_spring", "_qfrc_damper"}
        for k, v in self.__dict__.items():
            if k not in views:
                new.__dict__[k] = copy.deepcopy(v, memo)
        new.model, new.data = model, data
        new._bind_views()
        return new

    def snapshot(self) -> SimSnapshot:
        """A copy of the whole simulation state (MjData and the servo integrators), for :meth:`restore`."""
        data = mujoco.MjData(self.model)
        mujoco.mj_copyData(data, self.model, self.data)
        return SimSnapshot(data=data, integral=self._integral.copy(), targets=self._last_targets().copy())

    def restore(self, snapshot: SimSnapshot) -> None:
        """Continue from ``snapshot``, bit for bit as if this sim had run to it.

        The snapshot may come from another sim whose model has the same sizes
        (the same rover on terrain with the same geoms, differently placed): the
        caller vouches that the difference did not touch the state (e.g. an
        obstacle the rover has not reached yet).

        Raises:
            ValueError: If the snapshot's model sizes differ from this model's.
        """
        src = snapshot.data.model
        sizes = ("nq", "nv", "nu", "na", "nbody", "ngeom", "nsite", "nsensordata", "neq", "nkey")
        diff = [n for n in sizes if getattr(src, n) != getattr(self.model, n)]
        if diff:
            raise ValueError(f"snapshot is from a model with different sizes ({', '.join(diff)})")
        mujoco.mj_copyData(self.data, self.model, snapshot.data)
        self._integral[:] = snapshot.integral
        self._targets = snapshot.targets.copy()
        self._warnings = self._warning_count()
        self._closure = None
        self._euler = None

    def set_link_fault(self, index: int, mode: str) -> None:
        """Inject a fault on control link ``index`` (paper order) until :meth:`reset`.

        ``limp``: the servo's P, D and I gains are zeroed in the model, so it
        produces no torque and the link moves with the chain. ``stuck``: the
        servo keeps its gains but holds the angle the link has now, whatever it
        is commanded (the other link of that side is then kept inside the
        five-bar's reachable set with it).
        """
        if self._servo_gains is None:
            raise ValueError(f"the {self.rover} rover has no control links to fault")
        if mode not in ("limp", "stuck"):
            raise ValueError(f"link fault {mode!r} is not valid: choose limp or stuck")
        self.link_faults[index] = mode
        if mode == "limp":
            a = self._servo[index]
            self.model.actuator_gainprm[a, 0] = 0.0
            self.model.actuator_biasprm[a, 1:3] = 0.0
            self._stuck.pop(index, None)
        else:
            self._stuck[index] = float(self.data.qpos[self._link_qpos[index]])

    def clear_link_faults(self) -> None:
        """Restore every servo's gains and release every held link."""
        if self._servo_gains is not None:
            gain, bias = self._servo_gains
            self.model.actuator_gainprm[self._servo, 0] = gain
            self.model.actuator_biasprm[self._servo, 1:3] = bias
        self._stuck.clear()
        self.link_faults = ["", "", "", ""]

    def _hold_stuck(self, targets: Array) -> Array:
        """``targets`` with stuck links at their held angle and their side's other link reachable with it."""
        t = targets.copy()
        for i, held in self._stuck.items():
            t[i] = held
        for side, (rear, front) in (("left", (0, 2)), ("right", (1, 3))):
            fb = self.fivebar[side]
            if fb.reachable(t[front], t[rear], LINK_LIMIT):
                continue
            # Move the side's free link from its present (reachable) angle towards its command, as far as allowed.
            free = front if rear in self._stuck else rear
            if free in self._stuck:
                continue  # both held: nothing to choose
            now = float(self.data.qpos[self._link_qpos[free]])
            want = float(t[free])
            lo, hi = 0.0, 1.0
            for _ in range(14):
                mid = 0.5 * (lo + hi)
                t[free] = now + mid * (want - now)
                if fb.reachable(t[front], t[rear], LINK_LIMIT):
                    lo = mid
                else:
                    hi = mid
            t[free] = now + lo * (want - now)
        return t

    def clip_links(self, targets: ArrayLike) -> Array:
        """Clip four link-angle targets (paper order) into limits and the reachable set."""
        if not self.fivebar:
            raise ValueError(f"the {self.rover} rover has no control links to command")
        t = np.asarray(targets, dtype=float).reshape(4).tolist()
        if not all(map(math.isfinite, t)):
            raise ValueError(f"link targets must be finite, got {t}")
        left_f, left_r = self.fivebar["left"].clip(t[2], t[0], LINK_LIMIT)
        right_f, right_r = self.fivebar["right"].clip(t[3], t[1], LINK_LIMIT)
        return np.array([left_r, right_r, left_f, right_f])

    def step(self, link_targets: ArrayLike | None = None, wheel_speed: float = 0.7) -> StepResult:
        """Advance one control period.

        Args:
            link_targets: Four control-link angle targets (rad, paper order), or
                ``None`` to hold the servos at their last targets (ignored when
                passive).
            wheel_speed: Commanded forward speed, m/s (all six wheels).

        Returns:
            The IMU samples of the period and the applied link targets.
        """
        check_range("speed", wheel_speed, -SPEED_RANGE[1], SPEED_RANGE[1], unit="m/s")
        d = self.data
        d.ctrl[self._drive_ctrl] = wheel_speed / WHEEL_RADIUS
        applied: Array | None = None
        if self.actuation == "servo":
            targets = self.clip_links(link_targets) if link_targets is not None else self._last_targets()
            if self._stuck:
                targets = self._hold_stuck(targets)
            # The PI servo's target offset in Python floats, link by link: the same IEEE operations as the
            # elementwise numpy expressions (integral += error dt, clamped; cmd = target + ki/kp integral,
            # clamped to the link range), without a dozen numpy calls on 4-vectors every step.
            ki, kp = self.physics.servo_ki, self.physics.servo_kp
            gain = ki / kp if kp > 0.0 else None
            dt, lims = self.physics.control_dt, self._integral_limits
            t, q = targets.tolist(), self._qpos[self._link_qpos].tolist()
            integral = self._integral.tolist()
            cmd = [0.0] * 4
            for i in range(4):
                v = integral[i] + (t[i] - q[i]) * dt
                if lims is not None:
                    v = min(max(v, -lims[i]), lims[i])
                integral[i] = v
                c = t[i] + gain * v if gain is not None else t[i] + 0.0
                cmd[i] = min(max(c, -LINK_LIMIT), LINK_LIMIT)
            self._integral[:] = integral
            d.ctrl[self._servo_ctrl] = cmd
            self._targets = targets
            applied = targets
        self._closure = None
        self._euler = None
        imu = np.empty((self._imu_per_control, 6))
        model, every, both, sensors = self.model, self._imu_every, self._imu_both, self._sensordata
        for k in range(self._imu_per_control):
            mujoco.mj_step(model, d, nstep=every)
            if both is not None:
                imu[k] = sensors[both]
            else:
                imu[k, :3] = sensors[self._imu_gyro]
                imu[k, 3:] = sensors[self._imu_accel]
        self._check_health()
        return StepResult(imu=imu, applied=applied)

    def _last_targets(self) -> Array:
        return getattr(self, "_targets", np.zeros(4))

    def _warning_count(self) -> int:
        return sum(self._warning_number.tolist())  # 8 counters: cheaper as Python ints than a numpy reduction

    def _check_health(self) -> None:
        d = self.data
        # A sum is finite iff every term is (short of overflow past 1e308, itself a divergence); summing
        # the Python floats of these short vectors costs less than a numpy reduction, every step.
        if not (math.isfinite(sum(self._qpos.tolist())) and math.isfinite(sum(self._qvel.tolist()))):
            raise SimulationError(f"non-finite state at t={d.time:.3f} s")
        count = self._warning_count()
        if count > self._warnings:
            names = [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning) if w.number > 0]
            raise SimulationError(f"MuJoCo warning(s) {', '.join(names)} at t={d.time:.3f} s")
        viol = self.closure_violation()
        if viol > self.physics.closure_tolerance:
            raise SimulationError(
                f"five-bar closure opened by {viol * 1000:.1f} mm at t={d.time:.3f} s "
                f"(tolerance {self.physics.closure_tolerance * 1000:.1f} mm)"
            )

    # ------------------------------------------------------------------ reads
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    def chassis_pitch_roll_yaw(self) -> tuple[float, float, float]:
        """True chassis (pitch, roll, yaw), rad: for scoring, never for controllers.

        Computed once per state and cached like :meth:`closure_violation` (the
        loop's truth, the harness and the env all read it every step).
        """
        if self._euler is None:
            self._euler = euler_from_xmat(self._xmat[self._chassis])
        return self._euler

    def chassis_pitch_roll(self) -> tuple[float, float]:
        """True chassis (pitch, roll), rad."""
        p, r, _ = self.chassis_pitch_roll_yaw()
        return p, r

    def chassis_rates(self) -> Array:
        """True chassis angular velocity in the chassis frame, rad/s."""
        return self._sensordata[self._imu_gyro].copy()

    def chassis_position(self) -> Array:
        """Chassis centre in the world, m."""
        return self._xpos[self._chassis].copy()

    def chassis_x(self) -> float:
        """Chassis centre's world x, m (``chassis_position()[0]`` as a Python float, without the copy)."""
        return self._xpos.item(self._chassis, 0)

    def chassis_velocity(self) -> Array:
        """Chassis centre's linear velocity in the world, m/s."""
        vel = self._vel6
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._chassis, vel, 0)
        return vel[3:].copy()

    def forward_speed(self) -> float:
        """Chassis speed along world x, m/s."""
        return float(self._qvel[0])

    def vertical_acceleration(self) -> float:
        """Chassis vertical acceleration in the world, m/s^2 (gravity excluded)."""
        return float(self.data.qacc[2])

    def link_angles(self) -> Array:
        """Control-link angles, rad (paper order; zeros for a rover without control links)."""
        if not self.fivebar:
            return np.zeros(4)
        return self._qpos[self._link_qpos]  # an index array makes a copy already

    def link_rates(self) -> Array:
        """Control-link angular rates, rad/s (paper order)."""
        if not self.fivebar:
            return np.zeros(4)
        return self._qvel[self._link_dof]

    def link_torques(self) -> Array:
        """Torque on each control link from its servo or its spring and damper, N m."""
        if not self.fivebar:
            return np.zeros(4)
        if self.actuation == "servo":
            return self.data.actuator_force[self._servo]
        return self._qfrc_spring[self._link_dof] + self._qfrc_damper[self._link_dof]

    def bogie_angles(self) -> Array:
        """Bogie hinge angles relative to their parent link, rad.

        Five-bar: front/rear left, front/rear right, relative to the control links.
        Rocker-bogie: left, right, relative to the rockers.
        """
        return self.data.qpos[self._bogie_qpos]

    def overturned(self) -> bool:
        """Whether a bogie has rotated past 90 deg relative to its parent link (bogie overturn)."""
        return any(abs(a) > OVERTURN_ANGLE for a in self._qpos[self._bogie_qpos].tolist())

    def rocker_angles(self) -> Array:
        """Rocker-bogie only: left and right rocker angles, rad (the differential keeps them opposite)."""
        if self.fivebar:
            raise ValueError("the five-bar rover has no rockers")
        return self.data.qpos[self._rocker_qpos]

    def wheel_positions(self) -> Array:
        """Wheel centres in the world, shape (6, 3), order of ``WHEELS``."""
        return self._xpos[self._wheel_body]

    def wheel_x(self) -> tuple[float, ...]:
        """Wheel centres' world x, m, order of ``WHEELS`` (``wheel_positions()[:, 0]`` as Python floats)."""
        x: tuple[float, ...] = self._wheel_x_of(self._xpos[:, 0].tolist())
        return x

    def wheel_contacts(self) -> NDArray[np.bool_]:
        """Whether each wheel touches the terrain, order of ``WHEELS``."""
        touching = np.zeros(len(WHEELS) + 1, dtype=bool)  # the last slot collects every non-wheel geom
        d = self.data
        if d.ncon:
            # MuJoCo's geom ids are int32; numpy's fancy indexing is several times cheaper with intp indices.
            touching[self._wheel_of_geom[d.contact.geom[: d.ncon].astype(np.intp)]] = True
        return touching[:-1]

    def imu(self) -> Array:
        """The latest clean IMU reading ``[gyro(3), accel(3)]``."""
        return np.concatenate([self.data.sensordata[self._imu_gyro], self.data.sensordata[self._imu_accel]])

    def closure_violation(self) -> float:
        """Largest distance between the two halves of a closure, m (0 without a closed chain).

        Computed once per state (the health check of :meth:`step` computes it) and
        cached until the next :meth:`step`, :meth:`reset` or :meth:`restore`; code
        that writes ``data`` directly must not rely on it until then.
        """
        if self._closure is None:
            worst = 0.0
            if self._closure_pairs:
                # Python floats for these few sites: the products and the left-to-right sum numpy's row
                # sum makes, bit for bit, without its calls. The largest squared gap, then one sqrt.
                x = self._site_xpos.tolist()
                for a, b in self._closure_pairs:
                    pa, pb = x[a], x[b]
                    dx, dy, dz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
                    worst = max(worst, dx * dx + dy * dy + dz * dz)
            self._closure = math.sqrt(worst)
        return self._closure

    def faces(self) -> tuple[Face, ...]:
        """The terrain's obstacle faces in world x."""
        return self._faces

    def finish_x(self) -> float:
        """World x every wheel must pass for the traversal to count as crossed."""
        return self._finish_x

    def next_face(self) -> Face | None:
        """The first face that the rearmost wheel has not yet cleared by a wheel radius."""
        x = min(self.wheel_x())
        for face in self._faces:
            if face.x + WHEEL_RADIUS > x:
                return face
        return None
