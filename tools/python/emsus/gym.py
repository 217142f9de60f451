"""A Gymnasium environment of the full car: `emsus.gym.SuspensionEnv`, registered as
`emsus/FullCar-v0`.

Observation: the measurements each corner controller gets on the bus, for the four corners (FL,
FR, RL, RR; each body acceleration m/s2, body velocity m/s, deflection m, deflection rate m/s):
16 numbers. Action: the four current commands (A), a Box of the actuator's limits, held for
`control_period_steps` steps of the scenario. An episode is the scenario's duration on the road of
the seed `reset(seed=...)` is given (else one drawn from the environment's generator); the
scenario's faults apply (a failed actuator ignores its current).

Reward, per step averaged over the control period:
    -(w_heave a_heave^2 + w_pitch a_pitch^2 + w_roll a_roll^2)
    - w_tyre mean_c max(0, (F_c / F_c,passive)^2 - 1) - w_deflection mean_c max(0, (d_c / d_c,passive)^2 - 1)
with F_c, d_c a corner's dynamic tyre load and deflection and the passive car's RMS of them on
the same road as scale. Default weights: 1, 1, 1, 1, 1 (`reward_weights` sets them by name).
"""

import numpy as np
import gymnasium
from gymnasium import spaces

from . import _core
from .api import overrides_of

DEFAULT_WEIGHTS = {"heave": 1.0, "pitch": 1.0, "roll": 1.0, "tyre": 1.0, "deflection": 1.0}
TERMS = ("heave", "pitch", "roll", "tyre", "deflection")


class SuspensionEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self, scenario="scenarios/c-grade-road.toml", control_period_steps=1, reward_weights=None, set=None):
        if int(control_period_steps) < 1:
            raise ValueError(f"control_period_steps must be at least 1, got {control_period_steps}")
        unknown = sorted(set_ for set_ in (reward_weights or {}) if set_ not in DEFAULT_WEIGHTS)
        if unknown:
            raise ValueError(f"unknown reward weights {unknown}; expected some of {list(DEFAULT_WEIGHTS)}")
        self.weights = dict(DEFAULT_WEIGHTS, **(reward_weights or {}))
        overrides = overrides_of(set)
        try:
            self._car = _core.Car(str(scenario), overrides)
        except _core.ScenarioError as e:
            from .api import ScenarioError

            raise ScenarioError(str(e)) from None
        self.period = int(control_period_steps)
        limit = self._car.max_current_a
        self.action_space = spaces.Box(-limit, limit, shape=(4,), dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(16,), dtype=np.float64)
        self._car.set_weights([float(self.weights[t]) for t in TERMS])
        self._done = True
        self._has_faults = False

    def reset(self, *, seed=None, options=None):
        if seed is not None and (int(seed) != seed or seed < 0):
            raise ValueError(f"the seed must be a whole number at least 0, got {seed}")
        super().reset(seed=seed)
        road = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31))
        obs = np.array(self._car.reset(road), dtype=np.float64)
        self._done = False
        self._has_faults = bool(self._car.fault_count)
        return obs, {"road_seed": road}

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode has ended (or not begun): call reset() first")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(f"the action must be four currents (A), shape (4,), got shape {a.shape}")
        # The core refuses a NaN or infinite current.
        obs, reward, terms, done = self._car.step(a.tolist(), self.period)
        self._done = done
        info = dict(zip(TERMS, terms))
        if self._has_faults:
            # The scenario's faults active at the last step taken (a failed actuator ignored
            # its current).
            info["faults"] = self._car.faults()
        # The time limit of the scenario's duration: truncated, not terminated.
        return np.array(obs), reward, False, done, info

    def values(self):
        """Every column of timeseries.csv (less `t`) as the car has it now."""
        return np.array(self._car.values())


gymnasium.register(id="emsus/FullCar-v0", entry_point="emsus.gym:SuspensionEnv")


class SuspensionVectorEnv(gymnasium.vector.VectorEnv):
    """`n` cars of one scenario stepped inside Rust in one call (no Python per car, the GIL
    released, on `threads` threads), with Gymnasium's next-step autoreset: the step after a car's
    episode ended resets it (its action ignored, reward 0)."""

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, n, scenario="scenarios/c-grade-road.toml", control_period_steps=1, reward_weights=None, set=None, threads=1):
        single = SuspensionEnv(scenario, control_period_steps, reward_weights, set)
        self.num_envs = int(n)
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = gymnasium.vector.utils.batch_space(single.observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(single.action_space, self.num_envs)
        self.period = single.period
        self._cars = _core.Cars(str(scenario), self.num_envs, overrides_of(set), int(threads))
        self._cars.set_weights([float(single.weights[t]) for t in TERMS])
        self._ended = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        super().reset(seed=seed if isinstance(seed, int) else None)
        roads = [int(s) if s is not None else int(self.np_random.integers(0, 2**31)) for s in seeds]
        if len(roads) != self.num_envs or any(r < 0 for r in roads):
            raise ValueError(f"the seeds must be {self.num_envs} whole numbers at least 0, got {seed}")
        obs = self._reset(range(self.num_envs), roads)
        self._ended[:] = False
        return obs, {}

    def _reset(self, cars, roads):
        """Resets `cars` on the roads of `roads`: their first observations."""
        data = self._cars.reset(list(cars), roads)
        return np.frombuffer(data, dtype="<f8").reshape(len(roads), 16).copy()

    def step(self, actions):
        a = np.asarray(actions, dtype="<f8")
        if a.shape != (self.num_envs, 4):
            raise ValueError(f"the actions must have shape ({self.num_envs}, 4), got {a.shape}")
        # Next-step autoreset: the cars that ended at the last step start again now.
        again = np.flatnonzero(self._ended) if self._ended.any() else None
        if again is not None:
            fresh = self._reset(again.tolist(), [int(self.np_random.integers(0, 2**31)) for _ in again])
        # One row a car: the observation's 16 values, the reward, whether it ended.
        rows = np.frombuffer(self._cars.step(a.tobytes(), self.period), dtype="<f8").reshape(self.num_envs, 18)
        obs = rows[:, :16].copy()
        rewards = rows[:, 16].copy()
        done = rows[:, 17] != 0.0
        if again is not None:
            obs[again] = fresh
            rewards[again] = 0.0
            done[again] = False
        self._ended = done
        return obs, rewards, np.zeros(self.num_envs, dtype=bool), done.copy(), {}

def make_vec(n, threads=1, **kwargs):
    """A vector of `n` cars (`SuspensionVectorEnv`), stepped in Rust on `threads` threads."""
    return SuspensionVectorEnv(n, threads=threads, **kwargs)
