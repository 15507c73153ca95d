"""`load_policy`: a flightschool checkpoint run on numpy observations, by the crate's own code."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._core import Policy
from ._envs import FlightschoolEnv, FlightschoolVectorEnv, _Spec


class LoadedPolicy:
    """A trained flightschool policy (a `.safetensors` checkpoint written by `flightschool train`).

    `act(obs)` takes raw observations, as the world returns them (one, `(obs_dim,)`, or a batch,
    `(batch, obs_dim)`), normalises them with the checkpoint's saved statistics and returns
    actions as the world's action space holds them: 0/1 `int8` switches (`MultiBinary`), an
    integer (`Discrete`) or `float32` values clipped to the bounds (`Box`). Deterministic
    actions (the default) are what `flightschool eval` flies: p > 0.5, the argmax, the mean.
    `distribution(obs)` returns what `flightschool act` prints: the action probabilities (or
    the Gaussian means followed by the standard deviations) and V(s).
    """

    def __init__(self, path: str, seed: int = 0):
        self._policy = Policy(str(path), int(seed))
        desc = self._policy.describe()
        #: The world the policy was trained in.
        self.world: str = desc["env"]
        #: Values per observation.
        self.obs_dim: int = desc["obs_dim"]
        #: The action distribution: `bernoulli`, `categorical` or `gaussian`.
        self.kind: str = desc["kind"]
        #: The resolved training config (TOML).
        self.config: str = desc["config"]
        #: The checkpoint header's metadata.
        self.metadata: dict[str, str] = dict(desc["metadata"])
        spec = _Spec(
            {
                "env": desc["env"],
                "obs_dim": desc["obs_dim"],
                "reward_terms": [],
                "config": desc["config"],
                "action_space": desc["action_space"],
            }
        )
        self._kind = spec.action_kind
        #: The world's observation and action spaces (Gymnasium).
        self.observation_space = spec.observation_space
        self.action_space = spec.action_space

    def _batch(self, obs) -> tuple[np.ndarray, bool]:
        a = np.ascontiguousarray(obs, dtype=np.float32)
        single = a.ndim == 1
        a = a.reshape(1, -1) if single else a
        if a.ndim != 2 or a.shape[1] != self.obs_dim:
            raise ValueError(
                f"observations of shape {np.shape(obs)}: expected ({self.obs_dim},) or "
                f"(batch, {self.obs_dim})"
            )
        return a, single

    def act(self, obs, deterministic: bool = True):
        """Actions for raw observations (see the class description)."""
        batch, single = self._batch(obs)
        raw = self._policy.act(batch.tobytes(), bool(deterministic))
        actions = np.frombuffer(raw, dtype=np.float32)
        actions = actions.reshape(len(batch), -1)
        if self._kind == "multi_binary":
            actions = actions.astype(np.int8)
        elif self._kind == "discrete":
            actions = actions[:, 0].astype(np.int64)
        return actions[0] if single else actions

    __call__ = act

    def distribution(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """`(params, values)` for raw observations, as `flightschool act` prints them."""
        batch, single = self._batch(obs)
        params, values = self._policy.distribution(batch.tobytes())
        params = np.frombuffer(params, dtype=np.float32).reshape(len(batch), -1)
        values = np.frombuffer(values, dtype=np.float32)
        return (params[0], values[0]) if single else (params, values)

    def make_env(
        self, num_envs: int | None = None, *, evaluation: bool = True, **overrides: Any
    ) -> FlightschoolEnv | FlightschoolVectorEnv:
        """The world this policy trained in, configured as it was; `evaluation` (default)
        turns training-only curricula off, as `flightschool eval` does."""
        if num_envs is None:
            return FlightschoolEnv(config_text=self.config, evaluation=evaluation, **overrides)
        return FlightschoolVectorEnv(
            None, num_envs, config_text=self.config, evaluation=evaluation, **overrides
        )


def load_policy(path: str, seed: int = 0) -> LoadedPolicy:
    """Loads a flightschool checkpoint; `seed` seeds the sampling of stochastic actions.
    Truncated, corrupt or foreign files raise `ValueError` with one line saying which."""
    return LoadedPolicy(path, seed)
