"""Policy.load(dir).act against trainer's own actor, and shoal.simulate against
`trainer simulate`."""

import json

import numpy as np
import pytest

import shoal
from conftest import ROOT, run


@pytest.mark.parametrize("approach", [1, 2])
def test_policy_actions_equal_trainers_recorded_actions(trainer, tmp_path, approach):
    src = ROOT / "policies" / f"approach{approach}"
    run(trainer, "export", "--run", src, "--out", tmp_path / "p", "--format", "onnx",
        "--parity", 500)
    index = json.loads((tmp_path / "p" / "parity" / "parity.json").read_text())
    policy = shoal.Policy.load(src)
    assert policy.steps > 0
    for role, info in index.items():
        rows, dim = info["rows"], info["obs_dim"]
        assert policy.role_dims[role] == dim
        obs = np.fromfile(tmp_path / "p" / "parity" / f"{role}.obs.f32", "<f4").reshape(rows, dim)
        want = np.fromfile(tmp_path / "p" / "parity" / f"{role}.act.f32", "<f4").reshape(rows, 2)
        got = policy.act(role, obs)
        assert got.shape == (rows, 2)
        np.testing.assert_allclose(got, want, atol=1e-6)
        np.testing.assert_allclose(policy.act(role, obs[0]), want[0], atol=1e-6)


def test_a_policy_flies_its_own_environment():
    policy = shoal.Policy.load(ROOT / "policies" / "approach1")
    cfg = policy.config_toml()
    path = ROOT / "target" / "py-policy-config.toml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(cfg)
    env = shoal.FormationVecEnv(config=path, num_envs=32, seed=4)
    obs, _ = env.reset()
    ended = reached = 0
    for _ in range(env.max_steps):
        obs, _, term, trunc, info = env.step(policy.act_all(env, obs))
        done = term | trunc
        ended += int(done.sum())
        reached += int(((info["events"] & 1) != 0)[done].sum())
    # The shipped approach-1 policy reaches the target in most episodes (94 % in trainer eval).
    assert ended >= 32 and reached / ended > 0.7, (reached, ended)


def test_bad_policy_input_is_a_value_error():
    with pytest.raises(ValueError, match="Policy.load"):
        shoal.Policy.load(ROOT / "nowhere")
    policy = shoal.Policy.load(ROOT / "policies" / "approach1")
    with pytest.raises(ValueError, match="expects"):
        policy.act("leader", np.zeros((3, 5), np.float32))
    with pytest.raises(ValueError, match="role"):
        policy.act("middle", np.zeros((3, 5), np.float32))


def test_simulate_equals_trainer_simulate(trainer, tmp_path):
    schedule = [(20.0, 10.0, 0.0), (40.0, 10.0, 15.0), (60.0, 6.0, -10.0)]
    actions = tmp_path / "a.csv"
    actions.write_text("t_end,x_prop,rudder_deg\n" + "".join(f"{a},{b},{c}\n" for a, b, c in schedule))
    for current in [(0.0, 0.0), (0.3, 45.0)]:
        cli = run(trainer, "simulate", "--actions", actions, "--dt", 0.1,
                  "--current", f"{current[0]},{current[1]}")
        want = np.loadtxt(cli.splitlines()[1:], delimiter=",", dtype=np.float64)
        got = shoal.simulate(schedule, dt=0.1, current=current)
        assert got.shape == want.shape == (601, 7)
        # The CLI prints with limited digits; the values are the same f32 states.
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="schedule"):
        shoal.simulate([(10.0, 50.0, 0.0)])
    with pytest.raises(ValueError, match="preset"):
        shoal.simulate(schedule, preset="other")
