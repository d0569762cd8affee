"""FormationVecEnv: the Gymnasium VectorEnv contract, same-step autoreset, determinism under a
seed, and equality with `trainer rollout` on the same seed."""

import json

import gymnasium as gym
import numpy as np
import pytest

import shoal
from conftest import ROOT, run


def random_policy(env, step):
    return shoal.random_actions(env.seed_value, step, env.num_envs, env.nveh)


def test_spaces_follow_the_vector_env_contract():
    env = shoal.FormationVecEnv(num_envs=8, seed=3)
    assert isinstance(env, gym.vector.VectorEnv)
    assert env.vehicles == ["leader", "left", "right"]
    assert env.roles == [0, 1, 2]
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, info = env.reset()
    assert set(obs) == set(env.vehicles) and info == {}
    for name, space in env.single_observation_space.spaces.items():
        assert obs[name].shape == (8,) + space.shape and obs[name].dtype == np.float32
    assert env.observation_space.contains(obs)
    act = env.action_space.sample()
    obs, rew, term, trunc, info = env.step(act)
    assert rew.shape == (8, 3) and rew.dtype == np.float32
    assert term.shape == trunc.shape == (8,) and term.dtype == np.bool_
    assert set(info) >= {"final_obs", "_final_obs", "episode", "_episode", "events"}


def test_the_observation_space_is_per_role_with_its_own_length():
    paper = shoal.FormationVecEnv(num_envs=2, set={"observation": "paper"})
    ext = shoal.FormationVecEnv(num_envs=2, set={"observation": "extended"})
    for env in (paper, ext):
        shapes = {k: s.shape for k, s in env.single_observation_space.spaces.items()}
        assert shapes["left"] == shapes["right"]
    assert ext.single_observation_space["leader"].shape[0] > paper.single_observation_space["leader"].shape[0]


def test_five_vehicles_get_names_per_side():
    env = shoal.FormationVecEnv(config=ROOT / "configs" / "five_vehicles.toml", num_envs=2)
    assert env.nveh == 5
    assert env.vehicles == ["leader", "left", "right", "left2", "right2"]
    assert env.roles == [0, 1, 2, 1, 2]


def test_same_step_autoreset_keeps_terminated_and_truncated_apart():
    # A 5-decision time limit: every row is truncated at step 5, none terminated by it.
    env = shoal.FormationVecEnv(num_envs=16, seed=1, set={"env.max_steps": 5})
    obs, _ = env.reset()
    for k in range(1, 6):
        prev = obs
        obs, rew, term, trunc, info = env.step(np.zeros((16, 3, 2), np.float32))
    ended = info["_final_obs"]
    assert trunc.all() and not term.any() and ended.all()
    assert (info["episode"]["l"] == 5).all()
    # The returned observation is the new episode's first; final_obs is where the old one ended.
    for name in env.vehicles:
        assert not np.allclose(obs[name], info["final_obs"][name])
    # The next step continues the new episodes: nothing ends, final_obs equals obs.
    obs, rew, term, trunc, info = env.step(np.zeros((16, 3, 2), np.float32))
    assert not (term | trunc).any() and not info["_final_obs"].any()
    for name in env.vehicles:
        np.testing.assert_array_equal(obs[name], info["final_obs"][name])
    assert (info["episode"]["l"] == 0).all()


def test_a_collision_terminates_and_is_not_a_truncation():
    env = shoal.FormationVecEnv(num_envs=64, seed=2)
    env.reset()
    seen_term = False
    for k in range(1, 400):
        _, _, term, trunc, info = env.step(random_policy(env, k))
        assert not (term & trunc).any()
        if term.any():
            seen_term = True
            ev = info["events"][term]
            assert (ev & (1 | 2 | 4 | 8)).all()
    assert seen_term


def trajectory(env, steps, seed=None):
    obs, _ = env.reset(seed=seed)
    frames = [obs["leader"].copy()]
    for k in range(1, steps + 1):
        obs, rew, *_ = env.step(random_policy(env, k))
        frames.append(obs["left"].copy())
        frames.append(rew.copy())
    return frames


def test_the_same_seed_gives_the_same_episodes_and_another_seed_others():
    a = trajectory(shoal.FormationVecEnv(num_envs=32, seed=11), 50)
    b = trajectory(shoal.FormationVecEnv(num_envs=32, seed=11), 50)
    c = trajectory(shoal.FormationVecEnv(num_envs=32, seed=12), 50)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))
    # reset(seed=...) rebuilds the batch on that seed; the thread count does not matter.
    env = shoal.FormationVecEnv(num_envs=32, seed=99, threads=1)
    d = trajectory(env, 50, seed=11)
    for x, y in zip(a, d):
        np.testing.assert_array_equal(x, y)


def test_a_rollout_equals_trainer_rollout_on_the_same_seed(trainer):
    n, steps, seed = 64, 300, 5
    cli = json.loads(run(trainer, "rollout", "--envs", n, "--steps", steps, "--seed", seed,
                         "--threads", 1, "--json"))
    env = shoal.FormationVecEnv(num_envs=n, seed=seed)
    env.reset()
    episodes = reached = timeouts = length = 0
    returns = np.zeros(env.nveh)
    for k in range(1, steps + 1):
        _, _, term, trunc, info = env.step(random_policy(env, k))
        ended = term | trunc
        episodes += int(ended.sum())
        reached += int(((info["events"] & 1) != 0)[ended].sum())
        timeouts += int(((info["events"] & 16) != 0)[ended].sum())
        length += int(info["episode"]["l"][ended].sum())
        returns += info["episode"]["r"][ended].sum(axis=0)
    assert episodes == cli["episodes"] > 0
    assert reached == cli["reached"] and timeouts == cli["timeouts"]
    assert length / episodes == pytest.approx(cli["mean_length"], rel=1e-12)
    np.testing.assert_allclose(returns / episodes, cli["mean_return"], rtol=1e-5)


def test_bad_input_is_a_value_error_naming_the_key():
    with pytest.raises(ValueError, match="env.max_stepz"):
        shoal.FormationVecEnv(num_envs=2, set=["env.max_stepz=5"])
    with pytest.raises(ValueError, match="envs"):
        shoal.FormationVecEnv(num_envs=0)
    with pytest.raises(ValueError, match="nope.toml"):
        shoal.FormationVecEnv(config="nope.toml")
    env = shoal.FormationVecEnv(num_envs=4)
    env.reset()
    with pytest.raises(ValueError, match=r"expected shape \(4, 3, 2\)"):
        env.step(np.zeros((4, 2, 2), np.float32))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full((4, 3, 2), np.nan, np.float32))
    with pytest.raises(ValueError, match="no entry"):
        env.step({"leader": np.zeros((4, 2))})
