"""Loading an engineer's controller: a module with a class that has `reset(params)` and
`step(measurement, dt_s)`, or a module with a plain `step(measurement, dt_s)` function (and an
optional module-level `reset(params)`); or a policy of the whole car, with `act(observation)`
instead of `step` (`emsus.policy`).

`reset` may take a second argument, the `Corner` it runs at (its name, the time step and the
actuator's force constant and current limit).
"""

import importlib.util
import inspect
import math
import numbers
import os
import sys


class Measurement:
    """What the sensors at one corner measure: the four quantities the Rust controllers see."""

    __slots__ = ("body_acc_m_per_s2", "body_m_per_s", "deflection_m", "deflection_m_per_s")

    def __init__(self, body_acc_m_per_s2, body_m_per_s, deflection_m, deflection_m_per_s):
        self.body_acc_m_per_s2 = body_acc_m_per_s2
        self.body_m_per_s = body_m_per_s
        self.deflection_m = deflection_m
        self.deflection_m_per_s = deflection_m_per_s

    def __repr__(self):
        return (
            f"Measurement(body_acc_m_per_s2={self.body_acc_m_per_s2!r}, "
            f"body_m_per_s={self.body_m_per_s!r}, deflection_m={self.deflection_m!r}, "
            f"deflection_m_per_s={self.deflection_m_per_s!r})"
        )


class Corner:
    """Where a controller runs: handed to `reset(params, corner)` when it takes two arguments."""

    def __init__(self, name, dt_s, force_constant_n_per_a, max_current_a):
        self.name = name
        self.dt_s = dt_s
        self.force_constant_n_per_a = force_constant_n_per_a
        self.max_current_a = max_current_a

    def __repr__(self):
        return (
            f"Corner({self.name!r}, dt_s={self.dt_s!r}, "
            f"force_constant_n_per_a={self.force_constant_n_per_a!r}, "
            f"max_current_a={self.max_current_a!r})"
        )


class ControllerError(Exception):
    """The script cannot be used: missing, does not import, lacks the class or `step`."""


def load(script, class_name=None):
    """The user's controller object: an instance of `class_name` from `script`, or the module
    itself when it has a plain `step` function. Raises `ControllerError` with Python's message."""
    if not os.path.isfile(script):
        raise ControllerError(f"{script}: no such file")
    name = "emsus_user_" + os.path.splitext(os.path.basename(script))[0].replace("-", "_")
    spec = importlib.util.spec_from_file_location(name, script)
    if spec is None or spec.loader is None:
        raise ControllerError(f"{script}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    # The script's own folder first, so that it can import its neighbours.
    sys.path.insert(0, os.path.dirname(os.path.abspath(script)))
    try:
        spec.loader.exec_module(module)
    except Exception as e:  # any error of the user's module
        import traceback

        raise ControllerError(
            f"{script}: does not import:\n" + "".join(traceback.format_exception(e))
        ) from e
    if class_name:
        cls = getattr(module, class_name, None)
        if not inspect.isclass(cls):
            found = [n for n, v in vars(module).items() if inspect.isclass(v) and v.__module__ == name]
            raise ControllerError(
                f"{script}: has no class `{class_name}` (classes defined there: "
                f"{', '.join(found) or 'none'})"
            )
        try:
            obj = cls()
        except Exception as e:
            raise ControllerError(f"{script}: `{class_name}()` failed: {e!r}") from e
        if not _steps(obj):
            raise ControllerError(
                f"{script}: class `{class_name}` has no `step(measurement, dt_s)` (nor a car policy's `act(observation)`)"
            )
        return obj
    if _steps(module):
        return module
    classes = [n for n, v in vars(module).items() if inspect.isclass(v) and v.__module__ == name]
    steppers = [n for n in classes if _steps(getattr(module, n))]
    if len(steppers) == 1:
        # One class with a `step`: that is the controller.
        return load(script, steppers[0])
    raise ControllerError(
        f"{script}: has no function `step(measurement, dt_s)` and not one class with a `step`; "
        f"name its class with `class = \"...\"` in [controller] (classes defined there: "
        f"{', '.join(classes) or 'none'})"
    )


def _steps(obj):
    """Whether `obj` is a controller: a corner's `step`, or a car policy's `act`."""
    return callable(getattr(obj, "step", None)) or callable(getattr(obj, "act", None))


def reset(obj, params, corner):
    """Calls the controller's `reset(params)` or `reset(params, corner)`, if it has one."""
    fn = getattr(obj, "reset", None)
    if fn is None:
        return
    try:
        n = len(inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        n = 1
    if n >= 2:
        fn(params, corner)
    else:
        fn(params)


def command(value, limit_a):
    """A step's return as a command: a finite number within the limit, else None (the actuator
    then gives zero current at this corner, as for any invalid command)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        value = float(value)
    except (OverflowError, ValueError, TypeError):
        # An integer beyond a float's range (10**400), or a Real that does not convert.
        return None
    if not math.isfinite(value) or abs(value) > limit_a:
        return None
    return value
