"""Behaviour of the PettingZoo parallel env beyond PettingZoo's own tests."""

import numpy as np
import pettingzoo
import pytest

import marl
from marl.envs.cdpr import INFO_KEYS


def _flatten(obs, rewards, infos):
    """One step as plain lists, so that rollouts compare exactly with ==."""
    agents = sorted(obs)
    return (
        agents,
        [obs[a].tolist() for a in agents],
        rewards,
        [[_plain(infos[a][key]) for key in INFO_KEYS] for a in agents],
    )


def _plain(value):
    if isinstance(value, dict):  # the episode info
        return {k: _plain(v) for k, v in value.items()}
    return np.asarray(value).tolist()


def _rollout(env, seed, steps, action_seed=1):
    """Observations, rewards and infos of a seeded rollout with seeded random actions."""
    rng = np.random.default_rng(action_seed)
    obs, infos = env.reset(seed=seed)
    record = [_flatten(obs, {}, infos)]
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            record.append(_flatten(obs, {}, infos))
            continue
        noise = rng.uniform(-0.3, 0.3, size=(len(env.agents), 1)).astype(np.float32)
        obs, rewards, _, _, infos = env.step(dict(zip(env.agents, noise)))
        record.append(_flatten(obs, rewards, infos))
    return record


def _assert_same(a, b):
    assert len(a) == len(b)
    for step, (one, two) in enumerate(zip(a, b)):
        assert one == two, f"rollouts differ at step {step}"


@pytest.mark.parametrize("trajectory", ["random", "noisy_fixed", "insect"])
def test_same_seed_and_actions_give_identical_rollouts(robot_name, reward_mode, trajectory):
    make = lambda: marl.parallel_env(robot=robot_name, reward_mode=reward_mode, trajectory=trajectory)  # noqa: E731
    first = _rollout(make(), seed=7, steps=600)
    second = _rollout(make(), seed=7, steps=600)
    _assert_same(first, second)


def test_different_seeds_give_different_targets():
    a = _rollout(marl.parallel_env(), seed=1, steps=50)
    b = _rollout(marl.parallel_env(), seed=2, steps=50)
    target = INFO_KEYS.index("target_position")
    assert a[-1][3][0][target] != b[-1][3][0][target]


def test_reseeding_the_same_env_repeats_the_episode():
    env = marl.parallel_env(robot="cdpr8")
    first = _rollout(env, seed=3, steps=200)
    second = _rollout(env, seed=3, steps=200)
    _assert_same(first, second)


def test_agents_spaces_and_infos(robot_name):
    env = marl.parallel_env(robot=robot_name)
    n = env.robot.n_cables
    assert env.possible_agents == [f"cable_{k}" for k in range(n)]
    obs, infos = env.reset(seed=0)
    assert env.agents == env.possible_agents
    for agent in env.agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
        assert obs[agent].shape == (6,) and obs[agent].dtype == np.float32
        assert env.observation_space(agent).contains(obs[agent])
        assert tuple(infos[agent]) == INFO_KEYS
    dof = env.robot.dof
    info = infos["cable_0"]
    assert info["ee_position"].shape == (dof,)
    assert info["tracking_error"] == pytest.approx(0.0, abs=1e-12)  # starts on the target
    # At reset the robot hangs in static equilibrium: currents within the limits.
    currents = np.array([infos[a]["current"] for a in env.agents])
    lo, hi = env.robot.current_limits
    assert np.all(currents >= lo - 1e-9) and np.all(currents <= hi + 1e-9)
    _, rewards, terminations, truncations, infos2 = env.step({a: np.zeros(1, np.float32) for a in env.agents})
    assert set(rewards) == set(terminations) == set(truncations) == set(infos2) == set(env.possible_agents)
    for agent in env.possible_agents:
        assert tuple(infos2[agent]) == INFO_KEYS
        assert isinstance(rewards[agent], float)
    state = env.state()
    assert env.state_space.contains(state)
    assert state.shape == (5 * dof + n,)


def test_observation_layout_matches_infos():
    env = marl.parallel_env(robot="cdpr4", obs_noise=0.0)
    env.reset(seed=0)
    actions = {a: np.full(1, 0.05, np.float32) for a in env.agents}
    history = []
    for _ in range(5):
        obs, _, _, _, infos = env.step(actions)
        history.append(infos)
    scale = env.robot.length_scale
    lo, hi = env.robot.current_range
    norm = lambda length: (length / scale - 0.5) * 2  # noqa: E731
    for agent in env.agents:
        expected = [norm(history[t][agent]["cable_length"]) for t in (-4, -3, -2, -1)]
        expected.append(norm(history[-1][agent]["target_length"]))
        expected.append(((history[-1][agent]["current"] - lo) / (hi - lo) - 0.5) * 2)
        np.testing.assert_allclose(obs[agent], np.clip(expected, -1, 1), atol=1e-6)


def test_collaborative_reward_is_shared_and_individual_is_not():
    for mode, shared in (("collaborative", True), ("individual", False)):
        env = marl.parallel_env(robot="cdpr8", reward_mode=mode, trajectory="spiral")
        env.reset(seed=0)
        for _ in range(20):
            _, rewards, *_ = env.step({a: np.zeros(1, np.float32) for a in env.agents})
        values = np.array(list(rewards.values()))
        assert np.all(values <= 0.0) and np.all(values >= -20.0)
        assert (np.ptp(values) == 0.0) == shared


@pytest.mark.parametrize("reward_mode", ["collaborative", "individual"])
def test_action_change_term_prices_chatter(reward_mode):
    """reward.action_change alpha_5 adds alpha_5 x |a_t - a_t-1| / 2 to the weighted
    terms and to their normalising sum (docs/model.md §5; a_t-1 = 0 after a reset); 0 is
    the thesis's reward. A chattering command on two envs that differ only in alpha_5."""
    alpha_5 = 2.0
    plain = marl.parallel_env(robot="cdpr4", reward_mode=reward_mode)
    priced = marl.parallel_env(robot="cdpr4", reward_mode=reward_mode, reward={"action_change": alpha_5})
    cfg = plain.robot.config["reward"]
    scale, weights = cfg["scale"], sum(cfg["alpha"])
    agents = plain.possible_agents
    plain.reset(seed=3)
    priced.reset(seed=3)
    previous = np.zeros(len(agents))
    for t in range(30):
        action = np.array([0.08 * (-1) ** (t + k) for k in range(len(agents))])
        actions = {a: np.full(1, action[k], np.float32) for k, a in enumerate(agents)}
        _, r_plain, *_ = plain.step(actions)
        _, r_priced, *_ = priced.step(actions)
        change = np.abs(action.astype(np.float32) - previous) / 2
        previous = action.astype(np.float32)
        for k, a in enumerate(agents):
            terms = -r_plain[a] * weights / scale  # alpha_1 t_1 + ... + alpha_4 t_4
            t_5 = change.mean() if reward_mode == "collaborative" else change[k]
            expected = -scale * (terms + alpha_5 * t_5) / (weights + alpha_5)
            assert r_priced[a] == pytest.approx(expected, rel=1e-6, abs=1e-9), (t, a)
            assert r_priced[a] < r_plain[a] * weights / (weights + alpha_5)  # the chatter costs


@pytest.mark.parametrize("robot_name", ["cdpr4", "cdpr8"])
def test_pretension_term_prices_the_least_loaded_cables(robot_name):
    """reward.pretension alpha_6 adds alpha_6 x the mean current term of the n - dof
    least-loaded cables (collaborative reward, docs/model.md §5)."""
    alpha_6 = 1.5
    plain = marl.parallel_env(robot=robot_name)
    priced = marl.parallel_env(robot=robot_name, reward={"pretension": alpha_6})
    cfg = plain.robot.config["reward"]
    scale, weights = cfg["scale"], sum(cfg["alpha"])
    i_min, i_max = plain.robot.current_limits
    least = plain.robot.n_cables - plain.robot.dof
    plain.reset(seed=5)
    priced.reset(seed=5)
    for t in range(20):
        actions = {a: np.full(1, 0.05 * np.sin(t + k), np.float32) for k, a in enumerate(plain.agents)}
        _, r_plain, *_, infos = plain.step(actions)
        _, r_priced, *_ = priced.step(actions)
        terms = np.clip((np.array([infos[a]["current"] for a in plain.agents]) - i_min) / (i_max - i_min), 0, 1)
        t_6 = np.sort(terms)[:least].mean()
        for a in plain.agents:
            expected = -scale * (-r_plain[a] * weights / scale + alpha_6 * t_6) / (weights + alpha_6)
            assert r_priced[a] == pytest.approx(expected, rel=1e-9, abs=1e-12), (t, a)


def test_finite_trajectory_truncates_at_its_end():
    env = marl.parallel_env(robot="cdpr4", trajectory={"kind": "spiral", "j_max": 2}, max_cycles=10_000)
    assert env.episode_length == 160  # 2 turns of 80 steps
    env.reset(seed=0)
    steps = 0
    truncated = {}
    while env.agents:
        _, _, terminated, truncated, _ = env.step({a: np.zeros(1, np.float32) for a in env.agents})
        steps += 1
    assert steps == 160 and all(truncated.values())


def test_leaving_the_workspace_terminates_every_agent():
    env = marl.parallel_env(robot="cdpr4")
    env.reset(seed=0)
    # Reel in the two left cables, release the right ones: the EE is pulled out left.
    actions = {"cable_0": np.ones(1), "cable_3": np.ones(1), "cable_1": -np.ones(1), "cable_2": -np.ones(1)}
    for _ in range(2000):
        _, _, terminations, truncations, infos = env.step(actions)
        if not env.agents:
            break
    assert all(terminations.values()) and not any(truncations.values())
    assert infos["cable_0"]["ee_position"][0] < 0.0 or infos["cable_0"]["ee_position"][1] < 0.0


def test_trajectory_parameters_via_mapping_and_override_agree():
    a = marl.parallel_env(trajectory={"kind": "spiral", "j_max": 12})
    b = marl.parallel_env(trajectory="spiral", trajectories={"spiral": {"j_max": 12}})
    assert a.episode_length == b.episode_length == 12 * 80


def test_overrides_reach_the_robot():
    env = marl.parallel_env(robot="cdpr4", mass=1.45, dt=0.005, obs_noise=0.0)
    assert env.robot.mass == 1.45 and env.robot.dt == 0.005
    assert env.robot.config["observation"]["noise_std"] == 0.0


def test_robot_exposes_geometry_as_arrays(robot_name):
    robot = marl.Robot(robot_name)
    assert robot.anchors.shape == (robot.n_cables, robot.dof)
    assert robot.attachments.shape == (robot.n_cables, robot.dof)
    assert robot.workspace.shape == (2, robot.dof)
    assert robot.mass > 0 and robot.torque_constant == 0.123 and robot.drum_radius == 0.0178
    assert robot.current_limits == (0.3, 6.0) and robot.speed_limit == 50.0
    with pytest.raises(ValueError):
        robot.anchors[0, 0] = 1.0  # read-only


def test_robot_kinematics_round_trip(robot_name):
    robot = marl.Robot(robot_name)
    x = robot.start + 0.1
    lengths = robot.inverse_kinematics(x)
    np.testing.assert_allclose(robot.forward_kinematics(lengths), x, atol=1e-9)
    assert robot.jacobian(x).shape == (robot.n_cables, robot.dof)


def test_robot_yaml_round_trip(tmp_path):
    robot = marl.Robot("cdpr12", mass=2.0)
    path = tmp_path / "mine.yaml"
    path.write_text(robot.to_yaml())
    again = marl.Robot(path)
    assert again.mass == 2.0
    np.testing.assert_array_equal(again.anchors, robot.anchors)


def test_pettingzoo_registry_finds_the_env():
    env = pettingzoo.make("parallel", "marl/cdpr_v0", robot="cdpr12", max_cycles=50)
    assert isinstance(env, marl.CDPRParallelEnv)
    assert env.robot.n_cables == 12 and env.max_cycles == 50
    aec = pettingzoo.make("aec", "marl/cdpr_v0", robot="cdpr8")
    assert isinstance(aec, pettingzoo.AECEnv)


def test_one_shared_policy_runs_every_robot():
    """The point of the actuator-level design: the same per-cable function drives any robot."""
    policy = lambda obs: np.array([np.clip(20 * (obs[3] - obs[4]), -1, 1)], np.float32)  # noqa: E731
    for name in marl.shipped_robots():
        env = marl.parallel_env(robot=name, trajectory="spiral", max_cycles=200)
        obs, _ = env.reset(seed=0)
        while env.agents:
            obs, _, terminations, _, infos = env.step({a: policy(obs[a]) for a in env.agents})
        assert not any(terminations.values())
