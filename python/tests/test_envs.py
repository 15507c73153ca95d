"""The Gymnasium environments: the env checker on every world, step-for-step equality with the
Rust worlds (driven through `flightschool rollout`, the CLI's own `VecEnv`), and the vectorised
env's autoreset against Gymnasium's own `SyncVectorEnv`."""

import json
import subprocess
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import flightschool

# Each world, and the variants with another action space or reward.
VARIANTS = [(w, {}) for w in flightschool.WORLDS] + [
    ("landing2d", {"landing2d.actions": "continuous"}),
    ("landing2d", {"landing2d.reward": "notebook"}),
    ("targets2d", {"targets2d.actions": "continuous"}),
    ("waypoints3d", {"waypoints3d.vehicle": "tailsitter"}),
]
IDS = [w + "".join(f"-{v}" for v in o.values()) for w, o in VARIANTS]


@pytest.mark.parametrize("world,overrides", VARIANTS, ids=IDS)
def test_env_checker(world, overrides):
    """Gymnasium's `check_env`, its render check included (the env as made, and every declared
    render mode through the registered id's spec), with every warning it raises an error but
    the one about the unbounded observation space."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*Box observation space m.* value is -?infinity")
        registered = gym.make(f"flightschool/{world}-v0", **overrides)
        assert registered.unwrapped.spec is not None
        check_env(registered.unwrapped)
        # Made directly (no spec: the render check runs on the mode it was made with).
        warnings.filterwarnings("ignore", message=".*Not able to test alternative render modes")
        check_env(flightschool.make(world, render_mode="rgb_array", **overrides))
    a, _ = registered.reset(seed=5)
    b, _ = flightschool.make(world, **overrides).reset(seed=5)
    assert np.array_equal(a, b)


def test_spaces():
    assert isinstance(flightschool.make("landing2d").action_space, gym.spaces.MultiBinary)
    assert isinstance(flightschool.make("targets2d").action_space, gym.spaces.Discrete)
    box = flightschool.make("hover3d").action_space
    assert isinstance(box, gym.spaces.Box) and box.shape == (4,)
    assert np.all(box.low == -1) and np.all(box.high == 1)
    cont = flightschool.make("landing2d", **{"landing2d.actions": "continuous"}).action_space
    assert np.all(cont.low == 0) and np.all(cont.high == 1)
    env = flightschool.make("landing2d")
    assert env.observation_space.shape == (15,) and env.observation_space.dtype == np.float32
    vec = flightschool.make("hover3d", num_envs=3)
    assert vec.action_space.shape == (3, 4) and vec.observation_space.shape[0] == 3


def random_actions(space, steps, rng):
    """`steps` actions of `space` drawn from `rng`, including out-of-bounds Box values."""
    if isinstance(space, gym.spaces.MultiBinary):
        return rng.integers(0, 2, size=(steps, *space.shape)).astype(np.int8)
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(0, space.n, size=steps)
    if isinstance(space, gym.spaces.MultiDiscrete):  # a batch of Discrete
        return rng.integers(0, space.nvec, size=(steps, *space.shape))
    return rng.uniform(space.low - 0.2, space.high + 0.2, size=(steps, *space.shape)).astype(
        np.float32
    )


def rust_rollout(binary, tmp_path, world, overrides, num_envs, seed, actions):
    """The trajectory of the CLI's `VecEnv` for the same world, seed and actions."""
    path = tmp_path / "actions.json"
    flat = np.asarray(actions, dtype=np.float32).reshape(len(actions), -1)
    path.write_text(json.dumps(flat.tolist()))
    cmd = [binary, "rollout", "--env", world, "--num-envs", str(num_envs), "--seed", str(seed),
           "--actions", str(path)]
    for item in flightschool.override_strings(overrides):
        cmd += ["--set", item]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


STEPS = {"landing2d": 400, "targets2d": 400}


@pytest.mark.parametrize("num_envs", [1, 3])
@pytest.mark.parametrize("world,overrides", VARIANTS, ids=IDS)
def test_vector_env_matches_rust(flightschool_bin, tmp_path, world, overrides, num_envs):
    seed = 11 + num_envs
    steps = STEPS.get(world, 150)
    vec = flightschool.make(world, num_envs=num_envs, **overrides)
    actions = random_actions(vec.action_space, steps, np.random.default_rng(seed))
    rust = rust_rollout(flightschool_bin, tmp_path, world, overrides, num_envs, seed, actions)
    f32 = lambda x: np.asarray(x, dtype=np.float32)  # noqa: E731
    obs, info = vec.reset(seed=seed)
    assert info == {}
    assert np.array_equal(obs, f32(rust["reset_obs"]).reshape(obs.shape))
    episodes = 0
    for t, want in enumerate(rust["steps"]):
        obs, reward, terminated, truncated, info = vec.step(actions[t])
        assert obs.dtype == np.float32 and reward.dtype == np.float64
        assert np.array_equal(obs, f32(want["obs"]).reshape(obs.shape)), f"obs at step {t}"
        assert np.array_equal(reward.astype(np.float32), f32(want["reward"])), f"reward at step {t}"
        assert terminated.tolist() == want["terminated"] and truncated.tolist() == want["truncated"]
        done = terminated | truncated
        terms = f32(want["terms"])
        final_obs = f32(want["final_obs"]).reshape(obs.shape)
        for i in range(num_envs):
            src = info["final_info"] if done[i] else info
            got = [src["reward_terms"][name][i] for name in vec.reward_terms]
            assert np.array_equal(f32(got), terms[i]), f"reward terms at step {t}"
            assert np.isclose(sum(got), reward[i], atol=1e-4)
            if done[i]:
                episodes += 1
                assert np.array_equal(info["final_obs"][i], final_obs[i])
                assert info["final_info"]["outcome"][i] == (want["outcome"][i] or "timeout")
    assert episodes > 0, "the rollout should cross at least one episode boundary"


@pytest.mark.parametrize("world,overrides", VARIANTS, ids=IDS)
def test_single_env_matches_rust(flightschool_bin, tmp_path, world, overrides):
    """One `gymnasium.Env`, reset by hand after each episode, flies the one-world `VecEnv`'s
    episodes: `reset(seed=s)` then `reset()` draw the same episode seeds."""
    seed = 3
    steps = STEPS.get(world, 150)
    env = flightschool.make(world, **overrides)
    actions = random_actions(env.action_space, steps, np.random.default_rng(seed))
    rust = rust_rollout(flightschool_bin, tmp_path, world, overrides, 1, seed, actions)
    obs, _ = env.reset(seed=seed)
    assert np.array_equal(obs, np.float32(rust["reset_obs"]))
    ended = 0
    for t, want in enumerate(rust["steps"]):
        obs, reward, terminated, truncated, info = env.step(actions[t])
        assert np.float32(reward) == np.float32(want["reward"][0])
        assert (terminated, truncated) == (want["terminated"][0], want["truncated"][0])
        assert np.allclose(list(info["reward_terms"].values()), want["terms"][0], atol=0)
        if terminated or truncated:
            ended += 1
            assert np.array_equal(obs, np.float32(want["final_obs"]))
            assert info["outcome"] == (want["outcome"][0] or "timeout")
            assert isinstance(info["success"], bool) and isinstance(info["targets"], int)
            obs, _ = env.reset()
        assert np.array_equal(obs, np.float32(want["obs"])), f"obs at step {t}"
    assert ended > 0


def assert_same(a, b, where="info"):
    """Deep equality of infos: same keys, same array dtypes and values, masks included."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{where}: {a.keys()} != {b.keys()}"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, f"{where}: {a.dtype} vs {b}"
        assert a.shape == b.shape, where
        if a.dtype == object:
            for x, y in zip(a, b):
                assert_same(x, y, where)
        else:
            assert np.array_equal(a, b), where
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.parametrize("world", ["landing2d", "hover3d", "targets2d"])
def test_autoreset_matches_gymnasium_same_step(world):
    """Gymnasium's own SyncVectorEnv in SAME_STEP mode over our single env gives exactly what
    our vectorised env gives: observations, rewards, flags and the whole info layout
    (`final_obs`, `final_info`, masks)."""
    ours = flightschool.make(world, num_envs=1)
    theirs = SyncVectorEnv([lambda: flightschool.make(world)], autoreset_mode=AutoresetMode.SAME_STEP)
    assert ours.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert ours.single_action_space == theirs.single_action_space
    a, ia = ours.reset(seed=21)
    b, ib = theirs.reset(seed=21)
    assert np.array_equal(a, b) and ia == ib == {}
    actions = random_actions(ours.action_space, 300, np.random.default_rng(21))
    ends = 0
    for t, act in enumerate(actions):
        ra = ours.step(act)
        rb = theirs.step(act)
        for x, y, name in zip(ra[:4], rb[:4], ["obs", "reward", "terminated", "truncated"]):
            assert x.dtype == y.dtype and np.array_equal(x, y), f"{name} at step {t}"
        assert_same(ra[4], rb[4], f"info at step {t}")
        ends += int(ra[2][0] or ra[3][0])
    assert ends > 0


def test_vector_autoreset_semantics():
    """With several worlds: a world whose episode ends returns the next episode's first
    observation at once, its last one in final_obs; the others keep flying."""
    n = 4
    vec = flightschool.make("hover3d", num_envs=n)
    obs, _ = vec.reset(seed=9)
    vec.action_space.seed(9)
    seen_end = False
    for _ in range(200):
        obs, _, terminated, truncated, info = vec.step(vec.action_space.sample())
        done = terminated | truncated
        if not done.any():
            assert "final_obs" not in info and "final_info" not in info
            continue
        seen_end = True
        assert np.array_equal(info["_final_obs"], done)
        assert np.array_equal(info["_final_info"], done)
        for i in range(n):
            if done[i]:
                assert info["final_obs"][i] is not None
                assert not np.array_equal(info["final_obs"][i], obs[i])
                assert info["final_info"]["outcome"][i] in flightschool.OUTCOMES
            else:
                assert info["final_obs"][i] is None
                assert info["_reward_terms"][i]
    assert seen_end


def test_seeding():
    a = flightschool.make("landing2d", num_envs=4)
    b = flightschool.make("landing2d", num_envs=4)
    assert np.array_equal(a.reset(seed=1)[0], b.reset(seed=1)[0])
    assert not np.array_equal(a.reset(seed=1)[0], a.reset(seed=2)[0])
    # The worlds of one vector get different episodes.
    obs = a.reset(seed=1)[0]
    assert len({tuple(r) for r in obs}) == 4
    # Unseeded resets after a seeded one are reproducible too.
    s = flightschool.make("hover3d")
    s.reset(seed=4)
    x = s.reset()[0]
    s.reset(seed=4)
    assert np.array_equal(x, s.reset()[0])


def test_config_errors_are_one_line(tmp_path):
    with pytest.raises(ValueError, match="landing2d.rewrd"):
        flightschool.make("landing2d", **{"landing2d.rewrd": "seed"})
    with pytest.raises(ValueError, match="landing2d.max_steps"):
        flightschool.make("landing2d", num_envs=2, **{"landing2d.max_steps": -3})
    with pytest.raises(ValueError, match="env.name"):
        flightschool.make("landing3d")
    bad = tmp_path / "bad.toml"
    bad.write_text("[env\nname = 1\n")
    with pytest.raises(ValueError, match="bad.toml") as e:
        flightschool.make(config=str(bad))
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="expected 3 values"):
        flightschool.make("landing2d").step(np.zeros(5))
    with pytest.raises(ValueError, match="expected 2"):
        flightschool.make("landing2d", num_envs=2).step(np.zeros((2, 4)))


def test_config_file(tmp_path):
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    env = flightschool.make(config=str(root / "configs" / "hover3d-ppo.toml"))
    assert env.world == "hover3d"
    assert "air_start_fraction = 0.5" in env.config
    vec = flightschool.make("landing2d", num_envs=8, **{"landing2d.reward": "notebook"})
    assert 'reward = "notebook"' in vec.config


@pytest.mark.parametrize("world,overrides", VARIANTS, ids=IDS)
def test_render_follows_the_flight(world, overrides):
    """`render()` is an RGB image of the world now: it changes as the vehicle flies, and the
    vectorised env's image of a world is the single env's image of the same episode, across an
    episode end."""
    env = flightschool.make(world, render_mode="rgb_array", **overrides)
    vec = flightschool.make(world, num_envs=1, render_mode="rgb_array", **overrides)
    assert env.metadata["render_fps"] > 0 and "rgb_array" in env.metadata["render_modes"]
    with pytest.raises(RuntimeError, match="reset"):
        env.render()
    env.reset(seed=2)
    vec.reset(seed=2)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 3, "a scene, not a blank image"
    assert np.array_equal(vec.render()[0], first)
    actions = random_actions(env.action_space, STEPS.get(world, 150), np.random.default_rng(2))
    changed, looked, ended = 0, 0, 0
    before = first
    for t, action in enumerate(actions):
        _, _, terminated, truncated, _ = env.step(action)
        vec.step(action[None] if np.ndim(action) else np.array([action]))
        end = terminated or truncated
        if t % 5 and not end:
            continue
        image = env.render()
        looked += 1
        changed += int(not np.array_equal(image, before))
        if end:
            ended += 1
            env.reset()  # the vector env reset its world in the same step
            image = env.render()
        if t % 20 == 0 or end:
            assert np.array_equal(vec.render()[0], image), f"vector image at step {t}"
        before = image
    assert changed > looked // 2, "the image follows the vehicle"
    assert ended > 0
    assert flightschool.make(world, **overrides).render() is None
