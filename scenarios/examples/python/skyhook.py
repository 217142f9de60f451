"""Skyhook damping in Python: F = -c v_body at the corner, I = F / k_f, clamped to the limit.

The same floating-point operations in the same order as emsus's Rust skyhook
(`processes/controller/src/lib.rs`), so a run with it is byte-identical to `kind = "skyhook"`.
"""


class Skyhook:
    def reset(self, params, corner):
        # Current per unit of body velocity (A s/m) and the actuator's current limit (A).
        self.a_s_per_m = params.get("skyhook_n_s_per_m", 2500.0) / corner.force_constant_n_per_a
        self.limit_a = corner.max_current_a

    def step(self, m, dt_s):
        u = -self.a_s_per_m * m.body_m_per_s
        # Rust's f64::clamp: max(-limit) then min(limit).
        return min(max(u, -self.limit_a), self.limit_a)
