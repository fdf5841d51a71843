#!/usr/bin/env python3
"""Closes the lab loop with qlmpvic's FMUs in masters we did not write.

  loop_check.py fmpy CONTROLLER_FMU PLANT_FMU --controller qlmpvic|fixed [options]
      FMPy, the two FMUs connected by hand (Gauss-Seidel: the plant's outputs at t
      into the controller, the controller's outputs at t into the plant, then both
      step [t, t + h)).
  loop_check.py libcosim SSP --controller qlmpvic|fixed [options]
      libcosim (the Open Simulation Platform's engine) loads the SSP archive as it is;
      for --controller qlmpvic the controller FMU's learning parameter is bound to
      --learning in a copy of the SSD.

With --controller fixed the master itself is the fixed impedance (x_d = x + G f_h / K
inside the walls, damping ratio 0.7, setpoint change per control period at most
--rate-limit): the plant FMU alone against `qlmpvic run --controller fixed`.

Options: --seed N (plant and controller), --seconds S, --step H (communication step,
default 1/60 s), --weights FILE (controller FMU weights), --learning true|false.
Prints one JSON line: rms_f_h (the human's true force, sampled at every communication
step), max_wall_violation, steps, the engine.
"""
import argparse
import json
import math
import os
import re
import shutil
import sys
import tempfile
import zipfile

WALLS = (0.3, 0.7)
PERIOD = 1.0 / 6.0


class Fixed:
    """The fixed impedance of qlmpvic-control (baselines::FixedImpedance)."""

    def __init__(self, gain=0.1, stiffness=500.0, damping_ratio=0.7, rate_limit=0.1):
        self.gain, self.k, self.zeta, self.rate = gain, stiffness, damping_ratio, rate_limit
        self.setpoint = None
        self.next_t = 0.0

    def act(self, t, x, f_h):
        """The command at time t: acts at t_k = k T, holds between."""
        if t + 1e-9 >= self.next_t:
            target = min(max(x + self.gain * f_h / self.k, WALLS[0]), WALLS[1])
            prev = x if self.setpoint is None else self.setpoint
            self.setpoint = min(max(target, prev - self.rate), prev + self.rate)
            self.setpoint = min(max(self.setpoint, WALLS[0]), WALLS[1])
            self.next_t += PERIOD
        return self.setpoint, self.zeta


def summary(f, violation, steps, engine):
    rms = math.sqrt(sum(v * v for v in f) / len(f))
    return json.dumps({"engine": engine, "rms_f_h": rms, "max_wall_violation": max(violation), "steps": steps})


def fmpy_loop(a):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    def load(path, name):
        md = read_model_description(path)
        d = extract(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        return fmu, {v.name: v.valueReference for v in md.modelVariables}, d

    plant, pv, pd = load(a.plant, "plant")
    plant.setInteger([pv["seed"]], [a.seed])
    plant.setupExperiment(startTime=0.0)
    plant.enterInitializationMode()
    plant.exitInitializationMode()
    controller = None
    if a.controller == "qlmpvic":
        controller, cv, cd = load(a.fmu, "controller")
        controller.setReal([cv["setpoint_min"], cv["setpoint_max"]], list(WALLS))
        controller.setInteger([cv["seed"]], [a.seed])
        controller.setBoolean([cv["learning"]], [a.learning == "true"])
        if a.weights:
            controller.setString([cv["weights_file"]], [os.path.abspath(a.weights)])
        controller.setupExperiment(startTime=0.0)
        controller.enterInitializationMode()
        controller.exitInitializationMode()
    fixed = Fixed(rate_limit=a.rate_limit)
    n = int(round(a.seconds / a.step))
    f, violation = [], []
    for k in range(n):
        t = k * a.step
        x, xdot, f_h = plant.getReal([pv["x"], pv["xdot"], pv["f_h"]])
        if controller is None:
            u = fixed.act(t, x, f_h)
        else:
            controller.setReal([cv["x"], cv["xdot"], cv["f_h"]], [x, xdot, f_h])
            controller.doStep(currentCommunicationPoint=t, communicationStepSize=a.step)
            u = controller.getReal([cv["setpoint"], cv["damping_ratio"]])
        plant.setReal([pv["setpoint"], pv["damping_ratio"]], list(u))
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=a.step)
        ft, wv = plant.getReal([pv["f_h_true"], pv["wall_violation"]])
        f.append(ft)
        violation.append(wv)
    for fmu in [plant, controller]:
        if fmu is not None:
            fmu.terminate()
            fmu.freeInstance()
    shutil.rmtree(pd, ignore_errors=True)
    if controller is not None:
        shutil.rmtree(cd, ignore_errors=True)
    return summary(f, violation, n, "fmpy")


def libcosim_loop(a):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    tmp = tempfile.mkdtemp(prefix="qlmpvic-ssp-")
    try:
        with zipfile.ZipFile(a.ssp) as z:
            z.extractall(tmp)
        ssd_path = os.path.join(tmp, "SystemStructure.ssd")
        ssd = open(ssd_path).read()
        ssd = ssd.replace('<ssv:Parameter name="learning"><ssv:Boolean value="true"/>', f'<ssv:Parameter name="learning"><ssv:Boolean value="{a.learning}"/>')
        ssd = re.sub(r'(<ssv:Parameter name="seed"><ssv:Integer value=")\d+', lambda m: m.group(1) + str(a.seed), ssd)
        if a.weights:
            w = os.path.abspath(a.weights)
            ssd = ssd.replace('<ssv:Parameter name="learning">', f'<ssv:Parameter name="weights_file"><ssv:String value="{w}"/></ssv:Parameter><ssv:Parameter name="learning">')
        open(ssd_path, "w").write(ssd)
        step_ns = int(round(a.step * 1e9))
        ex = CosimExecution.from_ssp_file(ssp_path=tmp, step_size=step_ns)
        idx = {}
        for info in ex.slave_infos():
            name = info.name.decode() if isinstance(info.name, bytes) else info.name
            idx[name] = info.index
        vr = {}
        for name, i in idx.items():
            vr[name] = {(v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference for v in ex.slave_variables(i)}
        obs = CosimObserver.create_last_value()
        ex.add_observer(observer=obs)
        manip = None
        p = idx["plant"]
        if a.controller == "fixed":
            manip = CosimManipulator.create_override()
            ex.add_manipulator(manipulator=manip)
        fixed = Fixed(rate_limit=a.rate_limit)
        n = int(round(a.seconds / a.step))
        f, violation = [], []
        for k in range(n):
            if manip is not None:
                t = k * step_ns * 1e-9
                if k == 0:
                    x, f_h = 0.32, 0.0
                else:
                    x, f_h = obs.last_real_values(p, [vr["plant"]["x"], vr["plant"]["f_h"]])
                sp, zeta = fixed.act(t, x, f_h)
                manip.slave_real_values(p, [vr["plant"]["setpoint"], vr["plant"]["damping_ratio"]], [sp, zeta])
            ex.step()
            ft, wv = obs.last_real_values(p, [vr["plant"]["f_h_true"], vr["plant"]["wall_violation"]])
            f.append(ft)
            violation.append(wv)
        return summary(f, violation, n, "libcosim")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def with_captured_stdout(f):
    """Runs f with the process's stdout (where libcosim's C++ logs go) in a file:
    f's result and the text."""
    with tempfile.TemporaryFile(mode="w+b") as log:
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(log.fileno(), 1)
        try:
            from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
            log_output_level(CosimLogLevel.DEBUG)
            result = f()
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
        log.seek(0)
        return result, log.read().decode(errors="replace")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("engine", choices=["fmpy", "libcosim"])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--controller", choices=["qlmpvic", "fixed"], required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--step", type=float, default=1.0 / 60.0)
    ap.add_argument("--weights")
    ap.add_argument("--learning", choices=["true", "false"], default="false")
    ap.add_argument("--rate-limit", type=float, default=0.1)
    a = ap.parse_args()
    if a.engine == "fmpy":
        if len(a.files) != 2:
            sys.exit("fmpy needs CONTROLLER_FMU PLANT_FMU")
        a.fmu, a.plant = a.files
        print(fmpy_loop(a))
    else:
        if len(a.files) != 1:
            sys.exit("libcosim needs SSP")
        a.ssp = a.files[0]
        result, log = with_captured_stdout(lambda: libcosim_loop(a))
        problems = [l for l in log.splitlines() if "[error]" in l or "[warning]" in l]
        if problems:
            sys.exit("FAIL: libcosim logged: " + " | ".join(p.split("] ", 3)[-1] for p in problems[:4]))
        print(result)
        print(f"libcosim's log ({len(log.splitlines())} lines) has no warning or error")


if __name__ == "__main__":
    main()
