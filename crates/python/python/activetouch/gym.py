"""The Gymnasium environment ``activetouch/EdgeFollow-v0``, registered on import.

An agent follows the outline of an object with a simulated tactile sensor — the physics world
of the papers' reproduction (``activetouch-sim``), stepped tap by tap in Rust.

* **Observation**: the tap, float32 ``[n_samples, n_dims]`` (TacTip: 25 samples of pin
  displacements; iCub: 100 samples of taxel pressures). With ``observe_belief=True`` a dict
  ``{"tap": ..., "belief": ...}`` where ``belief`` is the posterior of that tap alone, float64
  ``[n_locations, n_identities]``, from a uniform prior and the histogram model (default: the one
  ``activetouch.follow`` uses).
* **Action**: the next move ``(radial, tangential)`` in mm, each within ``±max_step_mm``:
  ``tangential`` along the sensor's heading, ``radial`` to its right (outward while it travels
  counter-clockwise round the object); the heading then turns to the direction of the move. An
  episode starts at the outline's rightmost point heading counter-clockwise along it.
* **Reward**: ``progress_mm − distance_weight · |distance_mm|`` per step: the arc length gained
  along the outline (counter-clockwise positive) minus a penalty for the distance from the edge.
* **Termination**: ``closed`` (the travelled arc length reaches the perimeter) or ``lost`` (the
  sensor strays more than ``loss_distance_mm`` from the edge). Truncation after
  ``max_episode_steps`` (500) by Gymnasium's time limit.
* **Seeding**: ``reset(seed=s)`` gives the same episode for the same actions: the world's tap
  noise comes from a seed drawn from the environment's generator.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from activetouch._activetouch import Belief, EdgeFollowSim, HistogramModel, default_edge_model

ENV_ID = "activetouch/EdgeFollow-v0"


class EdgeFollowEnv(gymnasium.Env):
    """Edge following on the simulated world (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        sensor: str = "tactip-edge",
        object: str = "disk:radius=20",
        *,
        observe_belief: bool = False,
        model: HistogramModel | None = None,
        max_step_mm: float = 5.0,
        distance_weight: float = 0.1,
        loss_distance_mm: float | None = None,
        robot_noise_mm: float = 0.0,
    ) -> None:
        if not (np.isfinite(max_step_mm) and max_step_mm > 0):
            raise ValueError(f"max_step_mm must be a positive number, got {max_step_mm}")
        if not (np.isfinite(distance_weight) and distance_weight >= 0):
            raise ValueError(f"distance_weight must be a finite number >= 0, got {distance_weight}")
        self.sim = EdgeFollowSim(sensor, object, loss_distance_mm, robot_noise_mm)
        self.distance_weight = float(distance_weight)
        tap_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(self.sim.n_samples, self.sim.n_dims), dtype=np.float32
        )
        self.model = None
        if observe_belief:
            self.model = model if model is not None else default_edge_model(sensor)
            if self.model.n_dims != self.sim.n_dims:
                raise ValueError(
                    f"the model was trained on {self.model.n_dims} dims, the {sensor} gives {self.sim.n_dims}"
                )
            belief_space = spaces.Box(
                low=0.0, high=1.0, shape=(self.model.n_locations, self.model.n_identities), dtype=np.float64
            )
            self.observation_space = spaces.Dict({"tap": tap_space, "belief": belief_space})
        else:
            self.observation_space = tap_space
        self.action_space = spaces.Box(low=-max_step_mm, high=max_step_mm, shape=(2,), dtype=np.float32)

    def _observation(self, tap: np.ndarray) -> Any:
        if self.model is None:
            return tap
        belief = Belief.uniform(self.model)
        belief.update(self.model.log_likelihood(tap))
        return {"tap": tap, "belief": belief.probabilities}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        world_seed = int(self.np_random.integers(0, 2**63 - 1))
        tap, info = self.sim.reset(world_seed)
        return self._observation(tap), info

    def step(self, action):
        move = np.asarray(action, dtype=np.float64).reshape(-1)
        if move.shape != (2,):
            raise ValueError(f"the action is (radial, tangential) mm, got shape {np.shape(action)}")
        move = np.clip(move, self.action_space.low, self.action_space.high)
        tap, info = self.sim.step(float(move[0]), float(move[1]))
        reward = info["progress_mm"] - self.distance_weight * abs(info["distance_mm"])
        terminated = bool(info["closed"] or info["lost"])
        return self._observation(tap), float(reward), terminated, False, info


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="activetouch.gym:EdgeFollowEnv", max_episode_steps=500)
