"""Sharing one env or batch between threads: a call that finds it in use by another
thread fails at once with a clear EnvStateError and does nothing; the calls that run are
serialised, so the outputs equal a serial run with the same number of steps."""

import threading

import numpy as np
import pytest

import marl


def _hammer(step, threads=4, calls=150):
    """Call ``step`` from several threads at once; (successes, error messages)."""
    done, errors = [], []
    barrier = threading.Barrier(threads)

    def work():
        barrier.wait()
        for _ in range(calls):
            try:
                step()
                done.append(1)
            except marl.EnvStateError as error:
                errors.append(str(error))

    workers = [threading.Thread(target=work) for _ in range(threads)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    return len(done), errors


def test_a_shared_batch_refuses_concurrent_steps_without_corrupting_outputs():
    actions = np.full((64, 12), 0.01, np.float32)
    shared = marl.make_batch(robot="cdpr12", num_envs=64, seed=4, max_cycles=10**6)
    shared.reset()
    steps, errors = _hammer(lambda: shared.step(actions))
    assert steps >= 150  # at least one thread's worth got through
    assert all("another thread" in e and "did nothing" in e for e in errors)
    serial = marl.make_batch(robot="cdpr12", num_envs=64, seed=4, max_cycles=10**6)
    serial.reset()
    for _ in range(steps):
        serial.step(actions)
    np.testing.assert_array_equal(shared._buffers["observation"], serial._buffers["observation"])
    np.testing.assert_array_equal(shared._buffers["ee_position"], serial._buffers["ee_position"])


def test_a_shared_parallel_env_refuses_concurrent_steps():
    env = marl.parallel_env(robot="cdpr8", max_cycles=10**6)
    _, infos = env.reset(seed=0)
    # Hold the start pose (the set speeds of the reset), so that no episode ends.
    action = {a: np.array([infos[a]["set_speed"] / env.robot.speed_limit], np.float32) for a in env.possible_agents}
    steps, errors = _hammer(lambda: env.step(action), calls=100)
    assert steps >= 100 and all("another thread" in e for e in errors)
    assert env.agents  # still running


def test_separate_envs_in_threads_match_serial_runs():
    def run(seed, out):
        batch = marl.make_batch(robot="cdpr4", num_envs=16, seed=seed, max_cycles=10**6, copy=True)
        batch.reset()
        for _ in range(100):
            obs, *_ = batch.step(np.full((16, 4), 0.02, np.float32))
        out[seed] = obs

    threaded, serial = {}, {}
    workers = [threading.Thread(target=run, args=(s, threaded)) for s in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    for s in range(3):
        run(s, serial)
        np.testing.assert_array_equal(threaded[s], serial[s])


@pytest.mark.parametrize("make", [lambda: marl.single_agent_env(robot="cdpr4", max_cycles=10**6)])
def test_a_shared_gymnasium_env_refuses_concurrent_steps(make):
    env = make()
    _, info = env.reset(seed=0)
    hold = info["set_speed"] / env.robot.speed_limit
    steps, errors = _hammer(lambda: env.step(hold), calls=100)
    assert steps >= 100 and all("another thread" in e for e in errors)
