"""The Gymnasium environment: Gymnasium's own checker, determinism, and the car of a recorded run."""

import csv
import os
import pathlib
import subprocess

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import emsus.gym

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIO = str(ROOT / "scenarios" / "c-grade-road.toml")
SHORT = {"duration_s": 0.5}

# The actuator's quantities after the step from t_k are those of row k (the plant's row k + 1).
HELD = ("current_", "command_", "force_", "voltage_", "power_", "copper_", "mechanical_")


def test_gymnasium_s_own_checker_passes():
    env = emsus.gym.SuspensionEnv(SCENARIO, set=SHORT)
    check_env(env, skip_render_check=True)
    made = gymnasium.make("emsus/FullCar-v0", scenario=SCENARIO, set=SHORT)
    obs, _ = made.reset(seed=1)
    assert obs.shape == (16,)


def test_the_same_seed_and_actions_give_the_same_observations_to_the_bit():
    def episode(env=None):
        env = env or emsus.gym.SuspensionEnv(SCENARIO, control_period_steps=5, set=SHORT)
        obs, _ = env.reset(seed=7)
        out, rng = [obs], np.random.default_rng(0)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1.8, 1.8, 4))
            out.append(obs)
            done = terminated or truncated
        return np.array(out)

    a, b = episode(), episode()
    assert a.shape == (101, 16)
    assert a.tobytes() == b.tobytes()
    # A second episode on a seed met before starts from the road the environment kept.
    env = emsus.gym.SuspensionEnv(SCENARIO, control_period_steps=5, set=SHORT)
    episode(env)
    assert episode(env).tobytes() == a.tobytes()


def test_bad_calls_raise_clear_exceptions():
    env = emsus.gym.SuspensionEnv(SCENARIO, set=SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))
    env.reset(seed=1)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="at least 0"):
        env.reset(seed=-1)
    with pytest.raises(emsus.ScenarioError):
        emsus.gym.SuspensionEnv(SCENARIO, set={"road.class": "Z"})


def test_the_commands_of_a_fuzzy_pid_run_give_its_timeseries_to_the_bit(tmp_path):
    binary = os.environ.get("EMSUS_BIN") or str(pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "release" / "emsus")
    out = tmp_path / "run"
    subprocess.run(
        [binary, "run", SCENARIO, "--in-process", "--controller", "fuzzy-pid", "--csv", "--no-record",
         "--set", "duration_s=2.0", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], np.array([[float(x) for x in r] for r in rows[1:]])
    env = emsus.gym.SuspensionEnv(SCENARIO, set={"duration_s": 2.0})
    env.reset(seed=1)
    commands = rows[:, [header.index(f"command_{c}") for c in ("fl", "fr", "rl", "rr")]]
    names = header[1:]
    mismatches = 0
    for k in range(len(rows) - 1):
        env.step(commands[k])
        got = env.values()
        for j, name in enumerate(names):
            want = rows[k if name.startswith(HELD) else k + 1, j + 1]
            mismatches += got[j].tobytes() != np.float64(want).tobytes()
    assert mismatches == 0


def test_the_vector_env_steps_as_gymnasium_s_own_vector_of_single_envs():
    # Gymnasium's SyncVectorEnv of the single environment is the reference for the batching and
    # the next-step autoreset; the cars' episodes of 0.05 s end and restart within the test.
    short = {"duration_s": 0.05}
    ours = emsus.gym.make_vec(3, threads=2, scenario=SCENARIO, control_period_steps=10, set=short)
    theirs = gymnasium.vector.SyncVectorEnv(
        [lambda: emsus.gym.SuspensionEnv(SCENARIO, control_period_steps=10, set=short)] * 3
    )
    a, _ = ours.reset(seed=[4, 5, 6])
    b, _ = theirs.reset(seed=[4, 5, 6])
    assert a.tobytes() == b.tobytes()
    rng = np.random.default_rng(1)
    ended = 0
    for step in range(5):
        actions = rng.uniform(-1.8, 1.8, (3, 4))
        oa, ra, ta, ua, _ = ours.step(actions)
        ob, rb, tb, ub, _ = theirs.step(actions)
        assert np.array_equal(ua, ub) and np.array_equal(ta, tb), step
        assert np.array_equal(ra, rb), step
        if step < 5 and not ua.any():
            assert oa.tobytes() == ob.tobytes(), step
        ended += int(ua.sum())
    assert ended == 3
    with pytest.raises(ValueError, match="shape"):
        ours.step(np.zeros((2, 4)))
