"""Runs of the full car from Python, as arrays: `emsus.run`.

The core (`emsus._core`, Rust, built by maturin) runs the scenario in process, as
`emsus run --in-process` does, with the GIL released; the metrics are the numbers of
`summary.json`, the time series the bits `timeseries.csv` would hold.
"""

import inspect
import json
import math
import os
import pathlib
import shutil
import subprocess
import time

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
    `timeseries.csv`, `t` first), `columns` (their names in the file's order), `values` (the rows,
    a 2-D array), `psd` (a numpy array per column of `psd.csv`). A run read from a directory also
    has `dir`, `summary` (all of `summary.json`) and `inputs` (`controller_inputs.bin`: `step`,
    `measured` of shape (steps, 4 corners, 4 quantities) and `command_a` of (steps, 4))."""

    def __init__(self, metrics, columns, values, psd=None, dir=None, summary=None, inputs=None):
        self.metrics = metrics
        self.columns = columns
        self.values = values
        self.timeseries = {} if values is None else {name: values[:, i] for i, name in enumerate(columns)}
        self.psd = psd or {}
        self.dir = dir
        self.summary = summary
        self.inputs = inputs

    def to_pandas(self):
        """The time series as a pandas DataFrame (pandas must be installed)."""
        import pandas

        return pandas.DataFrame(self.values, columns=self.columns)

    def __repr__(self):
        rows = 0 if self.values is None else len(self.values)
        return f"Run({rows} rows, heave_acc_rms={self.metrics.get('heave_acc_rms')})"


def _columns(header, rows, data):
    """A table's values by column, from the core's (header, rows, f64 bytes)."""
    values = np.frombuffer(data, dtype="<f8").reshape(rows, len(header))
    return {name: values[:, i] for i, name in enumerate(header)}, values


def read_run(dir):
    """A run directory (of `emsus run`, `emsus.run(out=...)` or a sweep's `--record`) as a `Run`:
    `summary.json`, `timeseries.csv` when the run wrote it (`--csv`), `psd.csv`, and
    `controller_inputs.bin` (checked whole and of the run's scenario)."""
    from . import _core

    d = pathlib.Path(dir)
    summary_file = d / "summary.json"
    if not summary_file.is_file():
        raise FileNotFoundError(f"{d}: no summary.json: not a run directory (or its run did not finish)")
    summary = json.loads(summary_file.read_text(encoding="utf-8"))
    columns, values = None, None
    if (d / "timeseries.csv").is_file():
        header, rows, data = _core.table((d / "timeseries.csv").read_bytes(), str(d / "timeseries.csv"))
        columns, values = header, _columns(header, rows, data)[1]
    psd = {}
    if (d / "psd.csv").is_file():
        psd = _columns(*_core.table((d / "psd.csv").read_bytes(), str(d / "psd.csv")))[0]
    inputs = None
    if (d / "controller_inputs.bin").is_file():
        n, data = _core.inputs(str(d))
        r = np.frombuffer(data, dtype="<f8").reshape(n, 21)
        inputs = {
            "step": r[:, 0].astype(np.uint64),
            "measured": r[:, 1:17].reshape(n, 4, 4),
            "command_a": r[:, 17:21],
        }
    return Run(summary.get("metrics", {}), columns, values, psd, d, summary, inputs)


def binary():
    """The emsus command line that `out=` and `emsus.sweep` run: `EMSUS_BIN`, else `emsus` on the
    PATH, else the one built in the checkout this package was built from."""
    from . import _core

    found = os.environ.get("EMSUS_BIN") or shutil.which("emsus")
    if found:
        return found
    tried = [pathlib.Path(t) / "release" / "emsus" for t in _core.target_dirs()]
    for t in tried:
        if t.is_file() and os.access(t, os.X_OK):
            return str(t)
    raise FileNotFoundError(
        "no emsus command line: set EMSUS_BIN, put emsus on the PATH (cargo install --path tools/emsus), "
        f"or build it (cargo build --release); looked in {', '.join(map(str, tried))}"
    )


def _command_line(args):
    """Runs the command line with `args`; a bad input (exit 2) raises `ScenarioError` with its
    message, another failure `RuntimeError`."""
    done = subprocess.run([binary(), *args], capture_output=True, text=True)
    if done.returncode == 2:
        raise ScenarioError(done.stderr.strip())
    if done.returncode != 0:
        raise RuntimeError(f"emsus {' '.join(args)} failed (exit {done.returncode}):\n{done.stderr.strip()}")
    return done.stdout


def overrides_of(set):
    """A dict of `--set` overrides as the command line takes them (`KEY=VALUE`, VALUE in TOML)."""
    return [f"{k}={_value(v)}" for k, v in (set or {}).items()]


def _value(v):
    """A Python value as the command line's `--set KEY=VALUE` takes it (TOML)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return json.dumps(str(v))


def _drivers(doc, controller):
    """The drivers of the corners commanded from Python: `controller`'s at every corner when it is
    given (a class is made and reset once a corner; an object, such as a car policy, is used as it
    is), else the scenario's own `kind = "python"` corners. None at a corner of a built-in kind."""
    from .faults import CornerFaults
    from .policy import Driver
    from .user import Corner, load, reset

    drivers = []
    for i, c in enumerate(doc["corners"]):
        where = Corner(c["corner"], doc["dt_s"], c["force_constant_n_per_a"], c["max_current_a"])
        if controller is not None:
            if inspect.isclass(controller):
                user = controller()
                reset(user, {}, where)
            else:
                # An object is used as it is: one for the car, or the same at every corner.
                user = controller
        elif c["kind"] == "python":
            user = load(c["script"], c.get("class"))
            reset(user, c.get("params", {}), where)
        else:
            drivers.append(None)
            continue
        faults = CornerFaults(c.get("faults", []), i, c["max_current_a"], doc["drop_hash"])
        drivers.append(Driver(user, i, c["max_current_a"], doc["dt_s"], faults))
    return drivers


def run(scenario, *, controller=None, seed=None, set=None, out=None):
    """Runs `scenario` (a path) in process: `controller` a kind as `--controller` takes it, or a
    controller of your own (a class with `reset(params, corner)` and `step(measurement, dt_s)`,
    made once a corner, or a policy of the whole car, `emsus.policy`), called in process with the
    same commands it gives over the bus; the scenario's own Python controllers run in process too.
    `seed` as `--seed`, `set` a dict of `--set` overrides (`{"road.class": "D"}`). Returns a `Run`;
    a bad scenario raises `ScenarioError`, and what a controller raises ends the run and is raised.

    With `out=DIR` the command line (`emsus.binary()`) makes the run directory, as `emsus run
    --in-process --csv --no-record --out DIR`, and the run is read from it (`read_run`); a
    controller object cannot go there."""
    from . import _core
    from .user import ControllerError

    overrides = overrides_of(set)
    path = os.fspath(scenario)
    if out is not None:
        return _run_out(path, controller, seed, overrides, out)
    kind = controller if controller is None or isinstance(controller, str) else None
    own = None if kind is not None or controller is None else controller
    try:
        doc = json.loads(_core.corners(path, kind, seed, overrides))
        try:
            drivers = _drivers(doc, own)
        except ControllerError as e:
            raise _core.ScenarioError(f"error: {e}") from None
        if any(drivers):
            commands = _commands(drivers)
            external = [d is not None for d in drivers]
            metrics, rows, data, psd = _core.run(path, kind, seed, overrides, commands, external)
        else:
            metrics, rows, data, psd = _core.run(path, kind, seed, overrides)
    except _core.ScenarioError as e:
        raise ScenarioError(str(e)) from None
    columns = _core.columns()
    values = np.frombuffer(data, dtype="<f8").reshape(rows, len(columns))
    spectra = _columns(*_core.table(psd, "psd.csv"))[0]
    return Run(json.loads(metrics), columns, values, spectra)


def _commands(drivers):
    """The function the core calls each step: the currents of the Python corners."""
    active = [(i, d) for i, d in enumerate(drivers) if d is not None]

    def commands(k, values):
        out = [None, None, None, None]
        for i, d in active:
            out[i] = d(k, values)
        return out

    return commands


def _run_out(path, controller, seed, overrides, out):
    from . import _core

    if controller is not None and not isinstance(controller, str):
        raise ValueError("out= runs the command line, which takes a controller kind or the scenario's own: not an object")
    try:
        _core.corners(path, controller, seed, overrides)
    except _core.ScenarioError as e:
        raise ScenarioError(str(e)) from None
    args = ["run", path, "--in-process", "--csv", "--no-record", "--out", os.fspath(out)]
    if controller is not None:
        args += ["--controller", controller]
    if seed is not None:
        args += ["--seed", str(seed)]
    for o in overrides:
        args += ["--set", o]
    _command_line(args)
    return read_run(out)


class Sweep:
    """A sweep's tables, each a dict of numpy arrays by column (numbers as float64, the rest as
    strings): `runs` (runs.csv), `summary` (summary.csv), `changes` (changes.csv, when the sweep
    has a passive car), and `dir`. `to_pandas(name)` gives one as a DataFrame."""

    def __init__(self, dir):
        self.dir = pathlib.Path(dir)
        self.runs = _csv(self.dir / "runs.csv")
        self.summary = _csv(self.dir / "summary.csv")
        self.changes = _csv(self.dir / "changes.csv") if (self.dir / "changes.csv").is_file() else None

    def to_pandas(self, name="runs"):
        import pandas

        return pandas.DataFrame(getattr(self, name))

    def __repr__(self):
        n = len(next(iter(self.runs.values()))) if self.runs else 0
        return f"Sweep({n} runs, {self.dir})"


def _csv(path):
    """A CSV table by column: a column of numbers as float64, another as strings."""
    import csv

    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    table = {}
    for i, name in enumerate(header):
        cells = [r[i] for r in body]
        try:
            table[name] = np.array([float(c) for c in cells], dtype=np.float64)
        except ValueError:
            table[name] = np.array(cells, dtype=object)
    return table


def _toml(doc, table=()):
    """A sweep file from a dict (its top-level keys, then its tables)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, os.PathLike):
            return json.dumps(os.fspath(v))
        if isinstance(v, str):
            return json.dumps(v)
        raise TypeError(f"a sweep file holds numbers, strings, booleans and lists, not {type(v).__name__} ({v!r})")

    lines = [f"{json.dumps(k)} = {value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            name = ".".join(json.dumps(t) for t in (*table, k))
            lines += ["", f"[{name}]", _toml(v, (*table, k))]
    return "\n".join(lines)


def sweep(spec, *, controller=None, out=None, workers=None):
    """Runs a sweep, as `emsus sweep` does, into `out` (default: a new folder under `runs/`), and
    returns its tables (`Sweep`). `spec` is a sweep file, or a dict of one (`{"scenario": ...,
    "axes": {"controller.kind": [...], "seed": "1..=20"}}`; its scenarios relative to the current
    directory). `controller`, a controller class defined in a file (not a `controller.kind` axis
    then), runs at every corner of every run, in process (`kind = "python"` with its file)."""
    import tempfile

    if controller is not None:
        spec = _with_controller(spec, controller)
    with tempfile.TemporaryDirectory() as tmp:
        if isinstance(spec, dict):
            doc = dict(spec)
            fix = lambda p: os.path.abspath(os.fspath(p))  # noqa: E731
            if "scenario" in doc:
                doc["scenario"] = fix(doc["scenario"])
            axes = dict(doc.get("axes", {}))
            if "scenario" in axes:
                axes["scenario"] = [fix(p) for p in axes["scenario"]]
                doc["axes"] = axes
            file = pathlib.Path(tmp) / "sweep.toml"
            file.write_text(_toml(doc) + "\n", encoding="utf-8")
        else:
            file = pathlib.Path(spec)
        if out is None:
            out = pathlib.Path("runs") / f"{file.stem}-{time.strftime('%Y%m%d-%H%M%S')}"
        args = ["sweep", str(file), "--out", os.fspath(out)]
        if workers is not None:
            args += ["--workers", str(int(workers))]
        _command_line(args)
    return Sweep(out)


def _with_controller(spec, controller):
    """The sweep `spec` (a file or a dict) with `controller` (a class in a file) at every corner."""
    if not inspect.isclass(controller):
        raise TypeError("emsus.sweep's controller is a class defined in a file (its runs make one a corner)")
    try:
        script = inspect.getfile(controller)
    except TypeError:
        script = None
    if not script or not os.path.isfile(script):
        raise ValueError(f"{controller.__name__} is not defined in a file: emsus.sweep runs it from its file")
    if isinstance(spec, dict):
        doc = dict(spec)
    else:
        import tomllib

        file = pathlib.Path(spec)
        doc = tomllib.loads(file.read_text(encoding="utf-8"))
        # Its scenarios relative to the file, as the command line reads them.
        if "scenario" in doc:
            doc["scenario"] = str((file.parent / doc["scenario"]).resolve())
        if "scenario" in doc.get("axes", {}):
            doc["axes"] = dict(doc["axes"], scenario=[str((file.parent / p).resolve()) for p in doc["axes"]["scenario"]])
    axes = dict(doc.get("axes", {}))
    if "controller.kind" in axes:
        raise ValueError("emsus.sweep: a controller given and a controller.kind axis: one or the other")
    axes["controller.kind"] = ["python"]
    axes["controller.script"] = [os.path.abspath(script)]
    axes["controller.class"] = [controller.__name__]
    doc["axes"] = axes
    return doc
