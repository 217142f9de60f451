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


def test_out_writes_the_command_line_s_run_directory_and_read_run_reads_it_back(tmp_path):
    kwargs = dict(controller="skyhook", seed=3, set={"duration_s": 2.0})
    here = emsus.run(SCENARIO, **kwargs)
    there = emsus.run(SCENARIO, out=tmp_path / "run", **kwargs)
    assert (tmp_path / "run" / "summary.json").is_file() and (tmp_path / "run" / "psd.png").is_file()
    assert there.metrics == here.metrics
    assert there.values.tobytes() == here.values.tobytes()
    assert list(there.psd) == list(here.psd) and list(here.psd)[0] == "f_hz"
    assert all(there.psd[k].tobytes() == here.psd[k].tobytes() for k in here.psd)
    again = emsus.read_run(tmp_path / "run")
    assert again.summary["metrics"] == here.metrics
    # What the controllers were given: the measurements and the commands of the time series.
    inputs = again.inputs
    assert inputs["step"].tolist() == list(range(2001))
    commands = np.stack([here.timeseries[f"command_{c}"] for c in ("fl", "fr", "rl", "rr")], axis=1)
    assert inputs["command_a"].tobytes() == commands.tobytes()
    assert np.array_equal(inputs["measured"][:, 2, 2], here.timeseries["defl_rl"])
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        emsus.read_run(tmp_path)
    with pytest.raises(ValueError, match="object"):
        emsus.run(SCENARIO, controller=object(), out=tmp_path / "no")


def test_a_run_and_a_sweep_become_data_frames():
    run = emsus.run(SCENARIO, set={"duration_s": 0.5})
    frame = run.to_pandas()
    assert list(frame.columns) == run.columns and len(frame) == 501
    assert frame["heave_acc"].to_numpy().tobytes() == run.timeseries["heave_acc"].tobytes()


def test_a_sweep_from_a_dict_is_the_sweep_of_its_file(tmp_path):
    spec = {
        "scenario": str(SCENARIO),
        "axes": {"controller.kind": ["passive", "skyhook"], "seed": "1..=3", "duration_s": [1.0]},
    }
    from_dict = emsus.sweep(spec, out=tmp_path / "a", workers=2)
    file = tmp_path / "sweep.toml"
    file.write_text(
        f'scenario = "{SCENARIO}"\n\n[axes]\n"controller.kind" = ["passive", "skyhook"]\nseed = "1..=3"\n'
        'duration_s = [1.0]\n'
    )
    from_file = emsus.sweep(file, out=tmp_path / "b", workers=1)
    for name in ("runs.csv", "summary.csv", "changes.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert from_dict.runs["controller.kind"].tolist() == ["passive"] * 3 + ["skyhook"] * 3
    change = from_dict.changes["heave_acc_rms_change_mean"]
    assert change.dtype == np.float64 and change[-1] < 0
    assert len(from_dict.to_pandas("summary")) == 2
    with pytest.raises(emsus.ScenarioError, match="road.class"):
        emsus.sweep({"scenario": str(SCENARIO), "axes": {"road.class": ["Z"]}}, out=tmp_path / "c")
