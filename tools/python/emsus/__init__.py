"""emsus from Python.

`emsus.run(scenario, ...)` runs the full car in process and returns its metrics and time series
as arrays (the compiled core, installed with `pip install ./tools/python`).

Controllers in Python, over the same iceoryx2 bus as the Rust roles: a module with a class that
has `reset(params)` and `step(measurement, dt_s)` returning the current command (A), or a plain
`step` function. `emsus.role` runs it as the controller role of one corner; `emsus.check` checks
a script before a run starts.
"""

from .user import Corner, Measurement  # noqa: F401


def __getattr__(name):
    # The compiled core is loaded on first use: the bus controller modules run without it.
    if name in ("run", "Run", "ScenarioError", "read_run", "sweep", "Sweep", "binary"):
        from . import api

        return getattr(api, name)
    if name == "__version__":
        from . import _core

        return _core.__version__
    raise AttributeError(f"module 'emsus' has no attribute {name!r}")
