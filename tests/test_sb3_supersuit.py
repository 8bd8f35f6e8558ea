"""PettingZoo's Stable-Baselines3 recipe on the cable robot (docs/scaling.md): SuperSuit
copies the parallel env with cloudpickle into a vector env of one agent per cable, in
this process (``num_cpus=0``) or in worker processes (``num_cpus=2``), and PPO learns
from it; SB3's own SubprocVecEnv ships a copied single-agent env to spawned workers."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import marl

ss = pytest.importorskip("supersuit")
sb3 = pytest.importorskip("stable_baselines3")


@pytest.mark.parametrize("num_cpus", [0, 2])
def test_pettingzoo_sb3_recipe_learns(num_cpus):
    # Not reset: each of SuperSuit's copies draws its own seed at its first reset.
    env = marl.parallel_env(robot="cdpr4", max_cycles=40)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=num_cpus, base_class="stable_baselines3")
    try:
        assert vec.num_envs == 2 * env.robot.n_cables
        # No seed=: SB3 would call the SuperSuit vector env's seed(), which it lacks.
        model = sb3.PPO("MlpPolicy", vec, n_steps=40, batch_size=80, n_epochs=1, device="cpu")
        model.learn(total_timesteps=300)
        # 2 copies x 4 cables x 40 steps per rollout: at least 300 transitions, two episodes' ends.
        assert model.num_timesteps >= 300
        observations = vec.reset()
        # The two copies run episodes of their own.
        copies = observations.reshape(2, env.robot.n_cables, -1)
        assert not np.array_equal(copies[0], copies[1])
        actions, _ = model.predict(observations, deterministic=True)
        assert actions.shape == (vec.num_envs, 1)
        assert np.isfinite(vec.step(actions)[1]).all()
    finally:
        vec.close()
    # SuperSuit copied the env: the original did not move.
    assert env.agents == []


def test_sb3_subproc_vec_env_ships_env_copies_to_spawned_workers():
    env = marl.single_agent_env(robot="cdpr4", max_cycles=30)
    env.reset(seed=3)
    # Each worker unpickles its own copy (SubprocVecEnv sends the functions with cloudpickle).
    vec = sb3.common.vec_env.SubprocVecEnv([lambda: copy.deepcopy(env)] * 2, start_method="spawn")
    try:
        model = sb3.PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1, device="cpu", seed=0)
        model.learn(total_timesteps=128)
        assert model.num_timesteps >= 128
    finally:
        vec.close()
