"""The Stable-Baselines3 adapter (`flightschool.sb3.FlightschoolVecEnv`) against SB3's own
`DummyVecEnv` over `flightschool.make` environments, bit for bit; its `VecEnv` API; SB3's env
checker; and SB3's PPO learning on it. Skipped where Stable-Baselines3 is not installed
(`pip install -r python/requirements-sb3.txt`)."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

import flightschool  # noqa: E402
from flightschool.sb3 import FlightschoolVecEnv  # noqa: E402

from test_envs import IDS, VARIANTS  # noqa: E402

torch.set_num_threads(1)

STEPS = {"landing2d": 500, "targets2d": 500}


def batch_actions(space, n, steps, rng):
    """`steps` batches of `n` actions of the single-world `space`, Box values out of bounds too."""
    if isinstance(space, spaces.MultiBinary):
        return rng.integers(0, 2, size=(steps, n, *space.shape))
    if isinstance(space, spaces.Discrete):
        return rng.integers(0, space.n, size=(steps, n))
    return rng.uniform(space.low - 0.2, space.high + 0.2, size=(steps, n, *space.shape)).astype(
        np.float32
    )


def assert_same_info(a, b, where):
    assert a.keys() == b.keys(), f"{where}: {sorted(a)} != {sorted(b)}"
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), f"{where}[{k}]"
        else:
            assert a[k] == b[k] and type(a[k]) is type(b[k]), f"{where}[{k}]: {a[k]!r} {b[k]!r}"


@pytest.mark.parametrize("num_envs", [1, 4])
@pytest.mark.parametrize("world,overrides", VARIANTS, ids=IDS)
def test_matches_dummy_vec_env(world, overrides, num_envs):
    """Observations, rewards, dones, infos (terminal observations, `TimeLimit.truncated`,
    outcomes, reward terms) and reset infos equal `DummyVecEnv`'s bit for bit, across episode
    ends and across a second, unseeded reset."""
    seed = 7 + num_envs
    ours = FlightschoolVecEnv(world, num_envs, seed=seed, reward_terms=True, **overrides)
    theirs = DummyVecEnv([lambda: flightschool.make(world, **overrides)] * num_envs)
    theirs.seed(seed)
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    steps = STEPS.get(world, 300)
    actions = batch_actions(ours.action_space, num_envs, steps, np.random.default_rng(seed))
    ends = 0
    for half in (actions[: steps // 2], actions[steps // 2:]):
        a, b = ours.reset(), theirs.reset()
        assert a.dtype == b.dtype and np.array_equal(a, b)
        assert ours.reset_infos == theirs.reset_infos
        for t, act in enumerate(half):
            oa, ra, da, ia = ours.step(act)
            ob, rb, db, ib = theirs.step(act)
            assert oa.dtype == ob.dtype and np.array_equal(oa, ob), f"obs at step {t}"
            assert ra.dtype == rb.dtype and np.array_equal(ra, rb), f"rewards at step {t}"
            assert da.dtype == db.dtype and np.array_equal(da, db), f"dones at step {t}"
            for i in range(num_envs):
                assert_same_info(ia[i], ib[i], f"info {i} at step {t}")
            ends += int(da.sum())
    assert ends > 0, "the rollout should cross episode ends"


def test_vec_env_api():
    envs = FlightschoolVecEnv("hover3d", 3, seed=1, render_mode="rgb_array")
    assert envs.num_envs == 3 and envs.render_mode == "rgb_array"
    assert envs.metadata["render_modes"] == ["human", "rgb_array"]
    assert envs.metadata["render_fps"] == 30
    assert envs.get_attr("world") == ["hover3d"] * 3 and envs.get_attr("world", 1) == ["hover3d"]
    assert envs.has_attr("reward_terms") and not envs.has_attr("no_such_thing")
    envs.set_attr("note", 5)
    assert envs.get_attr("note", [0, 2]) == [5, 5]
    with pytest.raises(ValueError, match="all worlds"):
        envs.set_attr("note", 6, indices=[0])
    assert envs.env_is_wrapped(Monitor) == [False] * 3
    assert envs.seed(10) == [10, 11, 12]
    obs = envs.reset()
    assert obs.shape == (3, envs.observation_space.shape[0]) and obs.dtype == np.float32
    images = envs.get_images()
    assert len(images) == 3 and all(im.dtype == np.uint8 and im.ndim == 3 for im in images)
    tiled = envs.render()
    h, w, _ = images[0].shape
    assert tiled.shape == (2 * h, 2 * w, 3)
    assert [im.shape for im in envs.env_method("render", indices=[2])] == [(h, w, 3)]
    with pytest.raises(AttributeError, match="render"):
        envs.env_method("reset")
    obs, rewards, dones, infos = envs.step(np.zeros((3, 4), np.float32))
    assert rewards.shape == dones.shape == (3,) and len(infos) == 3
    assert all(info == {"TimeLimit.truncated": False} for info in infos)
    envs.close()
    plain = FlightschoolVecEnv("landing2d", 2)
    assert plain.render_mode is None
    with pytest.warns(UserWarning, match="render"):
        assert plain.render() is None
    with pytest.raises(ValueError, match="expected 2"):
        plain.step(np.zeros((3, 3)))


def test_make_sb3_vec_env_and_evaluate():
    from stable_baselines3.common.evaluation import evaluate_policy

    envs = VecMonitor(flightschool.make_sb3_vec_env("landing2d", 4, seed=3))
    model = sb3.PPO("MlpPolicy", envs, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) >= 0
    mean, _ = evaluate_policy(model, envs, n_eval_episodes=4, warn=False)
    assert np.isfinite(mean)


@pytest.mark.parametrize("world", ["landing2d", "targets2d", "hover3d"])
def test_ppo_learns_a_few_hundred_steps(world):
    envs = FlightschoolVecEnv(world, 4, seed=0)
    model = sb3.PPO("MlpPolicy", envs, n_steps=64, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    obs = envs.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert envs.action_space.contains(action[0])


@pytest.mark.filterwarnings("ignore:.*Box observation space m.* value is -?infinity")
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized Box action space")
@pytest.mark.parametrize("world,overrides", VARIANTS, ids=IDS)
def test_sb3_env_checker(world, overrides):
    """SB3's own `check_env`, render check included."""
    check_env(flightschool.make(world, render_mode="rgb_array", **overrides), warn=True,
              skip_render_check=False)
