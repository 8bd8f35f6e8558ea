"""Pickling and copying every env API (docs/scaling.md): a copy taken mid-episode by
pickle, cloudpickle or ``copy.deepcopy`` continues bit-identically to the original given
the same actions, through resets with and without a seed; a copy is independent of its
original; state bytes of another env, version or damaged ones are refused."""

from __future__ import annotations

import copy
import functools
import os
import pickle
import shutil
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
import torch
from torchrl.envs import ParallelEnv

import marl
from marl.torchrl import CDPREnv

ROOT = Path(__file__).resolve().parents[1]

#: Every RNG stream at work: per-episode physical and sensor draws, observation noise,
#: the pose-estimate error, random targets.
NOISY = {
    "observation": {"noise_std": 0.002, "noise_truncation": 0.004},
    "randomize": {
        "mass": [0.8, 1.2],
        "observation_noise": [0.001, 0.003],
        "pose_error": [0.0, 0.005],
        "anchor_error": 0.005,
        "torque_constant_scale": [0.9, 1.1],
    },
}

COPIERS = {
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "cloudpickle": lambda env: cloudpickle.loads(cloudpickle.dumps(env)),
    "deepcopy": copy.deepcopy,
}


def assert_identical(a, b, where=""):
    """``a`` and ``b`` hold the same values bit for bit (NaN included), with the same
    types, keys and key order."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), where
        for key in a:
            assert_identical(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_identical(x, y, f"{where}[{i}]")
    elif isinstance(a, (np.ndarray, np.generic, float, bool, int)):
        x, y = np.asarray(a), np.asarray(b)
        assert type(a) is type(b) and x.dtype == y.dtype and x.shape == y.shape, where
        assert x.tobytes() == y.tobytes(), f"{where}: {a!r} != {b!r}"
    elif isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.numpy().tobytes() == b.numpy().tobytes(), where
    else:
        assert a == b, where


# -- PettingZoo parallel ------------------------------------------------------------


def parallel_run(env, steps, rng, copies=()):
    """Step ``env`` (and ``copies``, with the same actions) ``steps`` times, resetting
    ended episodes alternately with and without a seed; every copy's results must be
    ``env``'s."""
    for step in range(steps):
        if not env.agents:
            seed = int(rng.integers(2**32)) if step % 2 else None
            results = [e.reset(seed=seed) for e in (env, *copies)]
        else:
            actions = {a: rng.uniform(-1, 1, size=1).astype(np.float32) for a in env.agents}
            results = [e.step(actions) for e in (env, *copies)]
        for result, e in zip(results[1:], copies):
            assert_identical(results[0], result, f"step {step}")
            assert_identical(env.state(), e.state(), f"state at step {step}")


def mid_episode_parallel(robot="cdpr4", **kwargs):
    env = marl.parallel_env(robot=robot, max_cycles=25, **NOISY, **kwargs)
    rng = np.random.default_rng(1)
    env.reset(seed=4)
    parallel_run(env, int(rng.integers(40, 60)), rng)
    if not env.agents:
        env.reset()
    parallel_run(env, 3, rng)  # mid-episode, not at its first observation
    return env, rng


@pytest.mark.parametrize("how", COPIERS)
@pytest.mark.parametrize(("robot", "overrides"), [("cdpr4", {}), ("cdpr8", {"dynamics": "elastic"})])
def test_parallel_env_copy_continues_bit_identically(how, robot, overrides):
    env, rng = mid_episode_parallel(robot, **overrides)
    twin = COPIERS[how](env)
    assert twin is not env and twin._core is not env._core
    assert twin.agents == env.agents and twin.agents
    parallel_run(env, 80, rng, copies=[twin])


def test_a_copy_is_independent_of_its_original():
    env, _ = mid_episode_parallel()
    moved, kept = copy.deepcopy(env), pickle.loads(pickle.dumps(env))
    state = env.state()
    parallel_run(moved, 10, np.random.default_rng(99))
    assert_identical(env.state(), state)
    # The original and the untouched copy still step alike, unlike the moved copy.
    actions = {a: np.array([0.5], np.float32) for a in env.agents}
    assert_identical(env.step(actions), kept.step(actions))
    assert not np.array_equal(moved.state(), env.state())


def test_a_copy_keeps_the_spaces_rng_and_the_episode_flags():
    env = marl.parallel_env(max_cycles=3)
    env.reset(seed=1)
    env.action_space("cable_0").seed(7)
    for _ in range(3):
        env.step({a: np.zeros(1, np.float32) for a in env.agents})
    twin = pickle.loads(pickle.dumps(env))
    assert twin.agents == [] and twin._episode_over
    with pytest.raises(marl.EnvStateError, match="the episode has ended"):
        twin.step({})
    assert_identical(env.action_space("cable_0").sample(), twin.action_space("cable_0").sample())


def test_copies_of_a_never_reset_env_draw_their_own_seeds():
    """As with gymnasium envs: until its first reset an env has no seed, and each copy
    draws its own (SuperSuit copies the env it is given; docs/scaling.md)."""
    envs = [marl.parallel_env(max_cycles=50, **NOISY)]
    envs += [COPIERS[how](envs[0]) for how in COPIERS]
    actions = {a: np.zeros(1, np.float32) for a in envs[0].possible_agents}
    for env in envs:
        env.reset()
        for _ in range(20):
            env.step(actions)
    states = {env.state().tobytes() for env in envs}
    assert len(states) == len(envs)
    batches = [marl.make_batch(num_envs=2, max_cycles=50, **NOISY)]
    batches.append(copy.deepcopy(batches[0]))
    first = [b.reset()[0].copy() for b in batches]
    assert not np.array_equal(*first)
    # A seed given to the constructor is the env's: copies share it.
    seeded = marl.make_batch(num_envs=2, seed=5, **NOISY)
    twin = copy.deepcopy(seeded)
    assert_identical(seeded.reset()[0].copy(), twin.reset()[0].copy())


# -- PettingZoo AEC -----------------------------------------------------------------


@pytest.mark.parametrize("how", COPIERS)
def test_aec_env_copy_continues_bit_identically(how):
    env = marl.env(robot="cdpr4", max_cycles=15, **NOISY)
    env.reset(seed=2)
    rng = np.random.default_rng(3)

    def run(envs, turns):
        for turn in range(turns):
            results = [e.last() for e in envs]
            for result in results[1:]:
                assert_identical(results[0], result, f"turn {turn}")
            first = envs[0]
            assert all(e.agent_selection == first.agent_selection for e in envs)
            if first.terminations[first.agent_selection] or first.truncations[first.agent_selection]:
                if all(first.terminations[a] or first.truncations[a] for a in first.agents):
                    seed = int(rng.integers(2**32)) if turn % 2 else None
                    for e in envs:
                        e.reset(seed=seed)
                    continue
                action = None
            else:
                action = rng.uniform(-1, 1, size=1).astype(np.float32)
            for e in envs:
                e.step(action)

    run([env], 4 * 23 + 2)  # mid-episode and mid-cycle (two cables have acted)
    twin = COPIERS[how](env)
    run([env, twin], 4 * 40)


# -- gymnasium ----------------------------------------------------------------------


@pytest.mark.parametrize("how", COPIERS)
def test_single_agent_env_copy_continues_bit_identically(how):
    env = marl.single_agent_env(robot="cdpr12", max_cycles=20, **NOISY)
    rng = np.random.default_rng(5)
    env.reset(seed=6)
    done = False

    def run(envs, steps):
        nonlocal done
        for step in range(steps):
            if done:
                seed = int(rng.integers(2**32)) if step % 2 else None
                results = [e.reset(seed=seed) for e in envs]
            else:
                action = rng.uniform(-1, 1, size=envs[0].action_space.shape)
                results = [e.step(action) for e in envs]
            done = len(results[0]) == 5 and (results[0][2] or results[0][3])
            for result in results[1:]:
                assert_identical(results[0], result, f"step {step}")

    run([env], 27)
    twin = COPIERS[how](env)
    assert_identical(env.np_random.random(), twin.np_random.random())
    run([env, twin], 60)


# -- numpy batch --------------------------------------------------------------------


def batch_run(batch, steps, rng, copies=()):
    """Step the batches with the same actions, resetting ended envs (with a mask) where
    they do not reset themselves; every copy's results must be ``batch``'s (compared
    before the next step overwrites the views)."""
    for step in range(steps):
        batches = (batch, *copies)
        if not batch.auto_reset and (ended := batch._buffers["terminated"] | batch._buffers["truncated"]).any():
            seed = int(rng.integers(2**32)) if step % 2 else None
            results = [b.reset(seed, env_mask=ended.copy()) for b in batches]
        elif step % 37 == 36:
            results = [b.reset(int(step)) for b in batches]
        else:
            actions = rng.uniform(-1, 1, size=(batch.num_envs, batch.n_cables)).astype(np.float32)
            results = [b.step(actions) for b in batches]
        for result, b in zip(results[1:], copies):
            assert_identical(results[0], result, f"step {step}")
            assert_identical(batch.episode_steps, b.episode_steps)


@pytest.mark.parametrize("how", COPIERS)
@pytest.mark.parametrize("auto_reset", [True, False])
def test_batch_copy_continues_bit_identically(how, auto_reset):
    batch = marl.make_batch(num_envs=6, max_cycles=12, seed=8, auto_reset=auto_reset, **NOISY)
    rng = np.random.default_rng(9)
    batch.reset()
    batch_run(batch, 29, rng)
    twin = COPIERS[how](batch)
    assert twin.num_envs == batch.num_envs and twin.auto_reset == auto_reset
    # The copy's arrays view its own buffers.
    assert not np.shares_memory(twin._buffers["observation"], batch._buffers["observation"])
    batch_run(batch, 60, rng, copies=[twin])


# -- torchrl ------------------------------------------------------------------------


def torchrl_run(env, td, steps, generator, copies=()):
    """Step ``env`` (and ``copies``, each with its own tensordict) with the same actions,
    resetting ended envs the way torchrl's collectors do; returns the tensordicts."""
    tds = [td, *(c.reset() if t is None else t for c, t in copies)]
    envs = [env, *(c for c, _ in copies)]
    for step in range(steps):
        action = torch.rand(env.action_spec[("cable", "action")].shape, generator=generator) * 2 - 1
        outs = []
        for e, t in zip(envs, tds):
            t = t.clone()
            t.set(("cable", "action"), action)
            outs.append(e.step_and_maybe_reset(t))
        for (out, nxt), (first, first_next) in zip(outs[1:], [outs[0]] * len(copies)):
            for key in first.keys(True, True):
                assert_identical(first[key], out[key], f"step {step}: {key}")
            for key in first_next.keys(True, True):
                assert_identical(first_next[key], nxt[key], f"step {step}: next {key}")
        tds = [nxt for _, nxt in outs]
    return tds


@pytest.mark.parametrize("how", COPIERS)
def test_torchrl_env_copy_continues_bit_identically(how):
    env = CDPREnv(num_envs=4, max_cycles=10, seed=1, return_info=True, return_state=True, **NOISY)
    generator = torch.Generator().manual_seed(0)
    (td,) = torchrl_run(env, env.reset(), 17, generator)
    twin = COPIERS[how](env)
    assert twin.batch_size == env.batch_size and twin.observation_spec == env.observation_spec
    torchrl_run(env, td, 30, generator, copies=[(twin, td.clone())])
    # A seed waiting for the next reset is copied too.
    env.set_seed(123)
    twin = COPIERS[how](env)
    assert_identical(env.reset()["cable", "observation"], twin.reset()["cable", "observation"])


def test_torchrl_env_leaves_nn_module_state_alone():
    # EnvCreator (ParallelEnv given a lambda) reads state_dict(): the env's views of the
    # core's buffers must not take the place of nn.Module's registry of tensors.
    assert dict(CDPREnv(num_envs=2).state_dict()) == {}


def test_torchrl_parallel_env_runs_copies_shipped_to_spawned_workers():
    env = CDPREnv(num_envs=3, max_cycles=10, seed=4, **NOISY)
    env.reset()
    expected = copy.deepcopy(env).reset()["cable", "observation"]
    workers = ParallelEnv(2, functools.partial(copy.deepcopy, env), mp_start_method="spawn")
    try:
        first = workers.reset()
        for worker in range(2):  # each worker's copy continues from the original's state
            assert_identical(first[worker]["cable", "observation"], expected)
        rollout = workers.rollout(12, break_when_any_done=False)
        assert rollout.batch_size == (2, 3, 12)
    finally:
        workers.close()


# -- the core objects and bad state -------------------------------------------------


def test_core_objects_pickle_with_their_state():
    robot = marl._core.Robot("cdpr4", {"mass": 1.3})
    copied = pickle.loads(pickle.dumps(robot))
    assert copied.to_yaml() == robot.to_yaml() and copied.source == "cdpr4"
    env = marl._core.Env(robot, "individual", "spiral", 40, 3)
    env.reset()
    env.step(np.full(4, 0.2))
    twin = copy.deepcopy(env)
    assert (twin.max_cycles, twin.trajectory, twin.reward_mode, twin.steps) == (40, "spiral", "individual", 1)
    for e in (env, twin):
        e.step(np.full(4, -0.1))
    assert_identical(env.buffers(), twin.buffers())


@pytest.mark.parametrize("how", COPIERS)
def test_pid_copy_acts_bit_identically(how):
    """The evaluation harness's PID (its tension QP's solver included) copied mid-episode
    gives the same actions as the original."""
    from marl.eval.controllers import ObservationBatch, PIDController  # noqa: PLC0415

    env = marl.parallel_env(robot="cdpr8", trajectory="spiral", max_cycles=300)
    env.reset(seed=0)
    pid = PIDController(pose_noise_std=0.002)
    pid.reset(env.robot, seeds=[3])

    def act(controller):
        fields = ObservationBatch.__dataclass_fields__
        return controller.act(ObservationBatch(**{key: env._buffers[key][None].copy() for key in fields}))

    for _ in range(40):
        env.step(dict(zip(env.possible_agents, act(pid)[0, :, None].astype(np.float32))))
    twin = COPIERS[how](pid)
    for _ in range(60):
        actions = act(pid)
        assert_identical(act(twin), actions)
        env.step(dict(zip(env.possible_agents, actions[0, :, None].astype(np.float32))))
    assert pid.qp_fallbacks == twin.qp_fallbacks


def test_bad_state_bytes_are_refused_and_change_nothing():
    robot = marl._core.Robot("cdpr4", None)
    env = marl._core.Env(robot, "collaborative", "random", 40, 3)
    env.reset()
    before = {key: value.copy() for key, value in env.buffers().items()}
    state = env.__reduce__()[2]
    other = marl._core.Env(marl._core.Robot("cdpr8", None), "collaborative", "random", 40, 3).__reduce__()[2]
    damaged = state[:40] + bytes([state[40] ^ 1]) + state[41:]
    for bad, message in [
        (b"junk", "not a marl state snapshot"),
        (state[:-5], "corrupted"),
        (damaged, "checksum"),
        (state[:8] + (99).to_bytes(4, "little") + state[12:], "format version 99"),
        (other, r'robot "cdpr8"'),
    ]:
        with pytest.raises(ValueError, match=message):
            env.__setstate__(bad)
        assert_identical({key: value.copy() for key, value in env.buffers().items()}, before)
    batch = marl._core.Batch(robot, "collaborative", "random", 40, 3, 2)
    with pytest.raises(ValueError, match="num_envs 2, this batch has 3"):
        marl._core.Batch(robot, "collaborative", "random", 40, 3, 3).__setstate__(batch.__reduce__()[2])


def test_a_robot_file_with_a_relative_track_unpickles_elsewhere(tmp_path, monkeypatch):
    folder = tmp_path / "robot"
    folder.mkdir()
    lines = (ROOT / "configs/trajectories/insect.csv").read_text().splitlines()[:201]
    (folder / "track.csv").write_text("\n".join(lines) + "\n")
    (folder / "robot.yaml").write_text(marl.Robot("cdpr4").to_yaml())
    monkeypatch.chdir(folder)
    env = marl.parallel_env(robot="robot.yaml", trajectory={"kind": "recorded", "track": "track.csv"}, max_cycles=500)
    env.reset(seed=1)
    blob = pickle.dumps(env)
    monkeypatch.chdir(tmp_path)
    shutil.copy(folder / "robot.yaml", tmp_path / "robot.yaml")  # a same-named file elsewhere is not read
    twin = pickle.loads(blob)
    assert twin.episode_length == env.episode_length == 199  # 200 points
    actions = {a: np.zeros(1, np.float32) for a in env.agents}
    assert_identical(env.step(actions), twin.step(actions))
    assert os.getcwd() == str(tmp_path)
