"""The native torchrl env: specs, transforms, collectors, seeding; and torchrl's own
PettingZoo wrapper around parallel_env, which users will try."""

import functools

import numpy as np
import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import PettingZooWrapper, TransformedEnv
from torchrl.envs.transforms import RewardSum
from torchrl.envs.utils import check_env_specs

import marl
from marl.envs.cdpr import INFO_KEYS, ROBOT_INFO_KEYS
from marl.torchrl import GROUP, CDPREnv


@pytest.mark.parametrize(
    ("robot", "kwargs"),
    [
        ("cdpr4", {}),
        ("cdpr12", {"return_state": True, "return_info": True}),
        ("cdpr8", {"trajectory": "spiral", "return_central_observation": True}),
    ],
)
def test_specs_pass_torchrl_checks(robot, kwargs):
    env = CDPREnv(robot=robot, num_envs=5, max_cycles=7, seed=0, **kwargs)
    n = env.n_cables
    assert env.batch_size == torch.Size([5])
    assert env.group_map == {GROUP: [f"cable_{k}" for k in range(n)]}
    assert env.observation_spec[GROUP, "observation"].shape == (5, n, 6)
    assert env.action_spec[GROUP, "action"].shape == (5, n, 1)
    assert env.reward_spec[GROUP, "reward"].shape == (5, n, 1)
    for key in ("done", "terminated", "truncated"):
        assert env.done_spec[GROUP, key].shape == (5, n, 1)
        assert env.done_spec[key].shape == (5, 1)
    # Long enough to cross an episode end (max_cycles=7) and its partial reset.
    check_env_specs(env, seed=0)
    rollout = env.rollout(20, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([5, 20])
    assert rollout["next", "truncated"].any()


def test_central_observation_is_the_single_agent_envs():
    """The centralised baseline trains on CDPREnv's "central_observation": per env, the
    observation and reward of marl.single_agent_env with the same seed and actions."""
    env = CDPREnv(robot="cdpr4", num_envs=3, seed=5, return_central_observation=True, reward_mode="collaborative")
    td = env.reset()
    singles = [marl.single_agent_env(robot="cdpr4") for _ in range(3)]
    firsts = [s.reset(seed=marl.env_seed(5, i))[0] for i, s in enumerate(singles)]
    np.testing.assert_array_equal(td["central_observation"].numpy(), np.stack(firsts))
    rng = np.random.default_rng(0)
    for _ in range(5):
        actions = rng.uniform(-0.05, 0.1, size=(3, 4)).astype(np.float32)
        td["cable", "action"] = torch.from_numpy(actions).unsqueeze(-1)
        td = env.step(td)
        for i, single in enumerate(singles):
            observation, reward, *_ = single.step(actions[i])
            np.testing.assert_array_equal(td["next", "central_observation"][i].numpy(), observation)
            assert td["next", "cable", "reward"][i, 0, 0].item() == pytest.approx(reward, rel=1e-6)
        td = td["next"]


def test_reward_sum_accumulates_per_cable_and_resets():
    env = TransformedEnv(
        CDPREnv(robot="cdpr4", num_envs=3, max_cycles=10, seed=1),
        RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]),
    )
    rollout = env.rollout(25, break_when_any_done=False)
    reward = rollout["next", GROUP, "reward"]
    total = rollout["next", GROUP, "episode_reward"]
    assert total.shape == reward.shape == (3, 25, 4, 1)
    # Episodes of 10 steps: the sum runs over steps 0-9, then restarts at step 10.
    torch.testing.assert_close(total[:, 9], reward[:, :10].sum(1))
    torch.testing.assert_close(total[:, 19], reward[:, 10:20].sum(1))
    assert (reward <= 0).all()


def _assert_infos_match(info, infos):
    """torchrl's ("cable", "info") equals the numpy batch's infos as float32, robot-wide
    values repeated for every cable."""
    for key in INFO_KEYS:
        expected = torch.from_numpy(np.asarray(infos[key], dtype=np.float32))
        if key in ROBOT_INFO_KEYS:
            expected = expected.unsqueeze(1).expand(info[key].shape)
        torch.testing.assert_close(info[key], expected, equal_nan=True, msg=key)


def test_matches_the_numpy_batch():
    """The torchrl env is a view of the numpy batch: same seed and actions, same numbers,
    infos included (the checks among them)."""
    env = CDPREnv(robot="cdpr8_crossed", num_envs=4, seed=9, return_info=True)
    batch = marl.make_batch(robot="cdpr8_crossed", num_envs=4, seed=9)
    td = env.reset()
    obs, infos = batch.reset()
    torch.testing.assert_close(td[GROUP, "observation"], torch.from_numpy(obs.copy()))
    assert set(td[GROUP, "info"].keys()) == set(INFO_KEYS)
    _assert_infos_match(td[GROUP, "info"], infos)
    generator = torch.Generator().manual_seed(0)
    for _ in range(5):
        action = torch.rand(4, 8, 1, generator=generator) * 0.4 - 0.2
        td = env.step(td.set((GROUP, "action"), action))
        obs, rewards, terminated, _, infos = batch.step(action.numpy())
        torch.testing.assert_close(td["next", GROUP, "observation"], torch.from_numpy(obs.copy()))
        torch.testing.assert_close(td["next", GROUP, "reward"], torch.from_numpy(rewards[..., None].astype(np.float32)))
        assert td["next", "terminated"].squeeze(-1).tolist() == terminated[:, 0].tolist()
        _assert_infos_match(td["next", GROUP, "info"], infos)
        td = td["next"].clone()


def test_set_seed_makes_rollouts_reproducible():
    def run(seed):
        env = CDPREnv(robot="cdpr4", num_envs=6, max_cycles=15)
        env.set_seed(seed)
        torch.manual_seed(0)  # the random policy draws from torch's RNG
        return env.rollout(40, break_when_any_done=False)

    first, second, other = run(3), run(3), run(4)
    assert (first == second).all()
    assert not torch.equal(first["next", "cable", "observation"], other["next", "cable", "observation"])


def test_collector_in_one_process():
    collector = Collector(
        functools.partial(CDPREnv, robot="cdpr4", num_envs=8, max_cycles=12, seed=0),
        policy=None,
        frames_per_batch=8 * 20,
        total_frames=8 * 20 * 3,
    )
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 3
    for data in batches:
        assert data[GROUP, "observation"].shape == (8, 20, 4, 6)
    # Ended episodes were reset by the collector: steps keep coming with fresh episodes.
    assert all(data["next", "truncated"].any() for data in batches)


def test_collector_with_two_processes():
    collector = Collector(
        functools.partial(CDPREnv, robot="cdpr4", num_envs=4, max_cycles=10, num_threads=1),
        policy=None,
        num_collectors=2,
        sync=True,
        frames_per_batch=2 * 4 * 10,
        total_frames=2 * 4 * 10 * 2,
    )
    collector.set_seed(0)
    batches = [data for data in collector]
    collector.shutdown()
    assert len(batches) == 2
    for data in batches:
        assert data.numel() == 80
        assert data[GROUP, "observation"].shape[-2:] == (4, 6)
        assert data["next", "truncated"].any()


def test_step_rejects_nan_actions_naming_the_env_and_cable():
    env = CDPREnv(robot="cdpr4", num_envs=2, seed=0)
    td = env.reset()
    action = torch.zeros(2, 4, 1)
    action[1, 3] = float("nan")
    with pytest.raises(ValueError, match=r"env 1, agent cable_3 is not finite"):
        env.step(td.set((GROUP, "action"), action))


def test_device_argument_is_honoured_on_cpu():
    env = CDPREnv(robot="cdpr4", num_envs=2, device="cpu", seed=0)
    td = env.rand_step(env.reset())
    assert td.device == torch.device("cpu")
    assert td["next", GROUP, "reward"].dtype == torch.float32


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version")
def test_torchrl_pettingzoo_wrapper_runs_parallel_env():
    wrapped = PettingZooWrapper(env=marl.parallel_env(robot="cdpr4", max_cycles=15), seed=0)
    assert wrapped.group_map == {GROUP: [f"cable_{k}" for k in range(4)]}
    native = CDPREnv(robot="cdpr4", num_envs=1, seed=0)
    # The same keys and per-env shapes as the native env, so policies carry over.
    for key in [(GROUP, "observation")]:
        assert wrapped.observation_spec[key].shape == native.observation_spec[key].shape[1:]
    assert wrapped.action_spec[GROUP, "action"].shape == native.action_spec[GROUP, "action"].shape[1:]
    assert wrapped.reward_spec[GROUP, "reward"].shape == native.reward_spec[GROUP, "reward"].shape[1:]
    rollout = wrapped.rollout(40, break_when_any_done=False)
    assert rollout["next", GROUP, "observation"].shape == (40, 4, 6)
    assert rollout["next", "done"].sum() == 2  # episodes of 15 steps
