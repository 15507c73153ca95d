"""Stable-Baselines3's `VecEnv` over flightschool's Rust vectorised worlds.

    from stable_baselines3 import PPO
    from flightschool.sb3 import FlightschoolVecEnv
    envs = FlightschoolVecEnv("landing2d", num_envs=8, seed=1)
    PPO("MlpPolicy", envs, n_steps=256, batch_size=512).learn(100_000)

One call into Rust steps every world and resets the ones that ended; the results come back as
whole-batch arrays, and the infos are built in Python only for what SB3 reads. Importing this
module imports Stable-Baselines3 (and so torch); `import flightschool` does not.
"""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from ._core import VecWorld
from ._envs import _f32, _outcome, _Spec, override_strings
from ._render import Renderer


class FlightschoolVecEnv(VecEnv):
    """`num_envs` copies of a flightschool world as a Stable-Baselines3 `VecEnv`.

    The arguments are `flightschool.make`'s: the world `env_id`, `config` (a TOML file) or
    `config_text`, `evaluation` (training-only curricula off), `threads`, `render_mode`
    (`None` or `"rgb_array"`) and `section.key=value` overrides as keywords; `seed` seeds the
    first reset, as `VecEnv.seed(seed)` then `reset()` does.

    It is what SB3's `DummyVecEnv` over `num_envs` `flightschool.make(env_id)` environments is,
    step for step and bit for bit: world `i` draws its episode seeds from its own stream,
    restarted from `seed + i` by `seed(seed)` (from its own random start when never seeded),
    an episode that ends is reset in the same step, its last observation is in
    `infos[i]["terminal_observation"]` and `infos[i]["TimeLimit.truncated"]` says whether the
    time limit (not a real end) ended it. An episode's last info also holds `outcome`,
    `success` and `targets`; with `reward_terms=True` every info holds the named reward terms
    as `flightschool.make`'s envs give them (off by default: SB3 does not read them, and
    building them costs a dict per world per step). Episode returns and lengths for SB3's
    logger come from wrapping it in `VecMonitor`.

    The worlds share one config, so `get_attr`/`set_attr` read and write the adapter's own
    attributes (`set_attr` on all worlds at once); `env_method` supports `render` (world `i`'s
    image) and `env_is_wrapped` is `False` (no Gymnasium wrappers).
    """

    def __init__(
        self,
        env_id: str | None = None,
        num_envs: int = 8,
        *,
        seed: int | None = None,
        config: str | None = None,
        config_text: str | None = None,
        evaluation: bool = False,
        threads: int = 1,
        render_mode: str | None = None,
        reward_terms: bool = False,
        **overrides: Any,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self._vec = VecWorld(int(num_envs), env_id, config, config_text,
                             override_strings(overrides), evaluation, int(threads))
        spec = _Spec(self._vec.describe())
        self._spec = spec
        #: The world's name, reward term names and resolved config (TOML).
        self.world, self.reward_terms, self.config = spec.world, spec.reward_terms, spec.config
        self.render_mode = render_mode
        self._with_terms = bool(reward_terms)
        self._renderer: Renderer | None = None
        self._actions = b""
        super().__init__(int(num_envs), spec.observation_space, spec.action_space)
        if render_mode is not None:
            self.metadata["render_fps"] = self._render().fps
        if seed is not None:
            self.seed(seed)

    def reset(self) -> np.ndarray:
        """Starts every world's next episode (from the seeds `seed` set, once)."""
        seeds = [None if s is None else int(s) for s in self._seeds]
        obs = _f32(self._vec.reset_each(seeds), self.num_envs, -1)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keeps the actions (`num_envs` of them) for `step_wait`."""
        a = np.asarray(actions, dtype=np.float32)
        if a.size != self.num_envs * self._spec.action_width:
            raise ValueError(f"actions of shape {np.shape(actions)}: expected {self.num_envs} × "
                             f"{self._spec.action_width} values")
        self._actions = a.tobytes()

    def step_wait(self):
        """Steps every world in one call into Rust: `(obs, rewards, dones, infos)`."""
        obs, rewards, dones, terms, ended = self._vec.step_ends(self._actions)
        n = self.num_envs
        obs = np.frombuffer(obs, dtype=np.float32).reshape(n, -1)
        if self._with_terms:
            terms = np.frombuffer(terms, dtype=np.float32).reshape(n, -1).tolist()
            infos = [{"reward_terms": dict(zip(self.reward_terms, t)),
                      "TimeLimit.truncated": False} for t in terms]
        else:
            infos = [{"TimeLimit.truncated": False} for _ in range(n)]
        for i, time_limit, last, outcome, success, targets in ended:
            infos[i].update(outcome=_outcome(outcome), success=success, targets=targets,
                            terminal_observation=np.frombuffer(last, dtype=np.float32))
            infos[i]["TimeLimit.truncated"] = time_limit
        return obs, np.frombuffer(rewards, dtype=np.float32), np.frombuffer(dones, np.bool_), infos

    def close(self) -> None:
        """Nothing to release: the worlds go with the adapter."""

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """World `i`'s next reset restarts its stream of episode seeds from `seed + i`."""
        return super().seed(seed)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The adapter's attribute `attr_name`, once per world asked for."""
        value = getattr(self, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets the adapter's attribute (the worlds share it, so only for all of them)."""
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"set_attr({attr_name!r}): the worlds share their attributes; "
                             "set them for all worlds at once")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        """Calls a world's method for each world asked for; `render` is the one there is."""
        if method_name != "render":
            raise AttributeError(f"env_method({method_name!r}): the worlds have only `render`")
        return [self._frame(i) for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        """No world is wrapped by a Gymnasium wrapper."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Each world's image (`render_mode="rgb_array"`), for `render`'s tiling."""
        if self.render_mode != "rgb_array":
            warnings.warn(f"The render mode is {self.render_mode}, but get_images needs "
                          "render_mode='rgb_array'.")
            return [None for _ in range(self.num_envs)]
        return [self._frame(i) for i in range(self.num_envs)]

    def _render(self) -> Renderer:
        if self._renderer is None:
            self._renderer = Renderer(*self._vec.scene())
        return self._renderer

    def _frame(self, i: int) -> np.ndarray | None:
        return self._render().frame(self._vec.view(int(i))) if self.render_mode else None

