"""A linear policy of the whole car, as `train.py` learns it: at each corner the current is a
weighted sum of the corner's four measurements (scaled to about one), one set of four weights
for the front axle and one for the rear, clipped to the actuator's limit.

The same class is the policy in training (`emsus.gym`), in `emsus.run`, on the bus (`kind =
"python"`, `script = "linear_policy.py"`, `class = "Linear"`) and in `emsus replay`.
"""

import json
import os

import numpy as np

import emsus.policy

# Typical sizes of the four measurements on a C road at 20 km/h: body acceleration (m/s2), body
# velocity (m/s), deflection (m), deflection rate (m/s).
SCALE = np.array([1.0, 0.05, 0.01, 0.1])


class Linear(emsus.policy.CarPolicy):
    control_period_steps = 5

    def __init__(self, gains=None, limit_a=1.8):
        self.set(np.zeros(8) if gains is None else gains, limit_a)

    def set(self, gains, limit_a=1.8):
        g = np.asarray(gains, dtype=np.float64).reshape(2, 4)
        # A 4 x 16 matrix: corner c reads its own four measurements.
        self.matrix = np.zeros((4, 16))
        for c in range(4):
            self.matrix[c, 4 * c : 4 * c + 4] = g[c // 2] / SCALE
        self.gains = g.reshape(-1)
        self.limit = limit_a

    def reset(self, params, corner=None):
        """From a scenario's params: `gains` (eight numbers), or `policy` (a JSON file that
        `train.py` wrote, relative to this script; default `policy.json`)."""
        gains = params.get("gains")
        if gains is None:
            path = os.path.join(os.path.dirname(os.path.abspath(__file__)), params.get("policy", "policy.json"))
            with open(path, encoding="utf-8") as f:
                saved = json.load(f)
            gains = saved["gains"]
            self.control_period_steps = saved.get("control_period_steps", self.control_period_steps)
        self.set(gains, corner.max_current_a if corner is not None else self.limit)

    def act(self, observation):
        return np.clip(self.matrix @ observation, -self.limit, self.limit)
