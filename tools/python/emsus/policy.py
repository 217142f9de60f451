"""Policies as controllers: a callable from the observation to the action, for the whole car or
for one corner, run unchanged by `emsus.run`, over the bus (`kind = "python"`) and in `replay`.

A car policy sees what `emsus.gym` observes, the measurements of the four corners (FL, FR, RL, RR;
each body acceleration m/s2, body velocity m/s, deflection m, deflection rate m/s: 16 numbers,
a numpy array), and returns the four currents (A). It is asked every `control_period_steps` steps
(the environment's) and its action is held in between, as the environment holds it. Over the bus
every corner's process asks it and keeps its own corner's current.

    # my_policy.py, for a scenario's [controller] kind = "python", script = "my_policy.py"
    import numpy as np, emsus.policy

    class Learned(emsus.policy.CarPolicy):
        control_period_steps = 5
        def reset(self, params):
            self.gain = np.array(params["gain"]).reshape(4, 16)
        def act(self, observation):
            return np.clip(self.gain @ observation, -1.8, 1.8)

A per-corner policy is a controller as `emsus.user` describes it (`step(measurement, dt_s)`).
"""

import math

from .user import Measurement, command


class CarPolicy:
    """A policy of the whole car: override `act(observation)`; set `control_period_steps`."""

    control_period_steps = 1

    def act(self, observation):
        raise NotImplementedError("a CarPolicy's act(observation) returns four currents")


class _Wrapped(CarPolicy):
    def __init__(self, fn, control_period_steps):
        self._fn = fn
        self.control_period_steps = control_period_steps

    def act(self, observation):
        return self._fn(observation)


def car(fn, control_period_steps=1):
    """A `CarPolicy` from a callable `fn(observation) -> four currents`."""
    if int(control_period_steps) != control_period_steps or control_period_steps < 1:
        raise ValueError(f"control_period_steps must be a whole number at least 1, got {control_period_steps}")
    return _Wrapped(fn, int(control_period_steps))


def is_car_policy(obj):
    """Whether `obj` is a policy of the whole car (it has `act`) rather than a corner controller."""
    return callable(getattr(obj, "act", None))


class Driver:
    """One corner's controller as every runner drives it: the corner's faults on what it measures
    and on what it answers, a return that is not a finite current within the limit as NaN (the
    actuator gives zero current there), and a car policy asked once a control period."""

    def __init__(self, user, index, limit_a, dt_s, faults):
        self.user = user
        self.index = index
        self.limit = limit_a
        self.dt = dt_s
        self.faults = faults
        self.invalid = 0
        # The last return that was no current, for the log.
        self.rejected = None
        self.car = is_car_policy(user)
        self.period = int(getattr(user, "control_period_steps", 1)) if self.car else 1
        self._block = None
        self._held = math.nan
        self._last = None

    def __call__(self, step, values):
        """The current of step `step` from the 16 measured values of the four corners."""
        gap = 1 if self._last is None else step - self._last
        self._last = step
        base = 4 * self.index
        m = Measurement(values[base], values[base + 1], values[base + 2], values[base + 3])
        if self.faults.drops:
            m = self.faults.measurement(step, m)
        if self.car:
            block = step // self.period
            if block != self._block:
                self._block = block
                import numpy as np

                obs = np.array(values, dtype=np.float64)
                obs[base : base + 4] = (m.body_acc_m_per_s2, m.body_m_per_s, m.deflection_m, m.deflection_m_per_s)
                action = self.user.act(obs)
                self._held = self._current(action[self.index])
            current = self._held
        else:
            current = self._current(self.user.step(m, self.dt * gap))
        return self.faults.command(step, current) if self.faults.output else current

    def _current(self, value):
        # A float within the limit is the command as it is; anything else is looked at closely.
        limit = self.limit
        current = value if type(value) is float and -limit <= value <= limit else command(value, limit)
        if current is None:
            self.invalid += 1
            self.rejected = value
            return math.nan
        return current
