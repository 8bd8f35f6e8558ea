"""The conventional centralised env (thesis 5.2) for the single-agent baseline."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marl


def test_passes_gymnasium_check_env(robot_name):
    env = marl.single_agent_env(robot=robot_name)
    check_env(env, skip_render_check=True)


def test_spaces_depend_on_the_number_of_cables(robot_name):
    env = marl.single_agent_env(robot=robot_name)
    n, dof = env.robot.n_cables, env.robot.dof
    assert env.observation_space.shape == (4 * dof + n,)  # eq. 5.1: X_t, X_t-1, e_t, e_t-1, I_t
    assert env.action_space.shape == (n,)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["current"].shape == (n,)


def test_a_policy_sized_for_4_cables_cannot_drive_8():
    """What the report shows: the centralised policy does not transfer across robots."""
    four = marl.single_agent_env(robot="cdpr4")
    eight = marl.single_agent_env(robot="cdpr8")
    eight.reset(seed=0)
    assert four.observation_space.shape != eight.observation_space.shape
    with pytest.raises(ValueError, match=r"action must have shape \(8,\)"):
        eight.step(four.action_space.sample())


def test_matches_the_parallel_env_physics():
    single = marl.single_agent_env(robot="cdpr8", trajectory="spiral")
    parallel = marl.parallel_env(robot="cdpr8", trajectory="spiral")
    single.reset(seed=4)
    parallel.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(100):
        action = rng.uniform(-0.2, 0.2, size=8)
        _, reward, _, _, info = single.step(action)
        _, rewards, _, _, infos = parallel.step({f"cable_{k}": action[k : k + 1] for k in range(8)})
        np.testing.assert_array_equal(info["ee_position"], infos["cable_0"]["ee_position"])
        assert reward == rewards["cable_0"]


def test_rejects_non_finite_and_badly_typed_actions():
    env = marl.single_agent_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action of agent cable_2 is not finite"):
        env.step(np.array([0.0, 0.0, np.nan, 0.0]))
    with pytest.raises(TypeError, match=r"real numbers"):
        env.step(np.array(["a", "b", "c", "d"]))
