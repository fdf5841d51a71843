#!/usr/bin/env python3
"""Checks the qlmpvic FMUs with FMPy, a third-party FMI master.

  fmpy_check.py validate FMU...           fmpy's validation finds no problem
  fmpy_check.py simulate FMU              simulate_fmu with a human pushing up, then down:
                                          the setpoint follows the push and stays in bounds
  fmpy_check.py drive FMU STEP SEED OUT   drives the FMU step by step through FMPy's API with
                                          scripted inputs; writes t,x,xdot,f_h,setpoint,damping_ratio
  fmpy_check.py state FMU                 get state, step, set state, step again (and through
                                          serialize/deserialize, and into another instance):
                                          identical outputs
  fmpy_check.py float-mode FMU            the host's denormal arithmetic is the same before and
                                          after instantiate, doStep (training events in) and terminate

Exit status 0 when the check holds, 1 with a message otherwise.
"""
import csv
import math
import sys

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def push_inputs(stop=12.0, dt=0.01):
    """A human pushing up for 6 s, then down: the compliant position follows the push."""
    t = np.arange(0.0, stop + dt / 2, dt)
    half = stop / 2
    f = np.where(t < half, 20.0, -20.0)
    # position: 0.4 -> 0.6 in the first half, back to 0.4 in the second (smooth)
    s = np.where(t < half, t / half, (stop - t) / half)
    x = 0.4 + 0.2 * (3 * s**2 - 2 * s**3)
    xdot = np.gradient(x, dt)
    rows = np.zeros(len(t), dtype=[("time", np.float64), ("x", np.float64), ("xdot", np.float64), ("f_h", np.float64)])
    rows["time"], rows["x"], rows["xdot"], rows["f_h"] = t, x, xdot, f
    return rows


def validate(paths):
    for p in paths:
        problems = validate_fmu(p)
        if problems:
            fail(f"{p}: " + "; ".join(problems))
        print(f"{p}: no problems")


def simulate(path):
    inputs = push_inputs()
    res = simulate_fmu(path, stop_time=12.0, input=inputs, output=["setpoint", "damping_ratio", "train_events"])
    t, sp, dr = res["time"], res["setpoint"], res["damping_ratio"]
    if not (np.all(sp >= 0.3 - 1e-12) and np.all(sp <= 0.7 + 1e-12)):
        fail(f"setpoint left [0.3, 0.7]: {sp.min()}..{sp.max()}")
    if not (np.all(dr >= 0.1 - 1e-12) and np.all(dr <= 5.0 + 1e-12)):
        fail(f"damping ratio left [0.1, 5]: {dr.min()}..{dr.max()}")
    at = lambda s: sp[np.searchsorted(t, s)]
    up, down = at(5.8) - at(0.5), at(11.8) - at(6.2)
    if not (up > 0.05 and down < -0.05):
        fail(f"setpoint did not follow the push: up {up:+.3f} m, down {down:+.3f} m")
    print(f"{path}: {len(t)} output rows, setpoint {up:+.3f} m while pushed up, {down:+.3f} m while pushed down, "
          f"{int(res['train_events'][-1])} train events")


class Driver:
    """The FMU through FMPy's low-level classes, FMI 2 or 3 alike."""

    def __init__(self, path, seed, name="drive"):
        md = read_model_description(path)
        self.v3 = md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        unzip = extract(path)
        kw = dict(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        if self.v3:
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(**kw)
            self.fmu.instantiate()
            self.fmu.setInt32([self.vr["seed"]], [seed])
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            from fmpy.fmi2 import FMU2Slave
            self.fmu = FMU2Slave(**kw)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.setInteger([self.vr["seed"]], [seed])
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, names, values):
        vrs = [self.vr[n] for n in names]
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(vrs, values)

    def get(self, names):
        vrs = [self.vr[n] for n in names]
        return list((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)(vrs))

    def get_int(self, name):
        return int((self.fmu.getInt32 if self.v3 else self.fmu.getInteger)([self.vr[name]])[0])

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def get_state(self):
        return self.fmu.getFMUState() if self.v3 else self.fmu.getFMUstate()

    def set_state(self, s):
        (self.fmu.setFMUState if self.v3 else self.fmu.setFMUstate)(s)

    def serialize(self, s):
        return self.fmu.serializeFMUState(s) if self.v3 else self.fmu.serializeFMUstate(s)

    def deserialize(self, b):
        return self.fmu.deserializeFMUState(b) if self.v3 else self.fmu.deSerializeFMUstate(b)

    def free_state(self, s):
        (self.fmu.freeFMUState if self.v3 else self.fmu.freeFMUstate)(s)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def drive(path, h, seed, out, stop=12.0):
    d = Driver(path, seed)
    inputs = push_inputs(stop, dt=h)
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "xdot", "f_h", "setpoint", "damping_ratio"])
        for k, r in enumerate(inputs[:-1]):
            t = k * h
            z = [float(r["x"]), float(r["xdot"]), float(r["f_h"])]
            d.set(["x", "xdot", "f_h"], z)
            d.step(t, h)
            sp, dr = d.get(["setpoint", "damping_ratio"])
            w.writerow([repr(float(v)) for v in [t, *z, sp, dr]])
    d.close()
    print(f"{path}: drove {len(inputs) - 1} steps of {h} s -> {out}")


def state(path):
    d = Driver(path, seed=4, name="state")
    inputs = push_inputs(12.0, dt=0.1)
    h = 0.1

    def run(k0, k1):
        outs = []
        for k in range(k0, k1):
            r = inputs[k]
            d.set(["x", "xdot", "f_h"], [r["x"], r["xdot"], r["f_h"]])
            d.step(k * h, h)
            outs.append(d.get(["setpoint", "damping_ratio", "predicted_f_h"]))
        return outs

    run(0, 40)  # several training events in
    s = d.get_state()
    blob = d.serialize(s)
    first = run(40, 80)
    d.set_state(s)
    again = run(40, 80)
    if first != again:
        fail("set-state then step gave other outputs than the first pass")
    s2 = d.deserialize(blob)
    d.set_state(s2)
    third = run(40, 80)
    if first != third:
        fail("deserialized state then step gave other outputs")
    d.free_state(s)
    d.free_state(s2)
    # Into another instance: a fresh one takes the serialized state and the next 100
    # steps (with training events) equal the first instance's.
    other = Driver(path, seed=99, name="other")
    s3 = other.deserialize(blob)
    other.set_state(s3)
    other.free_state(s3)
    d.set_state(d.deserialize(blob))

    def steps(drv, k0, k1):
        outs = []
        for k in range(k0, k1):
            r = inputs[k % len(inputs)]
            drv.set(["x", "xdot", "f_h"], [r["x"], r["xdot"], r["f_h"]])
            drv.step(k * h, h)
            outs.append(drv.get(["setpoint", "damping_ratio", "predicted_f_h"]) + [drv.get_int("train_events")])
        return outs

    mine, theirs = steps(d, 40, 140), steps(other, 40, 140)
    if mine != theirs:
        k = next(i for i, (a, b) in enumerate(zip(mine, theirs)) if a != b)
        fail(f"another instance restored from the state differs at step {40 + k}: {mine[k]} vs {theirs[k]}")
    if mine[-1][3] - mine[0][3] < 5:
        fail("too few training events in the 100 steps")
    other.close()
    d.close()
    moved = max(abs(a[0] - first[0][0]) for a in first)
    print(f"{path}: state of {len(blob)} bytes replays 40 steps exactly (setpoint moved {moved:.3f} m); "
          f"another instance restored from it gives the same 100 steps ({mine[-1][3] - mine[0][3]} training events)")


def float_mode(path):
    """A denormal product computed by this (the host's) thread, as bits."""
    def bits():
        tiny = float(np.float64(5e-324)) * float(np.float64(1.0))
        return tiny.hex()

    before = bits()
    if before == "0x0.0p+0":
        fail("the host flushes denormals before the FMU was loaded")
    d = Driver(path, seed=2, name="mode")
    seen = {"instantiate": bits()}
    inputs = push_inputs(12.0, dt=0.1)
    for k in range(100):
        r = inputs[k]
        d.set(["x", "xdot", "f_h"], [r["x"], r["xdot"], r["f_h"]])
        d.step(k * 0.1, 0.1)
    events = d.get_int("train_events")
    seen["doStep"] = bits()
    s = d.get_state()
    d.set_state(s)
    d.free_state(s)
    seen["state"] = bits()
    d.close()
    seen["terminate"] = bits()
    changed = {k: v for k, v in seen.items() if v != before}
    if changed:
        fail(f"the FMU changed the host's floating-point mode: 5e-324 * 1.0 was {before}, after " + ", ".join(f"{k} {v}" for k, v in changed.items()))
    if events < 1:
        fail("no training event ran in 100 steps")
    print(f"{path}: 5e-324 * 1.0 = {before} before and after instantiate, doStep ({events} train events), state, terminate")


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "validate":
        validate(args)
    elif cmd == "simulate":
        simulate(args[0])
    elif cmd == "drive":
        drive(args[0], float(args[1]), int(args[2]), args[3])
    elif cmd == "state":
        state(args[0])
    elif cmd == "float-mode":
        float_mode(args[0])
    else:
        fail(f"unknown command {cmd}")
