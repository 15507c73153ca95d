"""`load_policy` runs a checkpoint exactly as `flightschool act` does."""

import json
import subprocess

import numpy as np
import pytest

import flightschool


def cli_act(binary, ckpt, obs, tmp_path):
    path = tmp_path / "obs.json"
    path.write_text(json.dumps(np.asarray(obs, dtype=np.float32).tolist()))
    out = subprocess.run([binary, "act", str(ckpt), "--obs", str(path)],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("kind", ["bernoulli", "gaussian", "categorical"])
def test_load_policy_matches_act(flightschool_bin, checkpoints, tmp_path, kind):
    policy = flightschool.load_policy(checkpoints[kind])
    assert policy.kind == kind
    env = policy.make_env()
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    rng = np.random.default_rng(1)
    obs = np.concatenate([obs, rng.uniform(-1.5, 1.5, size=(56, policy.obs_dim))]).astype(np.float32)
    want = cli_act(flightschool_bin, checkpoints[kind], obs, tmp_path)
    assert want["kind"] == kind
    params, values = policy.distribution(obs)
    key = "mean_then_std" if kind == "gaussian" else "probs"
    assert np.array_equal(params, np.asarray(want[key], dtype=np.float32))
    assert np.array_equal(values, np.asarray(want["value"], dtype=np.float32))
    # One observation gives that row.
    p0, v0 = policy.distribution(obs[0])
    # (one row against a batch of 64: the same maths, summed in another order)
    assert np.allclose(p0, params[0], rtol=1e-5, atol=1e-6)
    assert np.isclose(v0, values[0], rtol=1e-5, atol=1e-6)
    # Deterministic actions are the ones `eval` flies, in the world's action space.
    actions = policy.act(obs)
    if kind == "bernoulli":
        assert actions.dtype == np.int8
        assert np.array_equal(actions, (params > 0.5).astype(np.int8))
    elif kind == "categorical":
        assert actions.dtype == np.int64 and actions.shape == (64,)
        assert np.array_equal(actions, params.argmax(axis=1))
    else:
        width = policy.action_space.shape[0]
        assert actions.dtype == np.float32
        assert np.array_equal(actions, np.clip(params[:, :width], policy.action_space.low,
                                               policy.action_space.high))
    assert all(policy.action_space.contains(a) for a in actions)
    # Stochastic actions: inside the space, reproducible from the seed.
    a = flightschool.load_policy(checkpoints[kind], seed=5).act(obs, deterministic=False)
    b = flightschool.load_policy(checkpoints[kind], seed=5).act(obs, deterministic=False)
    assert np.array_equal(a, b) and all(policy.action_space.contains(x) for x in a)


def test_policy_flies_its_world(checkpoints):
    policy = flightschool.load_policy(checkpoints["bernoulli"])
    env = policy.make_env()
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            assert info["outcome"] in flightschool.OUTCOMES
            break
    else:
        pytest.fail("landing2d episodes end within 500 steps")
    vec = policy.make_env(num_envs=4)
    obs, _ = vec.reset(seed=0)
    obs, *_ = vec.step(policy.act(obs))
    assert obs.shape == (4, policy.obs_dim)


def test_bad_checkpoints(tmp_path, checkpoints):
    with pytest.raises(ValueError, match="nope.safetensors"):
        flightschool.load_policy(tmp_path / "nope.safetensors")
    cut = tmp_path / "cut.safetensors"
    cut.write_bytes(checkpoints["bernoulli"].read_bytes()[:100])
    with pytest.raises(ValueError, match="cut.safetensors") as e:
        flightschool.load_policy(cut)
    assert "\n" not in str(e.value)
    policy = flightschool.load_policy(checkpoints["bernoulli"])
    with pytest.raises(ValueError, match="expected"):
        policy.act(np.zeros((2, 7)))
