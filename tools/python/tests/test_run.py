"""emsus.run against the command line: the same metrics and the same bits of every column."""

import csv
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import emsus

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "c-grade-road.toml"


def emsus_binary():
    return os.environ.get("EMSUS_BIN") or str(pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "release" / "emsus")


def cli_run(tmp_path, *args):
    out = tmp_path / "run"
    subprocess.run(
        [emsus_binary(), "run", str(SCENARIO), "--in-process", "--csv", "--no-record", "--out", str(out), *args],
        check=True,
        capture_output=True,
    )
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    return summary, rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def test_a_run_gives_the_command_line_s_metrics_and_time_series_to_the_bit(tmp_path):
    run = emsus.run(SCENARIO, controller="skyhook", seed=3, set={"duration_s": 2.0})
    summary, header, values = cli_run(tmp_path, "--controller", "skyhook", "--seed", "3", "--set", "duration_s=2.0")
    assert run.metrics == summary["metrics"]
    assert run.columns == header
    assert run.values.shape == (2001, len(header))
    assert run.values.tobytes() == values.tobytes()
    assert np.array_equal(run.timeseries["heave_acc"], values[:, header.index("heave_acc")])


def test_the_version_is_the_rust_crates_version():
    cargo = (ROOT / "Cargo.toml").read_text()
    version = cargo.split("[workspace.package]", 1)[1].split('version = "', 1)[1].split('"', 1)[0]
    assert emsus.__version__ == version


def test_a_bad_scenario_raises_scenario_error_with_every_problem(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nduration_s = -1.0\nspeed_kmh = 20.0\nwheels = 5\n[road]\nkind = "iso8608"\nclass = "C"\n')
    with pytest.raises(emsus.ScenarioError) as e:
        emsus.run(bad)
    problems = e.value.problems
    assert any("bad.toml" in p and "wheels" in p for p in problems), problems
    with pytest.raises(emsus.ScenarioError) as e:
        emsus.run(SCENARIO, controller="fuzzy")
    assert "unknown controller `fuzzy`" in str(e.value)
    with pytest.raises(emsus.ScenarioError):
        emsus.run(SCENARIO, set={"road.class": "Z"})
