"""Runs of the full car from Python, as arrays: `emsus.run`.

The core (`emsus._core`, Rust, built by maturin) runs the scenario in process, as
`emsus run --in-process` does, with the GIL released; the metrics are the numbers of
`summary.json`, the time series the bits `timeseries.csv` would hold.
"""

import json
import os

import numpy as np


class ScenarioError(ValueError):
    """A scenario that cannot be run. `problems` holds each problem (file, line, key and what is
    wrong), as the command line prints them."""

    def __init__(self, message):
        super().__init__(message)
        self.problems = [
            line[len("error: "):] if line.startswith("error: ") else line
            for line in message.splitlines()
            if line.strip()
        ]


class Run:
    """One run: `metrics` (a dict, as `summary.json`'s), `timeseries` (a numpy array per column of
    `timeseries.csv`, `t` first), `columns` (their names in the file's order)."""

    def __init__(self, metrics, columns, values):
        self.metrics = metrics
        self.columns = columns
        self.values = values
        self.timeseries = {name: values[:, i] for i, name in enumerate(columns)}

    def to_pandas(self):
        """The time series as a pandas DataFrame (pandas must be installed)."""
        import pandas

        return pandas.DataFrame(self.values, columns=self.columns)

    def __repr__(self):
        return f"Run({len(self.values)} rows, heave_acc_rms={self.metrics.get('heave_acc_rms')})"


def _value(v):
    """A Python value as the command line's `--set KEY=VALUE` takes it (TOML)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return json.dumps(str(v))


def run(scenario, *, controller=None, seed=None, set=None):
    """Runs `scenario` (a path) in process: `controller` a kind as `--controller` takes it,
    `seed` as `--seed`, `set` a dict of `--set` overrides (`{"road.class": "D"}`). Returns a
    `Run`; a bad scenario raises `ScenarioError`."""
    from . import _core

    overrides = [f"{k}={_value(v)}" for k, v in (set or {}).items()]
    try:
        metrics, rows, data = _core.run(os.fspath(scenario), controller, seed, overrides)
    except _core.ScenarioError as e:
        raise ScenarioError(str(e)) from None
    columns = _core.columns()
    values = np.frombuffer(data, dtype="<f8").reshape(rows, len(columns))
    return Run(json.loads(metrics), columns, values)
