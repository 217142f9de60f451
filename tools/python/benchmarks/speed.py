"""The Python package's speed targets, measured side by side in one sitting (the machine is noisy:
each figure is the best of several rounds, the rounds of the things compared interleaved).

    python tools/python/benchmarks/speed.py [--emsus BINARY] [--rounds N]

Prints: env.step of one environment (steps/s), the vector env of 64 cars on one and two threads at
control periods of 1 and 10 steps (car-steps/s: one car advanced one step of the scenario), and
emsus.run of the 120 s class C road against `emsus run --in-process --no-record` (seconds).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import emsus
import emsus.gym

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "c-grade-road.toml"


def env_step(calls=20000):
    env = emsus.gym.SuspensionEnv(scenario=SCENARIO, set={"duration_s": 30})
    env.reset(seed=1)
    a = np.zeros(4)
    t = time.perf_counter()
    for _ in range(calls):
        env.step(a)
    return calls / (time.perf_counter() - t)


def vector(threads, period, cars=64, steps=4000):
    env = emsus.gym.make_vec(cars, threads=threads, scenario=SCENARIO, control_period_steps=period, set={"duration_s": 30})
    env.reset(seed=1)
    a = np.zeros((cars, 4))
    calls = steps // period
    t = time.perf_counter()
    for _ in range(calls):
        env.step(a)
    return cars * calls * period / (time.perf_counter() - t)


def run_python():
    t = time.perf_counter()
    emsus.run(SCENARIO, set={"duration_s": 120})
    return time.perf_counter() - t


def run_cli(binary):
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run(
            [binary, "run", str(SCENARIO), "--set", "duration_s=120", "--in-process", "--no-record", "--out", out],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        return time.perf_counter() - t


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--emsus", default=os.environ.get("EMSUS_BIN", "emsus"), help="the emsus binary")
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args()
    best = {}

    def keep(key, value, higher=True):
        old = best.get(key)
        best[key] = value if old is None else (max(old, value) if higher else min(old, value))

    for _ in range(args.rounds):
        keep("env.step", env_step())
        for period in (1, 10):
            for threads in (1, 2):
                keep(("vec", period, threads), vector(threads, period))
        keep("emsus.run", run_python(), higher=False)
        keep("cli", run_cli(args.emsus), higher=False)
    print(f"env.step, one environment: {best['env.step']:,.0f} steps/s")
    for period in (1, 10):
        one, two = best[("vec", period, 1)], best[("vec", period, 2)]
        print(f"vector env, 64 cars, control period {period}: {one / 1e6:.2f} M car-steps/s on one thread, "
              f"{two / 1e6:.2f} M on two ({two / one:.2f} times)")
    r, c = best["emsus.run"], best["cli"]
    print(f"120 s class C road: emsus.run {r * 1e3:.0f} ms, emsus run --in-process --no-record {c * 1e3:.0f} ms "
          f"({(r / c - 1) * 100:+.0f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
