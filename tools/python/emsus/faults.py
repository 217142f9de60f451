"""The faults a controller applies itself, as the Rust controller does (`emsus_types::faults`).

The supervisor hands a Python controller the faults of its corner on the step grid: output faults
(`nan`, `out-of-range`), drops of the plant states it receives (`stream:plant-state drop`) and
delays of the commands it sends (`stream:current-command delay`). Which states are lost is a hash
of the fault's index, the corner and the step (SplitMix64, as in Rust), so a Python corner loses
the same steps as a Rust one. The hash's constants come from `emsus layout --json`
(`protocol.drop_hash`), as the role file carries them.
"""

import math

_MASK = (1 << 64) - 1


class DropHash:
    """The hash that chooses the dropped samples, from its description (`protocol.drop_hash`)."""

    def __init__(self, spec):
        self.gamma = spec["splitmix64_gamma"]
        self.rounds = [(shift, multiplier) for shift, multiplier in spec["mix_rounds"]]
        self.last_shift = spec["mix_last_shift"]
        self.index_shift = spec["key_index_shift"]
        self.corner_shift = spec["key_corner_shift"]

    def key(self, index, corner, k):
        return ((index << self.index_shift) ^ (corner << self.corner_shift) ^ k) & _MASK

    def uniform(self, key):
        """A uniform number in [0, 1) from a key: one SplitMix64 step from it (rng.rs)."""
        z = (key + self.gamma) & _MASK
        for shift, multiplier in self.rounds:
            z = ((z ^ (z >> shift)) * multiplier) & _MASK
        z ^= z >> self.last_shift
        return (z >> 11) * (1.0 / (1 << 53))


class Fault:
    """One scheduled fault on the step grid: active for start_step <= k < end_step."""

    def __init__(self, spec):
        self.index = spec["index"]
        self.kind = spec["kind"]
        self.start_step = spec["start_step"]
        self.end_step = spec.get("end_step")
        self.value = spec.get("value")

    def active(self, k):
        return k >= self.start_step and (self.end_step is None or k < self.end_step)


class CornerFaults:
    """The faults of one corner's controller."""

    def __init__(self, specs, corner_index, limit_a, drop_hash):
        faults = [Fault(s) for s in specs]
        self.hash = DropHash(drop_hash)
        self.output = [f for f in faults if f.kind in ("nan", "out-of-range")]
        self.drops = [f for f in faults if f.kind == "drop"]
        self.delays = [f for f in faults if f.kind == "delay"]
        self.corner = corner_index
        self.limit_a = limit_a
        self.held = None

    def measurement(self, k, fresh):
        """The measurement the controller works with at step k: `fresh`, or the last one it got
        when the state of step k is dropped (a zero-order hold)."""
        if self.drops and self.held is not None:
            for f in self.drops:
                if f.active(k):
                    if self.hash.uniform(self.hash.key(f.index, self.corner, k)) < f.value:
                        return self.held
        self.held = fresh
        return fresh

    def command(self, k, current_a):
        """The command sent at step k: `current_a`, unless an output fault is active."""
        for f in self.output:
            if f.active(k):
                return math.nan if f.kind == "nan" else 1000.0 * max(self.limit_a, 1.0)
        return current_a

    def delay_s(self, k):
        """How long the command of step k is held back (s), if a delay is active."""
        for f in self.delays:
            if f.active(k):
                return max(f.value, 0.0) / 1000.0
        return None
