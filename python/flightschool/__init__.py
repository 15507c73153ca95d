"""flightschool's worlds as Gymnasium environments, and its trained policies on numpy arrays.

    import flightschool
    env = flightschool.make("landing2d")                    # a gymnasium.Env
    envs = flightschool.make("landing2d", num_envs=8)       # a gymnasium.vector.VectorEnv
    envs = flightschool.make_sb3_vec_env("landing2d", 8)    # a Stable-Baselines3 VecEnv
    env = flightschool.make("hover3d", render_mode="rgb_array")   # env.render(): an image
    env = flightschool.make("landing2d", **{"landing2d.reward": "seed"})   # like --set
    policy = flightschool.load_policy("checkpoints/landing2d-ppo-s1/final.safetensors")
    action = policy.act(obs)

Every world is the Rust one, stepped in Rust: the same configuration keys and defaults as the
command line, the same seeding, the same terminated/truncated split and the same autoreset rule.
"""

from ._core import OUTCOMES
from ._envs import (
    WORLDS,
    FlightschoolEnv,
    FlightschoolVectorEnv,
    make,
    make_vec,
    override_strings,
)
from ._policy import LoadedPolicy, load_policy

__all__ = [
    "OUTCOMES",
    "WORLDS",
    "FlightschoolEnv",
    "FlightschoolVectorEnv",
    "LoadedPolicy",
    "load_policy",
    "make",
    "make_sb3_vec_env",
    "make_vec",
    "override_strings",
]


def make_sb3_vec_env(env_id=None, num_envs=8, **kwargs):
    """`flightschool.sb3.FlightschoolVecEnv(env_id, num_envs, **kwargs)`, a Stable-Baselines3
    `VecEnv` over the Rust vectorised worlds. Imports Stable-Baselines3 (and torch) only when
    called: the package itself never needs them."""
    from .sb3 import FlightschoolVecEnv

    return FlightschoolVecEnv(env_id, num_envs, **kwargs)


def _register():
    """Registers every world with Gymnasium as `flightschool/<world>-v0`."""
    import gymnasium

    for world in WORLDS:
        env_id = f"flightschool/{world}-v0"
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="flightschool._envs:FlightschoolEnv",
            vector_entry_point="flightschool._envs:FlightschoolVectorEnv",
            kwargs={"env_id": world},
            disable_env_checker=False,
        )


_register()
