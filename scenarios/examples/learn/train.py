"""Learns a linear policy of the full car (`linear_policy.py`) with numpy only, on the roads of
seeds 1-20, and reports it on the held-out seeds 101-150 against the passive car.

    python scenarios/examples/learn/train.py [--iterations 150] [--out policy.json]

Training: augmented random search (Mania, Guy and Recht 2018, "Simple random search provides a
competitive approach to reinforcement learning", its basic form): each iteration tries 8 random
directions of the 8 gains, each both ways, on 4 of the training roads, in one vector of 64 cars
(`emsus.gym.make_vec`), and moves the gains along the directions by their reward differences. The
reward is the environment's with weights heave 1, tyre load 0.5, pitch, roll and deflection 0.

Report: each held-out seed run by `emsus.run` with the policy and with the passive car; the change
of body heave acceleration RMS, of tyre load RMS (the mean of the four corners' changes) and the
energy drawn, as a mean with the half-width of its 95 % interval (Student's t), as a sweep's
changes.csv has them.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

import emsus
import emsus.gym

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from linear_policy import Linear  # noqa: E402

SCENARIO = os.path.join(HERE, "..", "..", "c-grade-road.toml")
WEIGHTS = {"heave": 1.0, "pitch": 0.0, "roll": 0.0, "tyre": 0.5, "deflection": 0.0}


def rewards(env, policies, seeds, period):
    """The mean episode reward of each policy on `seeds`: one car per (policy, seed)."""
    matrices = np.stack([p.matrix for p in policies for _ in seeds])
    limit = policies[0].limit
    obs, _ = env.reset(seed=[s for _ in policies for s in seeds])
    total = np.zeros(len(matrices))
    done = np.zeros(len(matrices), dtype=bool)
    while not done.all():
        actions = np.clip(np.einsum("nij,nj->ni", matrices, obs), -limit, limit)
        obs, r, _, truncated, _ = env.step(actions)
        total += np.where(done, 0.0, r)
        done |= truncated
    return total.reshape(len(policies), len(seeds)).mean(axis=1)


def train(iterations, seeds, threads, rng_seed=0, directions=8, per_iteration=4, step=0.02, noise=0.05, log=print):
    rng = np.random.default_rng(rng_seed)
    period = Linear.control_period_steps
    env = emsus.gym.make_vec(
        2 * directions * per_iteration, threads=threads, scenario=SCENARIO,
        control_period_steps=period, reward_weights=WEIGHTS,
    )
    gains = np.zeros(8)
    for it in range(iterations):
        chosen = [int(s) for s in rng.choice(seeds, per_iteration, replace=False)]
        d = rng.standard_normal((directions, 8))
        tried = [Linear(gains + noise * x) for x in d] + [Linear(gains - noise * x) for x in d]
        r = rewards(env, tried, chosen, period)
        plus, minus = r[:directions], r[directions:]
        gains = gains + step / (directions * (r.std() + 1e-12)) * ((plus - minus) @ d)
        if it % 25 == 0 or it == iterations - 1:
            log(f"iteration {it}: mean reward {r.mean():.1f}, gains {np.round(gains, 3).tolist()}")
    return gains


def t95(dof):
    table = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
             2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
             2.052, 2.048, 2.045, 2.042]
    if dof <= 30:
        return table[dof - 1]
    if dof <= 60:
        return 2.042 - (dof - 30) * (2.042 - 2.000) / 30
    return 2.000 if dof <= 120 else 1.960


def interval(xs):
    xs = np.asarray(xs)
    return xs.mean(), t95(len(xs) - 1) * xs.std(ddof=1) / math.sqrt(len(xs))


def report(policy, seeds):
    """Per held-out seed, the policy's change against the passive car (%), and its energy (J)."""
    heave, tyre, energy = [], [], []
    for s in seeds:
        active = emsus.run(SCENARIO, controller=policy, seed=s).metrics
        passive = emsus.run(SCENARIO, controller="passive", seed=s).metrics
        heave.append(100 * (active["heave_acc_rms"] / passive["heave_acc_rms"] - 1))
        tyre.append(np.mean([100 * (a / p - 1) for a, p in zip(active["tyre_load_rms"], passive["tyre_load_rms"])]))
        energy.append(active["energy_drawn_j"])
    return {"heave": interval(heave), "tyre": interval(tyre), "energy_j": interval(energy)}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=150)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--train-seeds", default="1-20")
    p.add_argument("--test-seeds", default="101-150")
    p.add_argument("--out", default=os.path.join(HERE, "policy.json"))
    args = p.parse_args()

    def seeds(text):
        lo, hi = (int(x) for x in text.split("-"))
        return list(range(lo, hi + 1))

    start = time.perf_counter()
    gains = train(args.iterations, seeds(args.train_seeds), args.threads)
    trained = time.perf_counter() - start
    policy = Linear(gains)
    r = report(policy, seeds(args.test_seeds))
    total = time.perf_counter() - start
    doc = {
        "gains": gains.tolist(),
        "control_period_steps": Linear.control_period_steps,
        "trained_on": args.train_seeds,
        "iterations": args.iterations,
        "held_out": args.test_seeds,
        "heave_change_percent": list(r["heave"]),
        "tyre_load_change_percent": list(r["tyre"]),
        "energy_drawn_j": list(r["energy_j"]),
    }
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    print(f"trained in {trained:.0f} s ({args.iterations} iterations), reported in {total - trained:.0f} s")
    print(f"held-out seeds {args.test_seeds}, against the passive car:")
    print(f"  body heave acceleration {r['heave'][0]:+.1f} +- {r['heave'][1]:.1f} %")
    print(f"  tyre load               {r['tyre'][0]:+.1f} +- {r['tyre'][1]:.1f} %")
    print(f"  energy drawn            {r['energy_j'][0]:.0f} +- {r['energy_j'][1]:.0f} J")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
