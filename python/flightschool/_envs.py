"""The Gymnasium classes over the Rust worlds: `FlightschoolEnv` (one world, reset by hand) and
`FlightschoolVectorEnv` (many worlds stepped in one call into Rust, reset automatically)."""

from __future__ import annotations

import json
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ._core import OUTCOMES, SingleWorld, VecWorld
from ._render import Renderer

#: The worlds, by the names configs and checkpoints use.
WORLDS = (
    "landing2d",
    "targets2d",
    "hover3d",
    "navigate3d",
    "mission3d",
    "waypoints3d",
    "track3d",
    "delivery3d",
)


def _toml_value(value: Any) -> str:
    """A Python value written as the TOML value `--set section.key=value` reads."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if v != v:
            return "nan"
        if v in (float("inf"), float("-inf")):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(
        f"config override value {value!r}: expected a bool, number, string or list"
    )


def override_strings(overrides: Mapping[str, Any]) -> list[str]:
    """`{"landing2d.reward": "seed"}` → `["landing2d.reward=\\"seed\\""]`, the `--set` form."""
    return [f"{key}={_toml_value(value)}" for key, value in overrides.items()]


class _Spec:
    """What both env classes read from the Rust side's description of a world."""

    def __init__(self, desc: dict):
        self.world: str = desc["env"]
        self.obs_dim: int = desc["obs_dim"]
        self.reward_terms: tuple[str, ...] = tuple(desc["reward_terms"])
        self.config: str = desc["config"]
        kind, n, low, high = desc["action_space"]
        self.action_kind: str = kind
        self.action_width: int = 1 if kind == "discrete" else n
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(self.obs_dim,), dtype=np.float32
        )
        if kind == "multi_binary":
            self.action_space: spaces.Space = spaces.MultiBinary(n)
        elif kind == "discrete":
            self.action_space = spaces.Discrete(n)
        else:
            self.action_space = spaces.Box(
                np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32
            )


def _f32(buf, *shape) -> np.ndarray:
    """A `float32` view (no copy) of bytes fresh from Rust, shaped `shape`."""
    return np.frombuffer(buf, dtype=np.float32).reshape(shape)


def _outcome(code: int) -> str:
    """An outcome code from Rust as its name (an episode that ended without one timed out)."""
    return OUTCOMES[code] if code >= 0 else "timeout"


def _render_mode(render_mode: str | None) -> str | None:
    """Checks a `render_mode`: `None` or `"rgb_array"`."""
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
    return render_mode


class FlightschoolEnv(gym.Env):
    """One flightschool world as a `gymnasium.Env`.

    `env_id` names the world (`landing2d`, `targets2d`, `hover3d`, `navigate3d`, `mission3d`,
    `waypoints3d`); `config` is a TOML config file (default: the one `flightschool train` embeds);
    every other keyword is a `section.key=value` override, as `--set` on the command line:
    `FlightschoolEnv("landing2d", **{"landing2d.reward": "seed"})`.

    Seeding: `reset(seed=s)` starts the stream of episode seeds at `s` and draws the first
    episode from it; each later `reset()` draws the next, exactly as a one-world Rust `VecEnv`
    seeded with `s` does. `terminated` marks a real end (landing, crash, leaving the arena),
    `truncated` the world's time limit. `info["reward_terms"]` holds the reward's named terms
    (they sum to the reward); the last step of an episode adds `outcome` (one of `OUTCOMES`),
    `success` and `targets` (targets reached, for the worlds that have them).

    `render_mode="rgb_array"`: `render()` returns an `(H, W, 3)` `uint8` image of the world now,
    drawn from what the replay viewer shows (`metadata["render_fps"]`: control steps per
    second).
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        env_id: str | None = None,
        *,
        config: str | None = None,
        config_text: str | None = None,
        evaluation: bool = False,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.render_mode = _render_mode(render_mode)
        self._world = SingleWorld(
            env_id, config, config_text, override_strings(overrides), evaluation
        )
        self._spec = _Spec(self._world.describe())
        self.world = self._spec.world
        self.reward_terms = self._spec.reward_terms
        self.config = self._spec.config
        self.observation_space = self._spec.observation_space
        self.action_space = self._spec.action_space
        self._renderer = Renderer(*self._world.scene())
        self.metadata = {**type(self).metadata, "render_fps": self._renderer.fps}
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._started = True
        return _f32(self._world.reset(seed), -1), {}

    def render(self):
        """The world now as an `(H, W, 3)` `uint8` image (`render_mode="rgb_array"`), else
        `None`."""
        if self.render_mode is None:
            return None
        if not self._started:
            raise RuntimeError("render: call reset() first")
        return self._renderer.frame(self._world.view())

    def _action(self, action) -> np.ndarray:
        spec = self._spec
        if spec.action_kind == "discrete":
            a = int(np.asarray(action).reshape(()))
            if not 0 <= a < spec.action_space.n:
                raise ValueError(f"action {a}: expected an integer in [0, {spec.action_space.n})")
            return np.array([a], dtype=np.float32)
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(-1)
        if a.shape[0] != spec.action_width:
            raise ValueError(
                f"action of shape {np.shape(action)}: expected {spec.action_width} values"
            )
        return a

    def step(self, action):
        obs, reward, terminated, truncated, terms, outcome, success, targets = self._world.step(
            self._action(action).tobytes()
        )
        obs = _f32(obs, -1)
        terms = _f32(terms, -1).tolist()
        info: dict[str, Any] = {"reward_terms": dict(zip(self.reward_terms, terms))}
        if terminated or truncated:
            info["outcome"] = _outcome(outcome)
            info["success"] = bool(success)
            info["targets"] = int(targets)
        return obs, float(reward), bool(terminated), bool(truncated), info


class FlightschoolVectorEnv(gym.vector.VectorEnv):
    """`num_envs` copies of a flightschool world as a `gymnasium.vector.VectorEnv`, stepped by
    one call into Rust that returns whole-batch numpy arrays.

    The arguments are `FlightschoolEnv`'s, plus `num_envs` and `threads` (worlds stepped on
    that many threads; 1 steps them on the calling thread, which is fastest for cheap worlds).

    Autoreset is Gymnasium's `AutoresetMode.SAME_STEP` (the rule flightschool's Rust `VecEnv`
    and Stable-Baselines3 use): when a world's episode ends in `step`, that world is reset at
    once, the returned observation is the next episode's first, and the episode's last
    observation and info are in `info["final_obs"]` and `info["final_info"]` (masks
    `info["_final_obs"]`, `info["_final_info"]`), laid out as Gymnasium's own `SyncVectorEnv`
    lays them out. Seeding: `reset(seed=s)` draws every episode seed, world by world, from one
    stream started at `s`, exactly as training's Rust `VecEnv` does.

    `render_mode="rgb_array"`: `render()` returns a tuple of every world's image (as
    `FlightschoolEnv.render` draws it).
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        env_id: str | None = None,
        num_envs: int = 8,
        *,
        config: str | None = None,
        config_text: str | None = None,
        evaluation: bool = False,
        threads: int = 1,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.render_mode = _render_mode(render_mode)
        self._vec = VecWorld(
            int(num_envs),
            env_id,
            config,
            config_text,
            override_strings(overrides),
            evaluation,
            int(threads),
        )
        self._spec = _Spec(self._vec.describe())
        self.num_envs = int(num_envs)
        self.world = self._spec.world
        self.reward_terms = self._spec.reward_terms
        self.config = self._spec.config
        self.single_observation_space = self._spec.observation_space
        self.single_action_space = self._spec.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._renderer = Renderer(*self._vec.scene())
        self.metadata = {**type(self).metadata, "render_fps": self._renderer.fps}
        self._started = False

    def render(self):
        """A tuple of every world's image now (`render_mode="rgb_array"`), else `None`."""
        if self.render_mode is None:
            return None
        if not self._started:
            raise RuntimeError("render: call reset() first")
        return tuple(self._renderer.frame(self._vec.view(i)) for i in range(self.num_envs))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(
                f"seed {seed!r}: expected one integer (every world's episode seeds are drawn "
                "from one stream started at it)"
            )
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        self._started = True
        return _f32(self._vec.reset(int(seed)), self.num_envs, -1), {}

    def _actions(self, actions) -> np.ndarray:
        spec = self._spec
        a = np.ascontiguousarray(actions, dtype=np.float32)
        if a.size != self.num_envs * spec.action_width:
            raise ValueError(
                f"actions of shape {np.shape(actions)}: expected {self.num_envs} × "
                f"{spec.action_width} values"
            )
        return a.reshape(self.num_envs, spec.action_width)

    def _terms(self, terms: np.ndarray, mask: np.ndarray) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        values = np.where(mask[:, None], terms, 0.0).astype(np.float64)
        for j, name in enumerate(self.reward_terms):
            out[name] = values[:, j]
            out[f"_{name}"] = mask.copy()
        return out

    def step(self, actions):
        raw = self._vec.step(self._actions(actions).tobytes())
        n = self.num_envs
        obs = _f32(raw[0], n, -1)
        rewards = np.frombuffer(raw[1], dtype=np.float32)
        terminated = np.frombuffer(raw[2], dtype=np.bool_)
        truncated = np.frombuffer(raw[3], dtype=np.bool_)
        terms = _f32(raw[4], n, len(self.reward_terms))
        outcomes = np.frombuffer(raw[5], dtype=np.int8)
        success = np.frombuffer(raw[6], dtype=np.bool_)
        targets = np.frombuffer(raw[7], dtype=np.uint32)
        final_obs = _f32(raw[8], n, -1)
        done = terminated | truncated
        running = ~done
        info: dict[str, Any] = {}
        if running.any():
            info["reward_terms"] = self._terms(terms, running)
            info["_reward_terms"] = running
        if done.any():
            ended = np.flatnonzero(done)
            last_obs = np.full(self.num_envs, None, dtype=object)
            names = np.full(self.num_envs, None, dtype=object)
            for i in ended:
                last_obs[i] = final_obs[i]
                names[i] = _outcome(int(outcomes[i]))
            info["final_obs"] = last_obs
            info["_final_obs"] = done.copy()
            info["final_info"] = {
                "reward_terms": self._terms(terms, done),
                "_reward_terms": done.copy(),
                "outcome": names,
                "_outcome": done.copy(),
                "success": success & done,
                "_success": done.copy(),
                "targets": np.where(done, targets, 0).astype(np.int64),
                "_targets": done.copy(),
            }
            info["_final_info"] = done.copy()
        return obs, rewards.astype(np.float64), terminated, truncated, info


def make(
    env_id: str | None = None,
    num_envs: int | None = None,
    *,
    config: str | None = None,
    threads: int = 1,
    render_mode: str | None = None,
    **overrides: Any,
) -> FlightschoolEnv | FlightschoolVectorEnv:
    """A flightschool world: a `FlightschoolEnv` (a `gymnasium.Env`), or with `num_envs` a
    `FlightschoolVectorEnv` of that many copies. `config` is a TOML config file (its
    `env.name` picks the world when `env_id` is omitted); every other keyword is a
    `section.key=value` override, as `--set`:
    `make("landing2d", num_envs=8, **{"landing2d.reward": "progress"})`. `render_mode` is
    `None` or `"rgb_array"`."""
    if env_id is None and config is None:
        raise ValueError(f"make: name a world ({', '.join(WORLDS)}) or a config file")
    if num_envs is None:
        return FlightschoolEnv(env_id, config=config, render_mode=render_mode, **overrides)
    return FlightschoolVectorEnv(env_id, num_envs, config=config, threads=threads,
                                 render_mode=render_mode, **overrides)


def make_vec(env_id: str | None = None, num_envs: int = 8, **kwargs: Any) -> FlightschoolVectorEnv:
    """`make(env_id, num_envs, ...)`, always vectorised."""
    return make(env_id, num_envs=num_envs, **kwargs)
