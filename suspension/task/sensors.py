"""The terrain sensors' figures: one :class:`PerceptionSpec` per preset, and where each figure comes from.

A preset names a sensor and its odometry (``ideal``, ``lidar``, ``stereo``);
:class:`~suspension.task.perception.TerrainPerception` casts the scan, corrupts
its ranges and runs the odometry with them (its module docstring has the scan's
noise model, the odometry and the map these fields parametrise).

Where the preset figures come from (the collected figures are in the project's
shared reference ``sensors.md``):

``ideal``
    ``sim.next_face()`` exactly, with the same float operations as
    ``ClosedLoop.observation`` (the paper's protocol; its numbers do not move).

``lidar`` (a 3D spinning lidar, Ouster OS0/OS1 class, one vertical fan of it)
    Ranging: Ouster's REV7 sensor configuration quotes +/-2.5 cm accuracy;
    Hokuyo's UTM-30LX quotes sigma < 10 mm with +/-30 mm accuracy, and the
    URG-04LX +/-3 % at 1-4 m (Kneip et al., ICRA 2009). We take the
    statistical part as ``sigma = 1.0 cm + 0.3 % r`` and the systematic part as a
    per-episode offset ``U(-2, 2) cm`` (within Ouster's +/-2.5 cm). Blind
    zone 0.3 m (OS1; the OS0's is 0.5 m). Angular layout: 56 beams at 1.44 deg
    (an OS0-64: 64 beams over 90 deg, mounted pitched down 35 deg so its 56
    beams below the horizon span -1 to -80 deg: steep enough to keep the
    riser and the ground at its foot in view until the front wheels meet it,
    with the chassis pitched up by the climb). 10 Hz (Ouster and Velodyne run 10-20 Hz;
    the Livox Mid-360 10 Hz), latency 0.1 s (one rotation plus processing; the
    SICK TiM's documented delay is about 67 ms). Dropout 1 % (suggested in
    sensors.md; more at grazing incidence is not modelled). The fan of a
    spinning unit fires all its beams at once, so the sweep's 7 cm motion
    smear at 0.7 m/s does not apply within the fan.

``stereo`` (a RealSense D435-class depth camera, one image column)
    Depth error ``dz = z^2 dd / (f b)``: with the D435's 50 mm baseline, its
    focal length of about 450 px at 848 x 480 (assumed) and a disparity error
    of 0.15 px (between librealsense issue 3904's 0.08 px and the 0.32 px
    measured on flight cameras, NASA Tech Brief NPO-42487), ``sigma = 0.0067 r^2``
    (27 mm at 2 m, 60 mm at 3 m; Intel's datasheet gives < 2 % at 2 m). We apply
    it to the range rather than the depth along the optical axis (within
    ``1 / cos`` of 29 deg, the column's half field of view). Depth scale error
    ``N(0, 1 %)`` per episode. Minimum range 0.2 m (D435 0.17-0.28 m), maximum
    6 m. 48 rows over the column's 58 deg vertical field of view, pitched
    down so it spans -1 to -59 deg. 15 Hz, latency 0.08 s (RealSense depth 60-70
    ms, end to end 85-133 ms: librealsense 1242, 4955; ZED about 80 ms:
    zed-sdk 425). Dropout 5 % (stereo loses texture-poor patches; more on
    textureless faces is not modelled).

Both non-ideal presets: wheel contact sensing on (``contact_relocalise`` and
``contact_odometry``), wheel odometry scale error 1 % and noise 2 % (wheel
plus IMU odometry reaches about 3 % over 650 m, Kilic et al. 2021; flat-ground
slip of a few % is left to the physics, which produces it), sensor mount
pitch error ``N(0, 0.1 deg)`` per episode (the residual after calibration; an
uncalibrated mount adds 0.5-2 deg: marked (mem) in sensors.md, so a plausible
figure, not an authoritative one), smallest reported face 8 cm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suspension.settings import SettingsError, check_choice, check_range
from suspension.types import Array


@dataclass(frozen=True)
class PerceptionSpec:
    """One terrain sensor and odometry's figures (sources in the module docstring)."""

    name: str
    """Preset name."""
    exact: bool = False
    """Return the simulator's exact next face (the paper's perfect map); every other field is then unused."""
    rays: int = 48
    """Rays in the scan fan."""
    elevation_top_deg: float = -1.0
    """Elevation of the shallowest ray relative to the chassis's x axis, deg (negative: below)."""
    elevation_bottom_deg: float = -67.0
    """Elevation of the steepest ray, deg."""
    rate_hz: float = 10.0
    """Scan rate, Hz."""
    latency_s: float = 0.1
    """Delay from a scan to its result being applied, s."""
    range_min: float = 0.3
    """Blind zone: no return nearer than this, m."""
    range_max: float = 20.0
    """No return farther than this, m."""
    range_sigma: float = 0.0
    """Constant part of the range noise's standard deviation, m."""
    range_sigma_per_m: float = 0.0
    """Part of the range noise's standard deviation proportional to range (a fraction)."""
    range_sigma_per_m2: float = 0.0
    """Part of the range noise's standard deviation proportional to range squared, 1/m (stereo)."""
    range_bias: float = 0.0
    """Half-width of the per-episode uniform range offset, m."""
    range_scale_sigma: float = 0.0
    """Standard deviation of the per-episode range scale error (a fraction)."""
    dropout: float = 0.0
    """Probability that a ray returns nothing."""
    mount_pitch_sigma_deg: float = 0.0
    """Standard deviation of the per-episode sensor mount pitch error, deg."""
    odometry_scale_sigma: float = 0.0
    """Standard deviation of the per-episode wheel-odometry scale error (a fraction)."""
    odometry_noise: float = 0.0
    """White noise on each step's odometry increment, as a fraction of it."""
    min_face_height: float = 0.08
    """Smallest height change reported as a face, m."""
    contact_relocalise: bool = False
    """Relocalise a mapped face when a wheel meets it (wheel contact sensing; see :mod:`suspension.task.perception`)."""
    contact_odometry: bool = False
    """Odometry from the wheels on the ground, by the contact angle and the suspension's kinematics (the same)."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise SettingsError(f"name={self.name!r} is not valid: a non-empty string")
        if not isinstance(self.exact, bool):
            raise SettingsError(f"exact={self.exact!r} is not valid: true or false")
        if isinstance(self.rays, bool) or not isinstance(self.rays, int):
            raise SettingsError(f"rays={self.rays!r} is not valid: an integer from 8 to 256")
        check_range("rays", self.rays, 8, 256)
        check_range("elevation_top_deg", self.elevation_top_deg, -60.0, 10.0, unit="deg")
        check_range("elevation_bottom_deg", self.elevation_bottom_deg, -89.0, self.elevation_top_deg - 5.0, unit="deg")
        check_range("rate_hz", self.rate_hz, 1.0, 100.0, unit="Hz")
        check_range("latency_s", self.latency_s, 0.0, 1.0, unit="s")
        check_range("range_min", self.range_min, 0.0, 2.0, unit="m")
        check_range("range_max", self.range_max, self.range_min + 0.5, 200.0, unit="m")
        check_range("range_sigma", self.range_sigma, 0.0, 0.5, unit="m")
        check_range("range_sigma_per_m", self.range_sigma_per_m, 0.0, 0.2)
        check_range("range_sigma_per_m2", self.range_sigma_per_m2, 0.0, 0.1, unit="1/m")
        check_range("range_bias", self.range_bias, 0.0, 0.2, unit="m")
        check_range("range_scale_sigma", self.range_scale_sigma, 0.0, 0.1)
        check_range("dropout", self.dropout, 0.0, 1.0)
        check_range("mount_pitch_sigma_deg", self.mount_pitch_sigma_deg, 0.0, 5.0, unit="deg")
        check_range("odometry_scale_sigma", self.odometry_scale_sigma, 0.0, 0.2)
        check_range("odometry_noise", self.odometry_noise, 0.0, 1.0)
        check_range("min_face_height", self.min_face_height, 0.01, 0.3, unit="m")
        for name in ("contact_relocalise", "contact_odometry"):
            if not isinstance(getattr(self, name), bool):
                raise SettingsError(f"{name}={getattr(self, name)!r} is not valid: true or false")

    def sigma(self, r: Array | float) -> Array | float:
        """Range noise standard deviation at range ``r``, m."""
        return self.range_sigma + self.range_sigma_per_m * r + self.range_sigma_per_m2 * r * r

    def elevations(self) -> Array:
        """The rays' nominal elevations, rad, steepest first (near to far along flat ground)."""
        return np.radians(np.linspace(self.elevation_bottom_deg, self.elevation_top_deg, self.rays))


_COMMON = {
    "odometry_scale_sigma": 0.01,
    "odometry_noise": 0.02,
    "mount_pitch_sigma_deg": 0.1,
    "contact_relocalise": True,
    "contact_odometry": True,
}

SPECS: dict[str, PerceptionSpec] = {
    "ideal": PerceptionSpec("ideal", exact=True),
    "lidar": PerceptionSpec(
        "lidar",
        rays=56,
        elevation_top_deg=-1.0,
        elevation_bottom_deg=-80.0,
        rate_hz=10.0,
        latency_s=0.1,
        range_min=0.3,
        range_max=20.0,
        range_sigma=0.010,
        range_sigma_per_m=0.003,
        range_bias=0.02,
        dropout=0.01,
        **_COMMON,  # type: ignore[arg-type]
    ),
    "stereo": PerceptionSpec(
        "stereo",
        rays=48,
        elevation_top_deg=-1.0,
        elevation_bottom_deg=-59.0,
        rate_hz=15.0,
        latency_s=0.08,
        range_min=0.2,
        range_max=6.0,
        range_sigma_per_m2=0.0067,
        range_scale_sigma=0.01,
        dropout=0.05,
        **_COMMON,  # type: ignore[arg-type]
    ),
}
"""Every preset's figures (sources in the module docstring)."""

PRESETS = tuple(SPECS)
"""Preset names."""


def spec(preset: str) -> PerceptionSpec:
    """The figures of ``preset`` (one of :data:`PRESETS`)."""
    check_choice("perception preset", preset, PRESETS)
    return SPECS[preset]
