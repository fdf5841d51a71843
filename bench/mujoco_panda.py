#!/usr/bin/env python3
"""Times a 10 s Panda run in MuJoCo on this machine, to set beside `qlmpvic bench`'s
"panda closed loop, fixed impedance" (physics + admittance + IK at 1 kHz).

Usage (MuJoCo from PyPI; nothing of it is committed):

    python3 -m venv /tmp/mj && /tmp/mj/bin/pip install mujoco numpy
    /tmp/mj/bin/python bench/mujoco_panda.py [--seconds 10] [--urdf assets/panda/panda.urdf]

The arm is this project's own URDF (the same kinematics, masses and inertias as the
rapier plant), loaded by MuJoCo's URDF importer. Joint position servos (MuJoCo actuators, kp 600/250/100, damping 1.5x critical as
joint damping) with MuJoCo's gravity compensation. Three loops, each at 1 kHz:

  physics      mj_step alone from Python, the servos holding the start pose.
  closed loop  what qlmpvic's Panda loop does each millisecond: a 1-DoF admittance
               along z (M = 10 kg, K = 500 N/m, damping ratio 0.7) driven by a scripted
               push, one damped-least-squares IK step on the commanded joints (link 7's
               Jacobian, the hand fused into it by the importer), the servos, mj_step.
               The control law runs in Python with NumPy, so this is MuJoCo plus
               Python's per-step cost, not MuJoCo's.
  rollout      the physics loop in MuJoCo's C rollout (no Python per step): the figure
               to set beside qlmpvic's.

Prints the real-time factor of each and the CPU model.
"""

import argparse
import pathlib
import platform
import time


def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    root = pathlib.Path(__file__).resolve().parent.parent
    ap.add_argument("--urdf", default=str(root / "assets/panda/panda.urdf"))
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    try:
        import mujoco
        import numpy as np
    except ImportError as e:
        raise SystemExit(f"mujoco_panda.py: {e.name} is not installed (pip install mujoco numpy)")
    # Joint position servos as MuJoCo actuators, gravity compensated by MuJoCo itself
    # (body gravcomp), the servo's damping as joint damping (integrated implicitly).
    spec = mujoco.MjSpec.from_file(a.urdf)
    for body in spec.bodies:
        body.gravcomp = 1.0
    kp = [600.0] * 4 + [250.0] * 3 + [100.0] * 2
    for joint, k in zip(spec.joints, kp):
        servo = spec.add_actuator()
        servo.trntype = mujoco.mjtTrn.mjTRN_JOINT
        servo.target = joint.name
        servo.set_to_position(kp=k)
    model = spec.compile()
    model.opt.timestep = 0.001
    n = model.nv
    model.dof_damping[:n] = 2.0 * np.sqrt(np.array(kp[:n])) * 1.5
    data = mujoco.MjData(model)
    # The lift scene's start: elbow bent, hand forward and down.
    ready = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785, 0.02, 0.02][:n])
    # The importer fuses bodies joined by fixed joints: the hand is part of link 7.
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "panda_link7")
    steps = int(round(a.seconds / model.opt.timestep))

    def reset():
        mujoco.mj_resetData(model, data)
        data.qpos[:n] = ready
        data.ctrl[:n] = ready
        mujoco.mj_forward(model, data)

    # physics alone, stepped from Python
    reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    physics = a.seconds / (time.perf_counter() - t0)

    # the closed loop: admittance along z, DLS IK on the commanded joints, servos, step
    reset()
    jac_p, jac_r = np.zeros((3, n)), np.zeros((3, n))
    m_a, k_a = 10.0, 500.0
    d_a = 2.0 * 0.7 * np.sqrt(k_a * m_a)
    x = xdot = 0.0
    z0 = data.xpos[hand][2]
    q_cmd = ready.copy()
    ik = mujoco.MjData(model)  # the commanded joints' kinematics, as qlmpvic's IK solves on q_cmd
    lam2 = 0.01**2
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * model.opt.timestep
        f = 20.0 * np.sin(2.0 * np.pi * 0.25 * t)  # a push up and down, 4 s a cycle
        acc = (f - d_a * xdot - k_a * x) / m_a
        xdot += acc * model.opt.timestep
        x += xdot * model.opt.timestep
        ik.qpos[:n] = q_cmd
        mujoco.mj_kinematics(model, ik)
        mujoco.mj_comPos(model, ik)
        mujoco.mj_jacBody(model, ik, jac_p, jac_r, hand)
        j = np.vstack([jac_p, jac_r])
        err = np.zeros(6)
        err[2] = z0 + x - ik.xpos[hand][2]
        q_cmd = q_cmd + j.T @ np.linalg.solve(j @ j.T + lam2 * np.eye(6), err)
        data.ctrl[:n] = q_cmd
        mujoco.mj_step(model, data)
    closed = a.seconds / (time.perf_counter() - t0)
    tracking = abs(data.xpos[hand][2] - z0 - x)
    travel = data.xpos[hand][2] - z0

    # physics in MuJoCo's own C loop, the servos holding the start
    rollout = None
    try:
        from mujoco import rollout as mj_rollout

        reset()
        kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.zeros(mujoco.mj_stateSize(model, kind))
        mujoco.mj_getState(model, data, state, kind)
        t0 = time.perf_counter()
        mj_rollout.rollout(model, data, state[None, :], np.tile(ready, (steps, 1))[None], nstep=steps)
        rollout = a.seconds / (time.perf_counter() - t0)
    except Exception as e:  # an older MuJoCo without rollout, or a changed signature
        print(f"  rollout: skipped ({e})")

    print(f"MuJoCo {mujoco.__version__}, {cpu_model()}, {a.seconds:g} s of the qlmpvic Panda at 1 kHz")
    print(f"  physics, servos holding the start, mj_step from Python: {physics:6.1f}x real time")
    print(f"  closed loop (admittance + DLS IK in Python + servos):   {closed:6.1f}x real time")
    if rollout is not None:
        print(f"  physics, servos holding the start, mujoco.rollout (C):  {rollout:6.1f}x real time")
    print(f"  closed loop check: the hand {travel * 1e3:+.1f} mm from its start along z, tracking the admittance within {tracking * 1e3:.2f} mm")


if __name__ == "__main__":
    main()
