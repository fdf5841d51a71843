#!/usr/bin/env python3
"""Runs both use-cases for several seeds as the main job does (Q-LMPVIC pre-trained for
120 s on the task, then the task; the fixed impedance on the same seeds) and prints the
task measures per seed: the gear seated, the bead's path error and coverage, the
operator's RMS force.

Usage (a release build first: cargo build --release -p qlmpvic):

    python3 bench/use_case_seeds.py [--seeds 10] [--first 0] [--jobs 2] [--set NAME=VALUE]... [--out out/use-case-seeds]

`--set` goes to every run (both controllers), as `qlmpvic run --set` takes it: an
ablation, e.g. `--set setpoint_rate_limit=0.1` undoes the deposition scene's own limit.

Each run is `qlmpvic run --plant panda --scene S --seed N ...` into OUT/S-CONTROLLER-N;
runs already there (with a run.json) are kept, so an interrupted sweep resumes.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = {"gear-assembly": 20.0, "deposition": 32.0}  # the scenes' [defaults] seconds


def run(binary, out, sets, scene, controller, seed):
    d = os.path.join(out, f"{scene}-{controller}-{seed}")
    if not os.path.exists(os.path.join(d, "run.json")):
        args = [binary, "run", "--plant", "panda", "--scene", scene, "--seed", str(seed), "--seconds", str(SCENES[scene]), "--out", d]
        args += [a for kv in sets for a in ("--set", kv)]
        args += ["--controller", controller] + (["--pretrain-seconds", "120"] if controller == "qlmpvic" else [])
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(os.path.join(d, "run.json")) as f:
        return json.load(f)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--first", type=int, default=0, help="the first seed")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default="out/use-case-seeds")
    p.add_argument("--binary", default=os.path.join(ROOT, "target/release/qlmpvic"))
    a = p.parse_args()
    if not os.path.exists(a.binary):
        sys.exit(f"--binary {a.binary}: not found (cargo build --release -p qlmpvic)")
    seeds = range(a.first, a.first + a.seeds)
    jobs = [(s, c, n) for s in SCENES for c in ("qlmpvic", "fixed") for n in seeds]
    with ThreadPoolExecutor(a.jobs) as pool:
        results = dict(zip(jobs, pool.map(lambda j: run(a.binary, a.out, a.set, *j), jobs)))
    for scene in SCENES:
        for c in ("qlmpvic", "fixed"):
            rs = [results[(scene, c, n)] for n in seeds]
            force = [r["rms_force_n"] for r in rs]
            if scene == "gear-assembly":
                task = "seated " + " ".join("yes" if r["insertion_success"] == 1.0 else "NO" for r in rs)
            else:
                task = "path RMS mm " + " ".join(f"{r['path_error_rms_m'] * 1e3:.2f}" for r in rs)
                task += " | coverage % " + " ".join(f"{r['coverage_fraction'] * 100:.1f}" for r in rs)
            print(f"{scene:13s} {c:7s} force {statistics.mean(force):5.2f} N (" + " ".join(f"{x:.2f}" for x in force) + f") | {task}")


if __name__ == "__main__":
    main()
