"""Stability margins of the control-link servo loop, from the model's link inertia (python-control).

Loop. Each control-link hinge is held by MuJoCo's position actuator (``kp``,
damping ``kd``) plus an integral torque (``ki``) added at the control rate
(:class:`~suspension.sim.physics.PhysicsSettings`). About a pose, the link is
an inertia ``J`` (the joint-space inertia at the hinge, ``M[dof, dof]`` from
``mj_fullM`` at the home keyframe: the link and everything the tree hangs on it;
the closing ``connect`` equality is not in ``M``), so the open loop is

    L(s) = (kd s^2 + kp s + ki) / s  *  1 / (J s^2).

Its gain margin is infinite in continuous time (the phase never crosses -180
deg from below); the sampled loop is what can go unstable: the same loop
discretised at the physics step (zero-order hold on the plant, the PID's
integral accumulated and its derivative a backward difference), and with one
step of delay, gives finite margins. All three are printed.

    python -m suspension.sim.servo_margins
"""

from __future__ import annotations

import math
import sys

import mujoco
import numpy as np

from suspension.sim.physics import PhysicsSettings
from suspension.sim.scene import asset_path

JOINTS = ("link_front_left", "link_rear_left")


def link_inertia(joint: str) -> float:
    """Joint-space inertia ``M[dof, dof]`` (kg m^2) at the hinge ``joint`` of the shipped rover, home pose."""
    model = mujoco.MjModel.from_xml_path(str(asset_path("rover.xml")))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    dof = int(model.jnt_dofadr[model.joint(joint).id])
    return float(M[dof, dof] + model.dof_armature[dof])


def margins(inertia: float, physics: PhysicsSettings | None = None) -> dict[str, tuple[float, float, float, float]]:
    """(gain margin, phase margin deg, gain-crossover rad/s, phase-crossover rad/s): continuous and sampled loops."""
    import control

    ps = physics or PhysicsSettings()
    s = control.tf("s")
    pid = (ps.servo_kd * s**2 + ps.servo_kp * s + ps.servo_ki) / s
    plant = 1 / (inertia * s**2)
    out = {"continuous": control.margin(pid * plant)}
    dt = ps.timestep
    plant_d = control.c2d(plant, dt, "zoh")
    z = control.tf([1.0, 0.0], [1.0], dt)
    # The PID sampled: integral by forward accumulation, derivative by backward difference.
    pid_d = ps.servo_kp + ps.servo_ki * dt * z / (z - 1) + ps.servo_kd * (z - 1) / (dt * z)
    out[f"sampled at {dt * 1e3:g} ms"] = control.margin(pid_d * plant_d)
    out[f"sampled at {dt * 1e3:g} ms, one step delay"] = control.margin(pid_d * plant_d / z)
    return {k: (float(v[0]), float(v[1]), float(v[2]), float(v[3])) for k, v in out.items()}


def main() -> int:
    """Print the margins for each control link (left side; the right mirrors it)."""
    ps = PhysicsSettings()
    print(f"servo: kp {ps.servo_kp:g} N m/rad, ki {ps.servo_ki:g} N m/(rad s), kd {ps.servo_kd:g} N m s/rad\n")
    print(
        "| link | inertia kg m^2 | loop | gain margin | phase margin deg | gain crossover rad/s "
        "| phase crossover rad/s |"
    )
    print("|---|---|---|---|---|---|---|")
    for joint in JOINTS:
        J = link_inertia(joint)
        for name, (gm, pm, wpc, wgc) in margins(J, ps).items():
            gm_s = "inf" if not math.isfinite(gm) else f"{gm:.2f} ({20 * math.log10(gm):.1f} dB)"
            print(f"| {joint} | {J:.4f} | {name} | {gm_s} | {pm:.1f} | {wgc:.1f} | {wpc:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
