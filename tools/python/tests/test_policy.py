"""Your own controller everywhere: Python controllers and a car policy in `emsus.run` give the
bus run's bits; the policy that drives the environment drives the bus and `replay`; training
learns."""

import csv
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import emsus
import emsus.gym

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "c-grade-road.toml"
LEARN = ROOT / "scenarios" / "examples" / "learn"
sys.path.insert(0, str(LEARN))
from linear_policy import Linear  # noqa: E402

GAINS = [-0.3, -1.3, 2.0, -0.4, -0.2, -0.7, 2.4, -0.2]


def emsus_binary():
    return os.environ.get("EMSUS_BIN") or str(pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "release" / "emsus")


def bus_run(scenario, out, *args):
    done = subprocess.run(
        [emsus_binary(), "run", str(scenario), "--csv", "--no-record", "--out", str(out), *args],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def policy_scenario(tmp_path, fault=True):
    text = f"""name = "policy"
duration_s = 2.0
speed_kmh = 20.0
seed = 7

[road]
kind = "iso8608"
class = "C"

[controller]
kind = "python"
script = "{LEARN / 'linear_policy.py'}"
class = "Linear"
params = {{ gains = {GAINS} }}
"""
    if fault:
        text += '\n[[fault]]\nat_s = 1.0\ntarget = "actuator:FL"\nkind = "open-circuit"\n'
    path = tmp_path / "policy.toml"
    path.write_text(text)
    return path


def test_python_controllers_in_process_give_the_bus_run_s_bits(tmp_path):
    scenario = ROOT / "scenarios" / "examples" / "python" / "pid.toml"
    run = emsus.run(scenario, set={"duration_s": 1.0})
    header, values = bus_run(scenario, tmp_path / "bus", "--set", "duration_s=1.0")
    assert run.columns == header
    assert run.values.tobytes() == values.tobytes()
    # A class of one's own, made once a corner, as the script's over the bus.
    sys.path.insert(0, str(scenario.parent))
    from skyhook import Skyhook

    mine = emsus.run(SCENARIO, controller=Skyhook, set={"duration_s": 1.0})
    builtin = emsus.run(SCENARIO, controller="skyhook", set={"duration_s": 1.0})
    assert mine.values.tobytes() == builtin.values.tobytes()


def test_a_car_policy_drives_the_environment_emsus_run_the_bus_and_replay_alike(tmp_path):
    policy = Linear(GAINS)
    scenario = policy_scenario(tmp_path)
    # The environment, held for the policy's control period: its actions are the run's commands.
    env = emsus.gym.SuspensionEnv(scenario, control_period_steps=policy.control_period_steps)
    obs, _ = env.reset(seed=7)
    actions, done = [], False
    while not done:
        a = policy.act(obs)
        actions.append(a)
        obs, _, _, done, info = env.step(a)
    assert info["faults"] == ["actuator:FL open-circuit"]
    run = emsus.run(scenario, controller=policy)
    commands = np.stack([run.timeseries[f"command_{c}"] for c in ("fl", "fr", "rl", "rr")], axis=1)
    held = np.repeat(np.array(actions), policy.control_period_steps, axis=0)
    assert commands[:-1].tobytes() == held.tobytes()
    # The scenario's own policy (its script, its params) in process and over the bus, with the
    # front-left actuator failing at 1 s: the same bits, and that corner passive from there.
    own = emsus.run(scenario)
    assert own.values.tobytes() == run.values.tobytes()
    header, values = bus_run(scenario, tmp_path / "bus")
    assert values.tobytes() == run.values.tobytes()
    current = values[:, header.index("current_fl")]
    after = values[:, 0] >= 1.0 + 1e-9
    assert np.all(current[after] == 0.0) and np.abs(current[~after]).max() > 0.1
    assert np.abs(values[after, header.index("current_fr")]).max() > 0.1
    replay = subprocess.run(
        [emsus_binary(), "replay", str(tmp_path / "bus"), "--out", str(tmp_path / "replay")],
        capture_output=True, text=True, timeout=300,
    )
    assert replay.returncode == 0, replay.stderr
    assert "identical: the controller gives the recorded commands" in replay.stdout


def test_training_learns_a_policy_that_cuts_heave_on_held_out_roads(tmp_path):
    out = tmp_path / "policy.json"
    done = subprocess.run(
        [sys.executable, str(LEARN / "train.py"), "--iterations", "20", "--test-seeds", "101-104", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    learned = json.loads(out.read_text())
    # From zero gains (the passive car): a tenth off the heave, the tyre load no worse.
    assert learned["heave_change_percent"][0] < -10.0, learned
    assert learned["tyre_load_change_percent"][0] < 0.0, learned
    assert any(g != 0.0 for g in learned["gains"])


def test_a_controller_s_exception_is_raised_and_an_invalid_current_is_none():
    class Raises:
        def step(self, m, dt_s):
            raise KeyError("boom")

    class Talks:
        def step(self, m, dt_s):
            return "two amps"

    with pytest.raises(KeyError, match="boom"):
        emsus.run(SCENARIO, controller=Raises, set={"duration_s": 0.1})
    run = emsus.run(SCENARIO, controller=Talks, set={"duration_s": 0.1})
    # As on the bus: no finite current within the limit is NaN, and the actuator gives none.
    assert np.isnan(run.timeseries["command_fl"]).all()
    assert (run.timeseries["current_fl"] == 0.0).all()


def test_a_sweep_of_one_s_own_controller_class_gives_the_numbers_of_the_same_rust_controller(tmp_path):
    sys.path.insert(0, str(ROOT / "scenarios" / "examples" / "python"))
    from skyhook import Skyhook

    axes = {"seed": "1..=3", "duration_s": [1.0]}
    mine = emsus.sweep({"scenario": str(SCENARIO), "axes": axes}, controller=Skyhook, out=tmp_path / "py", workers=2)
    theirs = emsus.sweep(
        {"scenario": str(SCENARIO), "axes": dict(axes, **{"controller.kind": ["skyhook"]})}, out=tmp_path / "rust", workers=2
    )
    for name in ("heave_acc_rms", "tyre_load_rms_fl", "energy_drawn_j"):
        assert mine.runs[name].tobytes() == theirs.runs[name].tobytes(), name
    with pytest.raises(ValueError, match="one or the other"):
        emsus.sweep({"scenario": str(SCENARIO), "axes": {"controller.kind": ["pid"]}}, controller=Skyhook)
