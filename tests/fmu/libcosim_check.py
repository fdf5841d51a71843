#!/usr/bin/env python3
"""Runs qlmpvic.fmu (FMI 2.0) in libcosim, the Open Simulation Platform's engine.

  libcosim_check.py FMU    a human pushing up for 6 s, then down, at 10 ms steps: the
                           setpoint follows the push and stays in bounds, and the FMI
                           Library that libcosim loads FMUs with reports no problem in
                           the model description (its log, at debug level, is read back)

Exit status 0 when the check holds, 1 with a message otherwise.
"""
import os
import sys


def fail(msg):
    sys.stdout.flush()
    print("FAIL: " + msg)
    sys.exit(1)


class Failed(Exception):
    pass


def run(path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    step = 0.01
    ex = CosimExecution.from_step_size(step_size=int(step * 1e9))
    q = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="qlmpvic"))
    vr = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference for v in ex.slave_variables(q)}
    manip, obs = CosimManipulator.create_override(), CosimObserver.create_last_value()
    ex.add_manipulator(manipulator=manip)
    ex.add_observer(observer=obs)
    setpoints = []
    for k in range(1200):
        t = k * step
        f, s = (12.0, t / 6.0) if t < 6.0 else (-12.0, (12.0 - t) / 6.0)
        x = 0.4 + 0.2 * (3 * s**2 - 2 * s**3)
        manip.slave_real_values(q, [vr["x"], vr["xdot"], vr["f_h"]], [x, 0.0, f])
        ex.step()
        sp, dr = obs.last_real_values(q, [vr["setpoint"], vr["damping_ratio"]])
        if not (0.3 - 1e-12 <= sp <= 0.7 + 1e-12 and 0.1 - 1e-12 <= dr <= 5.0 + 1e-12):
            raise Failed(f"t = {t:.2f} s: setpoint {sp} or damping ratio {dr} out of bounds")
        setpoints.append(sp)
    up, down = setpoints[580] - setpoints[50], setpoints[1180] - setpoints[620]
    if not (up > 0.05 and down < -0.05):
        raise Failed(f"setpoint did not follow the push: up {up:+.3f} m, down {down:+.3f} m")
    return f"{path}: 1200 steps of 10 ms in libcosim, setpoint {up:+.3f} m while pushed up, {down:+.3f} m while pushed down"


def main(path):
    # libcosim logs (through the FMI Library) to the process's stdout from C++: read it
    # back from a file.
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from loop_check import with_captured_stdout

    def attempt():
        try:
            return run(path)
        except Failed as e:
            return e

    result, text = with_captured_stdout(attempt)
    if isinstance(result, Failed):
        fail(str(result))
    problems = [l for l in text.splitlines() if "[error]" in l or "[warning]" in l]
    if problems:
        fail("libcosim logged: " + " | ".join(p.split("] ", 3)[-1] for p in problems[:4]))
    if "Parsing finished successfully" not in text:
        fail("libcosim's log was not captured: " + text[-300:])
    print(result)
    print(f"{path}: libcosim's log ({len(text.splitlines())} lines) has no warning or error")


if __name__ == "__main__":
    main(sys.argv[1])
