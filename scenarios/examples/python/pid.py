"""A PID on the corner's body acceleration in Python (e = 0 - a_corner), with a leaky integral
and anti-windup, and a filtered derivative.

The same floating-point operations in the same order as emsus's Rust PID
(`PidCore` in `processes/controller/src/lib.rs`), so a run with it is byte-identical to
`kind = "pid"` with the same gains.
"""

import math


def signum(x):
    # Rust's f64::signum: 1.0 for +0.0 and positives, -1.0 for -0.0 and negatives.
    return math.copysign(1.0, x)


class Pid:
    def reset(self, params, corner):
        self.kp = params.get("kp", 1.0)
        self.ki = params.get("ki", 20.0)
        self.kd = params.get("kd", 0.01)
        self.leak_s = params.get("integral_leak_s", 1.0)
        self.filter_s = params.get("derivative_filter_s", 0.005)
        self.limit_a = corner.max_current_a
        self.integral = 0.0
        self.derivative = 0.0
        self.last_error = None

    def step(self, m, dt_s):
        error = -m.body_acc_m_per_s2
        raw = 0.0 if self.last_error is None else (error - self.last_error) / dt_s
        self.last_error = error
        self.derivative += dt_s / (self.filter_s + dt_s) * (raw - self.derivative)
        held = self.integral
        self.integral += dt_s * (error - self.integral / self.leak_s)
        u = self.kp * error + self.ki * self.integral + self.kd * self.derivative
        if abs(u) > self.limit_a and signum(u) == signum(error):
            self.integral = held
        u = self.kp * error + self.ki * self.integral + self.kd * self.derivative
        return min(max(u, -self.limit_a), self.limit_a)
