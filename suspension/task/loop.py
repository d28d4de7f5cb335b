"""The closed loop's sensing half: simulator -> noisy IMU -> estimator -> observation.

:func:`build_loop` is the one place a closed loop is built for a scenario,
an actuation and an episode seed: the evaluation harness, the parallel
runner, the video renderer, the viewer and the gymnasium environment all call
it, so all of them hand controllers exactly the same observation. A
:class:`ClosedLoop` keeps ground truth for scoring (:meth:`ClosedLoop.truth`)
apart from what controllers see (:meth:`ClosedLoop.observation`), and hands
controllers the control period in every observation (``Observation.dt``).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import numpy as np

from suspension.estimation.base import Estimate, Estimator, euler_rates, update_many
from suspension.estimation.base import gap as estimator_gap
from suspension.estimation.factory import DEFAULT_ESTIMATOR, make_estimator
from suspension.estimation.imu import ImuMount, ImuNoise
from suspension.sim.rover import RoverSim
from suspension.task.faults import Fault, FaultSchedule, scan_blackout
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.task.perception import TerrainPerception
from suspension.task.preview import MapPreview
from suspension.types import Array

if TYPE_CHECKING:
    from suspension.task.scenario import Scenario


_NO_COVARIANCE = np.zeros((2, 2))
_NO_COVARIANCE.flags.writeable = False  # shared by every truth estimate: nobody may write into it


class ClosedLoop:
    """One rover with its IMU and estimator, stepped once per control period."""

    def __init__(
        self,
        sim: RoverSim,
        *,
        imu_noise: str = "ideal",
        estimator: str = DEFAULT_ESTIMATOR,
        faults: tuple[Fault, ...] = (),
        perception: str = "ideal",
        imu_mount_deg: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        """Wire the sim to an IMU noise model and an estimator.

        Args:
            sim: The rover simulation.
            imu_noise: IMU noise preset name.
            estimator: Estimator name.
            faults: Faults to inject (:mod:`suspension.task.faults`).
            perception: Terrain-perception preset (:data:`suspension.task.sensors.PRESETS`):
                ``ideal`` hands over the map's exact distance and height, as the paper did.
            imu_mount_deg: The IMU mount's (pitch, roll) misalignment, deg: the readings are
                rotated by it before the noise, so the estimator reports the IMU's attitude.
        """
        self.sim = sim
        self.mount = ImuMount(*imu_mount_deg)
        hz = sim.physics.imu_hz
        self.noise = ImuNoise(imu_noise, hz)
        self.estimator: Estimator = make_estimator(estimator, imu_hz=hz, preset=imu_noise, truth=self.truth)
        self._dt_imu = 1.0 / hz
        self.control_dt = sim.physics.control_dt
        self._per_control = sim.physics.imu_per_control
        self.perception = TerrainPerception(perception)
        # The chassis centre's world position, read each period for the ideal preview (MjData's buffers never
        # move; a view kept once saves building one per read).
        self._chassis = sim.model.body("chassis").id
        self._xpos = sim.data.xpos
        self.terrain_estimate: tuple[float, float] = (NO_OBSTACLE_DISTANCE, 0.0)
        """The perceived (distance to the next face, its height), m, of the latest step."""
        self.terrain_preview: Array | None = None
        """The sensed terrain preview of the latest step (None under exact perception: read from the map)."""
        self.speed = 0.7
        self.estimate = self.truth()
        self.last_imu = np.zeros((sim.physics.imu_per_control, 6))
        self.faults = tuple(faults)
        self.schedule = FaultSchedule(self.faults, sim) if self.faults else None
        self.imu_age = 0.0

    def __deepcopy__(self, memo: dict[int, Any]) -> ClosedLoop:
        """An independent loop in the same state (the run-up pool's copy): the chassis view bound to the copy's sim."""
        new = object.__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            if k != "_xpos":
                new.__dict__[k] = copy.deepcopy(v, memo)
        new._xpos = new.sim.data.xpos
        return new

    def reset(self, *, seed: int | None = None, speed: float = 0.7) -> Observation:
        """Reset the sim, the noise realisation and the estimator."""
        self.sim.reset(seed=seed)
        self.noise.reset(seed=seed)
        self.estimator.reset(seed=seed)
        self.speed = speed
        # The estimator starts from one still reading, as a rover powering up would.
        clean = self.mount.rotate(self.sim.imu()[None, :])
        self.last_imu = self.noise.corrupt(clean)
        self.estimate = update_many(self.estimator, self.last_imu, self._dt_imu)
        self.imu_age = 0.0
        if self.schedule is not None:
            self.schedule.reset()
            self._update_faults()
        # Its own stream: the same seed must not give the IMU and the scan the same random draws.
        scan_seed = None if seed is None else int(np.random.SeedSequence([seed, 1]).generate_state(1)[0])
        self.perception.reset(seed=scan_seed)
        self._perceive(0.0)
        return self.observation()

    def step(self, targets: Array | None) -> Observation:
        """Apply ``targets`` for one control period and return the next observation."""
        if self.schedule is None:
            self.sense(self.sim.step(targets, self.speed).imu)
            self._perceive(self.control_dt)
            return self.observation()
        self._update_faults()
        clean = self.schedule.imu_spike(self.sim.step(targets, self.speed).imu)
        if self.schedule.imu_dropped:
            self.noise.corrupt(clean)  # drawn and lost: after the dropout the noise is the fault-free one
            self.imu_age += self.control_dt
        else:
            if self.imu_age > 0.0:
                # Readings are back: the estimator learns how long it went without them.
                estimator_gap(self.estimator, self.imu_age)
            self.sense(clean)
            self.imu_age = 0.0
        self._perceive(self.control_dt)
        return self.observation()

    def _update_faults(self) -> None:
        """Fire the fault triggers reached now (from ground truth) and apply the servo and scan faults."""
        assert self.schedule is not None
        faces = self.sim.faces()
        front = max(self.sim.wheel_positions()[[0, 3], 0].tolist())
        self.schedule.update(self.sim.time, front - faces[0].x if faces else None)
        scan_blackout(self.perception, self.schedule.scan_dropped)

    def _perceive(self, dt: float) -> None:
        """Advance the terrain perception by ``dt`` (exact perception is read on demand instead)."""
        if not self.perception.spec.exact:
            est = self.estimate
            self.terrain_estimate = self.perception.update(self.sim, est.pitch, est.roll, dt)
            self.terrain_preview = self.perception.preview_map.preview

    def terrain_truth(self) -> tuple[float, float]:
        """The true (distance from the chassis centre to the next face, its height), m (50 and 0 if none)."""
        x = self.sim.chassis_x()
        face = self.sim.next_face()
        distance = face.x - x if face is not None else NO_OBSTACLE_DISTANCE
        height = face.height if face is not None else 0.0
        return distance, height

    def sense(self, clean: Array) -> None:
        """Rotate clean IMU samples, shape (n, 6), into the IMU's mount, corrupt them and feed them to the estimator.

        :meth:`step` calls it with the control period the sim just produced;
        replaying recorded samples through it (any number of whole periods at
        once: the noise is drawn row by row and the estimator fed period by
        period) reproduces the estimate of a run without stepping the physics.
        """
        noisy = self.noise.corrupt(self.mount.rotate(clean))
        per = self._per_control
        self.last_imu = noisy[-per:]
        # One estimator call per control period (the filter's correction period), as a stepped run makes.
        for start in range(0, len(noisy), per):
            self.estimate = update_many(self.estimator, noisy[start : start + per], self._dt_imu)

    def truth(self) -> Estimate:
        """The true attitude and rates (for scoring and the truth estimator only)."""
        pitch, roll = self.sim.chassis_pitch_roll()
        # The rates as Python floats (one call, not three numpy-scalar reads); the truth has no covariance.
        pitch_rate, roll_rate = euler_rates(self.sim.chassis_rates().tolist(), pitch, roll)
        return Estimate(pitch, roll, pitch_rate, roll_rate, _NO_COVARIANCE)

    def observation(self) -> Observation:
        """What a controller sees now: the estimate, the terrain ahead and the encoders."""
        est = self.estimate
        links = self.sim.link_angles()
        if self.schedule is not None:
            links = links + self.schedule.encoder_offset
        # Exact perception reads the map now (so a restored or replayed state is seen at once).
        if self.perception.spec.exact:
            distance, height = self.terrain_truth()
            # The map's preview at this moment's pose, computed only if a controller reads it.
            xpos, body = self._xpos, self._chassis
            preview: Array | MapPreview | None = MapPreview(
                self.sim.terrain, xpos.item(body, 0), xpos.item(body, 1), xpos.item(body, 2)
            )
        else:
            distance, height = self.terrain_estimate
            preview = self.terrain_preview
        return Observation(
            t=self.sim.time,
            pitch=est.pitch,
            roll=est.roll,
            pitch_rate=est.pitch_rate,
            roll_rate=est.roll_rate,
            distance=distance,
            obstacle_height=height,
            link_angles=links,
            link_rates=self.sim.link_rates(),
            speed=self.speed,
            dt=self.control_dt,
            imu_age=self.imu_age,
            scan_age=0.0 if self.perception.spec.exact else self.perception.scan_age,
            preview_source=preview,
        )


def build_loop(scenario: Scenario, actuation: str, seed: int | None = None) -> ClosedLoop:
    """The closed loop (sim + IMU + estimator) for a scenario, an actuation and an episode seed.

    Args:
        scenario: The scenario (terrain, plant, payload, servo gain scatter, rover, IMU preset and mount,
            estimator, perception).
        actuation: ``servo`` or ``passive``.
        seed: The episode seed (seeded terrains draw from it); default the scenario's.
    """
    sim = RoverSim(
        scenario.build_terrain(seed),
        scenario.plant(),
        actuation=actuation,
        payload_kg=scenario.payload_kg,
        rover=scenario.rover,
        payload_x=scenario.payload_x,
        servo_gain_scale=scenario.servo_gain_scale,
    )
    return ClosedLoop(
        sim,
        imu_noise=scenario.imu_noise,
        estimator=scenario.estimator,
        perception=scenario.perception,
        imu_mount_deg=scenario.imu_mount_deg,
        faults=scenario.faults,
    )
