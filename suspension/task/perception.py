"""Terrain perception: the distance to the next face and its height, from a simulated scan and odometry.

The paper's observation includes the horizontal distance from the chassis
centre to the next obstacle face and the face's height. The ``ideal`` preset
returns them exactly, as the simulator knows them (a perfect map and perfect
localisation: the paper's assumption). The other presets estimate them the way
a rover would:

**Scan.** A fan of ``rays`` rays in the chassis's pitch plane, from the
``terrain_sensor`` site (on the centre line above the chassis's front edge,
0.53 m above flat ground at rest, between the wheels), at elevations from
``elevation_top_deg`` to ``elevation_bottom_deg`` below the chassis's x axis,
is cast with :func:`mujoco.mj_multiRay` against geom group 0 (the terrain's;
the rover's wheels are in groups 1 and 3), excluding the chassis body; a hit on
any other rover body counts as no return. A horizontal scan would pass over a
riser top only a few cm below it, so the fan looks down-forward. The fan is
cast with the *true* pose (plus the sensor's mount error ``mu``), once every
``1 / rate_hz`` s. Each range is corrupted:

    r_meas = r (1 + k) + b + sigma(r) n,   sigma(r) = s0 + s1 r + s2 r^2,   n ~ N(0, 1)

with ``k ~ N(0, range_scale_sigma)`` and ``b ~ U(-range_bias, range_bias)`` drawn
once per episode, a return dropped with probability ``dropout`` and outside
``[range_min, range_max]``.

**Points.** Each return is placed in the chassis frame along its *nominal*
direction and rotated into a level frame by the *estimated* pitch ``p`` and
roll ``phi`` (yaw is ignored: the scan is taken along the heading):

    q = R_y(-p) R_x(phi) (s + r_meas u(theta)),   u(theta) = (cos theta, 0, sin theta)

so ``q_x`` is the horizontal distance ahead of the chassis centre and ``q_z``
the height relative to it. An attitude error ``delta`` (or a mount error)
tilts the profile: a point at horizontal distance ``x`` moves up by about
``x tan(delta)``.

**Step estimator.** The profile's faces, each with its height, are found by
:func:`~suspension.task.faces.find_faces` (:mod:`suspension.task.faces` has the
segmentation and how an attitude error moves a face's height).

**Odometry and the map.** Wheel odometry integrates the six wheel hinges'
angle increments times the wheel radius (0.15 m), with a per-episode scale
error ``N(0, odometry_scale_sigma)`` and white noise of ``odometry_noise``
times each step's increment. Without ``contact_odometry`` the increment is the
mean over the wheels. With it (the wheel contact sensing below), each wheel on
the ground gives its own estimate of the chassis's horizontal advance,

    a_i = R dtheta_i n_z,i - dx_i,

its rolling times the vertical component of its contact normal (1 on level
ground, 0 against a riser, where rolling lifts the wheel instead) minus the
change ``dx_i`` of its offset ahead of the chassis centre (forward kinematics
from the encoders, levelled by the estimated attitude: the suspension moving
the chassis over its wheels); wheels in the air give none, and the increment
is the smallest ``a_i`` (slip only over-reads the way the wheels turn: the
wheel advancing least has slipped least). A scan taken at odometry
``s_k`` that finds a face at ``x_f`` ahead places it at ``s_k + x_f`` in the
odometry frame; its result is applied ``latency_s`` after the scan
(time-stamped, so latency delays the update and the odometry carries it to the
present). Faces are kept in a small map in the odometry frame; a detection
within ``GATE`` (plus 3 sigma) of a mapped face is fused into it by
inverse-variance weighting (position and height; the position's variance
grows by ``ODOMETRY_DRIFT**2`` per metre driven, a measurement's is
``sigma(r)^2``), otherwise it is a new face; a mapped face that ``MAX_MISSES`` scans in a row
should have seen (within ``MISS_RANGE``, beyond their nearest return) and did
not is forgotten. Between scans, and when every
return drops out, the distance is propagated by odometry alone:
``d = s_face - s``. So wheel slip makes it drift. On the 32 cm step the
passive rover stalls as each wheel pair meets the face while its wheels spin
(the mean wheel odometry over-reads by about 0.3 m per stall), and the lidar's
steep beams lose the face once the front wheels have climbed (distance about
0.55 m): without the wheel contact sensing the rear wheels' arrival is read
metres off (the face retired early, the scan's next edge taken for it).

**Wheel contact** (``contact_relocalise``, ``contact_odometry``). The sensing
assumption: the rover knows which of its wheels touch the terrain and the
direction of each contact's normal in its own frame (wheel load / hub force
sensing, or the contact angle estimated from the suspension's kinematics and
the drive torque rising against a stalled wheel), and where each wheel is
relative to the chassis (encoders and the five-bar's forward kinematics). The
simulator supplies them from MuJoCo's contacts (``data.contact``, the wheel
geoms against the terrain's) and the wheel bodies' positions expressed in the
chassis frame, exactly (no noise is added: encoders and contact detection are
far finer than the scan); both are levelled by the *estimated* attitude, so an
attitude error ``delta`` still shows, as about ``-delta z_c`` in a contact
point at height ``z_c`` below the chassis centre. A contact whose normal is
within ``CONTACT_MAX_ELEVATION_DEG`` (45 deg) of horizontal and pushes the
wheel back is on a face: the face is at the contact point, the wheel centre
minus a wheel radius along the normal, ``x_c`` ahead of the chassis centre,
so the mapped face within ``TOUCH_GATE`` of ``s + x_c`` is moved there (its
variance set to ``CONTACT_SIGMA**2``): every update while the wheel presses on
it, through the stall. A face the wheels have met is kept until the rearmost
wheel has met it too and no wheel presses on it (then, as before, until the
estimated distance falls below the rearmost wheel's offset minus a wheel
radius), unless odometry puts it more than ``RETIRE_SLACK`` behind that.

A face is retired, as the simulator retires it, once the
estimated distance falls below the rearmost wheel's offset (forward
kinematics from the encoders, rotated by the estimated attitude) minus a wheel
radius; the next face is the nearest one not retired; with none the output is
(50.0, 0.0). Unlike the simulator's list of faces, the scan also sees real
edges the terrain does not list as faces (the far end of the step's 12 m top).

The presets' figures, and where each comes from, are in :mod:`suspension.task.sensors`.

**Terrain preview** (``Observation.preview``; its equations in
:mod:`suspension.task.preview` and :mod:`suspension.task.preview_map`). Per
side, the mean ground height over 0.1 m cells at
28 look-ahead points, -0.7 to 2.0 m ahead of the chassis centre, relative to the
chassis centre's height. ``ideal``: the map at the true pose. ``lidar`` and
``stereo``: each scan also takes, per side, the sensor's returns along that
wheel track (per beam, the column at which it meets the track: two casts, the
second aimed by the first's ranges), with this preset's noise model, range
offset, scale error and mount error (per-ray noise from the preview's own
random stream: the distance and height above do not move by a bit). The
returns, levelled by the estimated attitude, go into a per-side elevation map
in the odometry frame (2 cm cells) that remembers the ground under the rover,
registered vertically every period to the wheels' contact points; the range
offset is calibrated against the ground under the wheels; returns on a riser
locate a face instead of giving a height, and a drop's hidden edge is placed
between the last return on top and where the next ray passes the top's level.
Error, ``perc_profile_rms_err_cm`` (RMS over both sides' points and the last
2.5 m of the approach; rough ground: every step), passive, Kalman attitude,
median over 5 seeds [worst] (``benchmarks/perception.py``):

=================================== ============= =============
terrain                             lidar, cm     stereo, cm
=================================== ============= =============
step 32 cm                          0.63 [0.75]   1.43 [1.74]
step 32 cm, yaw 10 deg, edge 5 cm   0.59 [0.75]   1.23 [1.40]
drop 32 cm                          0.96 [1.11]   2.63 [4.04]
asymmetric step 20 cm               0.39 [0.49]   0.58 [0.83]
steps up to 25 cm                   0.33 [0.42]   0.35 [0.39]
rough 3 cm RMS                      0.71 [0.93]   0.84 [0.87]
ditch 40 cm wide, 20 cm deep        1.72 [2.02]   3.03 [4.00]
slope 15 deg, cross-slope 5 deg     0.70 [0.80]   0.72 [0.73]
rocks (terrain world 8)             0.63 [0.71]   0.57 [0.64]
ISO road class C (terrain world 34) 0.30 [0.54]   0.29 [0.32]
=================================== ============= =============

A ditch's floor is hidden from a sensor 0.53 m up until the ray over its near
edge drops the depth within the width: the sensor within ``0.53 w / d`` of the
edge (1.1 m for this ditch, 0.6 m for a 36 cm ditch 30 cm deep). Until then the
preview reads the far wall's lowest return as the floor (the highest floor the
rays allow, :func:`suspension.task.preview_fill._fill_holes`), which errs shallow by
the unseen depth: the ditch misses the 1 cm target because of what no ray has
reached, not the map (the old level fill gave 4.0 cm here).

The faces dominate: a face placed 1 cm off moves its 0.1 m cell by a tenth of
its height (3.2 cm on the 32 cm step). A drop's edge is hidden from above and
bounded only by the fan's spacing there (15-20 cm along the ground at 2 m for
the lidar), so the drop is the lidar's worst terrain, just within the 1 cm
target (its worst seed is not); the stereo's range noise (2.7 cm at 2 m) blurs
risers and edges alike and misses it on the steps and the drop. On flat ground
far from any face the lidar's preview is within 0.3-0.4 cm RMS.

Cost (CPU time on the shared 2-core machine, load average 3-4, so about twice
an idle machine's): about 1.5 ms per scan (its two casts and the returns' levelling
0.6 ms, the map's update 0.4 ms, refilling the map around the rover 0.55 ms) and
0.1 ms per control period (registration and query), which takes a lidar closed-loop
step from about 0.73 to 1.1 ms. Under ``ideal`` the preview costs nothing until
read (one small object per period, +0.6 us).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from suspension.sim.rover import RoverSim
from suspension.sim.scene import WHEEL_RADIUS, WHEELS
from suspension.task.faces import LEVEL_WINDOW as LEVEL_WINDOW
from suspension.task.faces import MAX_FACES_PER_SCAN as MAX_FACES_PER_SCAN
from suspension.task.faces import MAX_RISER_WIDTH as MAX_RISER_WIDTH
from suspension.task.faces import MIN_LEVEL_POINTS as MIN_LEVEL_POINTS
from suspension.task.faces import FaceDetection, find_faces
from suspension.task.observation import NO_OBSTACLE_DISTANCE
from suspension.task.preview_map import PreviewMapper
from suspension.task.sensors import PRESETS as PRESETS
from suspension.task.sensors import SPECS as SPECS
from suspension.task.sensors import PerceptionSpec, spec

Array = NDArray[np.float64]
Contacts = tuple[NDArray[np.intp], Array, Array]
"""Wheel-terrain contacts: (wheel index, levelled normal's x, its z), one entry per contact."""

SENSOR_SITE = "terrain_sensor"
"""Name of the chassis site the scan is cast from."""
ODOMETRY_DRIFT = 0.15
"""Growth of a mapped face's position uncertainty per sqrt(metre) driven, m (the fusion's process noise).

A slip allowance: large enough that a new scan outweighs a map that odometry has carried through a stall."""
GATE = 0.3
"""A detection within this distance (plus 3 sigma) of a mapped face updates it, m."""
MISS_RANGE = 3.0
"""A mapped face nearer than this (and beyond the scan's nearest return) should be seen by a scan, m."""
MAX_MISSES = 3
"""Consecutive scans covering a mapped face without finding it after which it is forgotten."""
CONTACT_MAX_ELEVATION_DEG = 45.0
"""A wheel contact whose normal is within this of horizontal, pushing the wheel back, is on a face, deg."""
CONTACT_SIGMA = 0.005
"""Standard deviation given to a face position measured by a wheel's contact, m (its fusion weight)."""
TOUCH_GATE = 0.5
"""A face contact within this distance of a mapped face relocalises it, m (more than a stall's over-read)."""
RETIRE_SLACK = 1.0
"""A face a wheel has touched is retired without the rear wheel's contact once odometry puts it this far behind, m."""
_EPS_T = 1e-9


def level_rotation(pitch: float, roll: float) -> Array:
    """Chassis-to-level-frame rotation for pitch (nose-up) and roll (left-up), rad: R_y(-pitch) R_x(roll)."""
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    return np.array([[cp, -sp * sr, -sp * cr], [0.0, cr, -sr], [sp, cp * sr, cp * cr]])


@dataclass
class MappedFace:
    """A face in the odometry frame, fused over scans."""

    s: float
    """Position along the odometry's distance, m."""
    var: float
    """Variance of ``s``, m^2."""
    height: float
    """Height change across the face, m."""
    var_height: float
    """Variance of ``height``, m^2."""
    scans: int = 1
    """Scans fused into it."""
    missed: int = 0
    """Consecutive scans that covered it and did not find it."""
    touched: set[int] = field(default_factory=set)
    """Wheels (indices into ``WHEELS``) whose contact has relocalised it."""
    pressed: set[int] = field(default_factory=set)
    """Wheels in contact with it at the latest update."""


@dataclass
class _Pending:
    release_t: float
    s: float
    detections: list[FaceDetection] = field(default_factory=list)
    sigmas: list[float] = field(default_factory=list)
    near: float = math.inf  # the scan's nearest return, x ahead of the chassis centre


class TerrainPerception:
    """Estimates the distance to the next face and its height, once per control step.

    Usage, per episode::

        perception = TerrainPerception("lidar")
        perception.reset(seed=seed)               # after sim.reset()
        d, h = perception.update(sim, pitch_est, roll_est, 0.0)       # at the reset observation
        for each control step:
            sim.step(...)
            d, h = perception.update(sim, pitch_est, roll_est, dt)    # dt: the control period, s

    ``spec`` may be replaced between updates (e.g. with ``dropout=1.0`` to black the sensor out).
    """

    def __init__(self, preset: str | PerceptionSpec = "ideal") -> None:
        """Set up the perception of ``preset`` (a name in :data:`PRESETS` or a :class:`PerceptionSpec`)."""
        self.spec = preset if isinstance(preset, PerceptionSpec) else spec(preset)
        self._model_key: int | None = None
        self.preview_map = PreviewMapper()
        """The terrain preview's per-side elevation map (:mod:`suspension.task.preview_map`), unused when exact."""
        self.sense_preview = True
        """Whether scans feed the preview's map; ``False`` skips its rays and updates (the preview stays
        unknown, NaN) for a consumer that reads no preview: the face estimate and the physics are the same."""
        self.reset(seed=0)

    # ------------------------------------------------------------------ state
    def reset(self, *, seed: int | None = None) -> None:
        """Forget the map and draw the episode's errors (scale, offsets, mount) from ``seed``."""
        s = self.spec
        self._rng = np.random.default_rng(seed)
        rng = self._rng
        # Always the same draws in the same order, whatever the figures: a seed fixes the realisation.
        u = rng.standard_normal(4)
        self.range_scale = s.range_scale_sigma * float(u[0])
        self.range_offset = s.range_bias * (2.0 * float(rng.uniform()) - 1.0)
        self.mount_pitch = math.radians(s.mount_pitch_sigma_deg) * float(u[1])
        self.odometry_scale = s.odometry_scale_sigma * float(u[2])
        self.time = 0.0
        """Perception clock, s (the sum of the update periods since reset)."""
        self.odometry = 0.0
        """Distance driven by wheel odometry since reset, m."""
        self.faces: list[MappedFace] = []
        """The mapped faces not yet retired, in odometry-frame order."""
        self.scans = 0
        """Scans taken since reset."""
        self._returned_at = 0.0
        self.last_detections: list[FaceDetection] = []
        """The faces found by the latest scan (level frame at that scan)."""
        self.last_points: Array = np.zeros((0, 2))
        """The latest scan's returns (x, z) in the level frame of the chassis centre, m."""
        self._next_scan = 0.0
        self._pending: list[_Pending] = []
        self._wheel_angles: Array | None = None
        self._wheel_x: Array | None = None
        self.relocalisations = 0
        """Updates at which a wheel's contact relocalised a mapped face."""
        # The preview draws from its own stream: the face scan's numbers above stay those of a run without it.
        self.preview_map.reset(seed=seed)

    def _bind(self, sim: RoverSim) -> None:
        m = sim.model
        if self._model_key == id(m):
            return
        try:
            self._site = m.site(SENSOR_SITE).id
        except KeyError:
            raise ValueError(f"the rover model has no {SENSOR_SITE!r} site to cast the scan from") from None
        self._chassis = m.body("chassis").id
        self._site_body = m.site_pos[self._site].copy()
        self._wheel_qpos = np.array([m.jnt_qposadr[m.joint(w).id] for w in WHEELS], dtype=np.intp)
        self._wheel_body = np.array([m.body(w).id for w in WHEELS])
        # Geom id -> wheel index (-1 for every other geom), and for a contact's (geom1, geom2), flattened: +1 when
        # geom1 is the terrain's and geom2 a wheel (MuJoCo's normal, geom1 to geom2, then pushes the wheel), -1
        # the other way round, 0 for a contact not between a wheel and the terrain.
        self._wheel_of_geom = np.full(m.ngeom, -1, dtype=np.intp)
        self._wheel_of_geom[[m.geom(w).id for w in WHEELS]] = np.arange(len(WHEELS))
        wheel, terrain = self._wheel_of_geom >= 0, m.geom_bodyid == 0
        pair = np.zeros((m.ngeom, m.ngeom))
        pair[np.ix_(terrain, wheel)] = 1.0
        pair[np.ix_(wheel, terrain)] = -1.0
        self._pair_sign = pair.ravel()
        self._pair_stride = np.array([m.ngeom, 1], dtype=np.intp)
        self._group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
        self._model_key = id(m)

    # ------------------------------------------------------------------ update
    @property
    def scan_age(self) -> float:
        """Time since the last scan with returns reached the preview's map, s: a blacked-out sensor ages it.

        Without a preview (``sense_preview`` off), since the last such scan was taken; until one, since reset.
        """
        return self.time - (self.preview_map.returned_at if self.sense_preview else self._returned_at)

    def update(self, sim: RoverSim, pitch: float, roll: float, dt: float) -> tuple[float, float]:
        """Advance by ``dt`` and return (distance to the next face, its height), m.

        Args:
            sim: The rover simulation (its state is read, never changed).
            pitch: Estimated chassis pitch, rad (nose-up).
            roll: Estimated chassis roll, rad (left-up).
            dt: Time since the previous update, s (0 for the first one after reset).

        Returns:
            The horizontal distance from the chassis centre to the next face (``50.0`` when none is known)
            and the face's height change (``0.0`` when none).
        """
        if self.spec.exact:
            # The same float operations as ClosedLoop.observation: the paper protocol's numbers must not move.
            x = sim.chassis_x()
            face = sim.next_face()
            distance = face.x - x if face is not None else NO_OBSTACLE_DISTANCE
            height = face.height if face is not None else 0.0
            return distance, height
        self._bind(sim)
        self.time += dt
        d = sim.data
        xmat = d.xmat[self._chassis].reshape(3, 3)
        level = level_rotation(pitch, roll)
        # Wheel centres relative to the chassis centre in the chassis frame (forward kinematics from the
        # encoders), levelled by the estimated attitude.
        wheels = ((d.xpos[self._wheel_body] - d.xpos[self._chassis]) @ xmat) @ level.T
        sensing = self.spec.contact_relocalise or self.spec.contact_odometry
        contacts = self.wheel_contacts(sim, xmat, level) if sensing else None
        self._odometry(sim, wheels, contacts)
        if self.time >= self._next_scan - _EPS_T:
            self._scan(sim, pitch, roll)
            if self.sense_preview:
                self._scan_preview(sim, d, level, wheels, contacts)
            self._next_scan = max(self._next_scan + 1.0 / self.spec.rate_hz, self.time + _EPS_T)
        while self._pending and self._pending[0].release_t <= self.time + _EPS_T:
            self._fuse(self._pending.pop(0))
        if contacts is not None and self.spec.contact_relocalise:
            self._relocalise(self.face_contacts(contacts, wheels))
        self._retire(wheels)
        if self.sense_preview:
            self.preview_map.update(self.odometry, self.time, wheels, contacts)
        if not self.faces:
            return NO_OBSTACLE_DISTANCE, 0.0
        face0 = self.faces[0]
        return face0.s - self.odometry, face0.height

    def _scan_preview(
        self, sim: RoverSim, d: mujoco.MjData, level: Array, wheels: Array, contacts: Contacts | None
    ) -> None:
        """Feed one scan to the preview's map (its own rays and noise stream)."""
        self.preview_map.scan(
            sim.model,
            d,
            spec=self.spec,
            errors=(self.range_scale, self.range_offset, self.mount_pitch),
            site=self._site,
            site_body=self._site_body,
            chassis=self._chassis,
            level=level,
            s=self.odometry,
            time=self.time,
            wheels=wheels,
            contacts=contacts,
        )

    def _odometry(self, sim: RoverSim, wheels: Array, contacts: Contacts | None) -> None:
        angles = sim.data.qpos[self._wheel_qpos].copy()
        noise = float(self._rng.standard_normal())
        if self._wheel_angles is not None and self._wheel_x is not None:
            roll = (angles - self._wheel_angles) * WHEEL_RADIUS
            if self.spec.contact_odometry and contacts is not None:
                step = self._contact_step(roll, wheels[:, 0] - self._wheel_x, contacts)
            else:
                step = float(np.mean(roll))
            ds = step * (1.0 + self.odometry_scale) * (1.0 + self.spec.odometry_noise * noise)
            self.odometry += ds
            grow = ODOMETRY_DRIFT**2 * abs(ds)
            for f in self.faces:
                f.var += grow
        self._wheel_angles = angles
        self._wheel_x = wheels[:, 0].copy()

    @staticmethod
    def _contact_step(roll: Array, dx: Array, contacts: Contacts) -> float:
        """The chassis's advance from the wheels on the ground: see the module docstring's odometry."""
        wheel, _, nz = contacts
        # Per wheel, the smallest share of its rolling that is horizontal (the contact's normal's vertical
        # component: 1 on level ground, 0 against a riser); wheels without a contact are in the air.
        share = np.full(len(roll), np.inf)
        np.minimum.at(share, wheel, np.clip(nz, 0.0, 1.0))
        on = np.isfinite(share)
        if not on.any():
            return float(np.mean(roll - dx))
        advance = roll[on] * share[on] - dx[on]
        # Slip only ever over-reads the way the wheels turn: the wheel advancing least has slipped least.
        return float(advance.min() if float(np.mean(roll)) >= 0.0 else advance.max())

    def _scan(self, sim: RoverSim, pitch: float, roll: float) -> None:
        s = self.spec
        m, d = sim.model, sim.data
        n = s.rays
        elev = s.elevations()
        # Cast along the true directions (mount error included) from the site's true pose.
        cast = elev + self.mount_pitch
        body_dirs = np.stack([np.cos(cast), np.zeros(n), np.sin(cast)], axis=1)
        xmat = d.xmat[self._chassis].reshape(3, 3)
        vec = (body_dirs @ xmat.T).ravel()
        geomid = np.empty(n, dtype=np.int32)
        dist = np.empty(n)
        mujoco.mj_multiRay(
            m, d, d.site_xpos[self._site], vec, self._group, 1, self._chassis, geomid, dist, None, n, s.range_max
        )
        rng = self._rng
        draws = rng.standard_normal(n)
        drops = rng.uniform(size=n)
        ok = (geomid >= 0) & (dist >= s.range_min) & (dist <= s.range_max) & (drops >= s.dropout)
        # A return from the rover itself (not the world body's terrain) is no return.
        ok &= m.geom_bodyid[np.maximum(geomid, 0)] == 0
        r_true = dist[ok]
        sig = np.asarray(s.sigma(r_true), dtype=float)
        r = r_true * (1.0 + self.range_scale) + self.range_offset + sig * draws[ok]
        # Placed along the nominal directions, rotated by the estimated attitude.
        nominal = np.stack([np.cos(elev[ok]), np.zeros(len(r)), np.sin(elev[ok])], axis=1)
        pts = (self._site_body + r[:, None] * nominal) @ level_rotation(pitch, roll).T
        px, pz = pts[:, 0], pts[:, 2]
        self.last_points = np.stack([px, pz], axis=1)
        if len(px):
            self._returned_at = self.time
        margin = 3.0 * sig + 0.02
        dets = find_faces(px, pz, s.min_face_height, margin) if len(px) >= 4 else []
        self.last_detections = dets
        self.scans += 1
        sigmas = []
        for det in dets:
            # The measurement's spread: the ranging noise at the face, not below 5 mm (the fan's spacing).
            r_face = math.hypot(det.x - float(self._site_body[0]), 0.3)
            sigmas.append(max(float(s.sigma(r_face)), 0.005))
        near = float(px.min()) if len(px) else math.inf
        self._pending.append(_Pending(self.time + s.latency_s, self.odometry, dets, sigmas, near))

    def _fuse(self, p: _Pending) -> None:
        matched: set[int] = set()
        for det, sig in zip(p.detections, p.sigmas, strict=True):
            s_new = p.s + det.x
            var_m = sig * sig
            best = None
            for f in self.faces:
                if abs(f.s - s_new) < GATE + 3.0 * math.sqrt(f.var + var_m) and (
                    best is None or abs(f.s - s_new) < abs(best.s - s_new)
                ):
                    best = f
            if best is None:
                self.faces.append(MappedFace(s=s_new, var=var_m, height=det.height, var_height=var_m))
                matched.add(id(self.faces[-1]))
                continue
            matched.add(id(best))
            best.missed = 0
            w = best.var / (best.var + var_m)
            best.s += w * (s_new - best.s)
            best.var *= 1.0 - w
            wh = best.var_height / (best.var_height + var_m)
            best.height += wh * (det.height - best.height)
            best.var_height *= 1.0 - wh
            best.scans += 1
        # A mapped face well inside a scan's view that the scan did not find is a ghost (a far detection
        # placed off by the fan's sparse spacing, then re-found elsewhere): after MAX_MISSES in a row, forget it.
        for f in self.faces:
            if id(f) not in matched and p.near + GATE < f.s - p.s < MISS_RANGE:
                f.missed += 1
        self.faces = sorted((f for f in self.faces if f.missed < MAX_MISSES), key=lambda f: f.s)

    def wheel_contacts(self, sim: RoverSim, xmat: Array, level: Array) -> Contacts:
        """(wheel index, normal's x, normal's z) of every contact between a wheel and the terrain.

        The normal points from the terrain into the wheel, in the chassis frame (the contact sensing is the
        rover's own), levelled by the estimated attitude.
        """
        d = sim.data
        n = d.ncon
        if not n:
            return np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0)
        geom = d.contact.geom[:n]
        sign = self._pair_sign[geom @ self._pair_stride]
        on = np.flatnonzero(sign)
        to_level = level @ xmat.T  # world -> chassis (the true pose: kinematics) -> level (estimated attitude)
        normal = (d.contact.frame[on, :3] @ to_level[[0, 2]].T) * sign[on, None]
        return self._wheel_of_geom[geom[on]].max(axis=1), normal[:, 0], normal[:, 1]

    @staticmethod
    def face_contacts(contacts: Contacts, wheels: Array) -> list[tuple[int, float]]:
        """(wheel index, contact point's x ahead of the chassis centre) of every wheel contact on a face.

        A contact is on a face when its normal is within :data:`CONTACT_MAX_ELEVATION_DEG` of horizontal
        and pushes the wheel back. The point is the wheel centre minus a wheel radius along the normal.
        """
        wheel, nx, _ = contacts
        on_face = np.flatnonzero(nx < -math.cos(math.radians(CONTACT_MAX_ELEVATION_DEG)))
        if not len(on_face):
            return []
        idx = wheel[on_face]
        x = wheels[idx, 0] - WHEEL_RADIUS * nx[on_face]
        return list(zip(idx.tolist(), x.tolist(), strict=True))

    def _relocalise(self, touches: list[tuple[int, float]]) -> None:
        for f in self.faces:
            f.pressed = set()
        if not touches or not self.faces:
            return
        found: dict[int, list[float]] = {}
        for wheel, x in touches:
            s_touch = self.odometry + x
            best = min(self.faces, key=lambda f: abs(f.s - s_touch))
            if abs(best.s - s_touch) < TOUCH_GATE:
                found.setdefault(id(best), []).append(s_touch)
                best.touched.add(wheel)
                best.pressed.add(wheel)
        for f in self.faces:
            if id(f) in found:
                # The wheel's contact measures the face now, where the scan's fix has been carried by odometry
                # (through the stall's spin): it replaces the mapped position.
                f.s = float(np.mean(found[id(f)]))
                f.var = CONTACT_SIGMA**2
                f.missed = 0
        if found:
            self.relocalisations += 1
            self.faces.sort(key=lambda f: f.s)

    def _retire(self, wheels: Array) -> None:
        if not self.faces:
            return
        rear_wheel = int(np.argmin(wheels[:, 0]))
        rear = float(wheels[rear_wheel, 0])
        keep = []
        for f in self.faces:
            d = f.s - self.odometry
            if d > rear - WHEEL_RADIUS:
                keep.append(f)
            elif f.touched and (f.pressed or rear_wheel not in f.touched) and d > rear - WHEEL_RADIUS - RETIRE_SLACK:
                # A face the wheels have met stays until the rearmost wheel has met it and left it: odometry
                # alone, over-reading through a stall, would retire it early.
                keep.append(f)
        self.faces = keep
