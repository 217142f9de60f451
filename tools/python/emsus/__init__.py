"""emsus controllers in Python, over the same iceoryx2 bus as the Rust roles.

A controller is a module with a class that has `reset(params)` and `step(measurement, dt_s)`
returning the current command (A), or a plain `step` function. `emsus.role` runs it as the
controller role of one corner; `emsus.check` checks a script before a run starts.
"""

from .user import Corner, Measurement  # noqa: F401
