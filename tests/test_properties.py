"""Property tests of the Python API (hypothesis, fixed seed profile in tests/conftest.py):
any config value, override or action gives a result or a clear exception, on every env
API; none crashes the interpreter or escapes as anything but an Exception."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import marl

#: Numbers that break naive code, and ordinary ones.
numbers = st.one_of(
    st.sampled_from([0, -1, 2**31, 2**64, 10**400, 1e300, -1e300, 1e-300, math.nan, math.inf, -math.inf]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
)
#: Top-level keys, aliases and nested fields of a robot config.
keys = st.sampled_from(
    [
        ("mass",), ("dt",), ("substeps",), ("gravity",), ("obs_noise",), ("speed_limit",), ("alpha",),
        ("trajectories", "spiral", "j_max"), ("trajectories", "spiral", "period"),
        ("trajectories", "cardioid", "duration"), ("trajectories", "hold", "offset"),
        ("randomize", "mass"), ("randomize", "anchor_error"), ("reward", "scale"), ("motor", "current_limits"),
    ]
)


def _nested(path, value):
    for key in reversed(path):
        value = {key: value}
    return value


@given(path=keys, value=st.one_of(numbers, st.lists(numbers, max_size=3), st.text(max_size=5), st.none()))
def test_any_override_builds_an_env_or_names_the_field(path, value):
    overrides = _nested(path, value)
    try:
        env = marl.parallel_env(robot="cdpr4", trajectory="spiral", max_cycles=5, **overrides)
    except (marl.ConfigError, ValueError, TypeError) as error:
        assert str(error)
        return
    env.reset(seed=0)
    _, rewards, _, _, _ = env.step({a: 0.0 for a in env.agents})
    assert all(np.isfinite(r) for r in rewards.values())


actions = st.one_of(numbers, st.booleans(), st.text(max_size=3), st.lists(numbers, max_size=2))


@given(values=st.lists(actions, min_size=4, max_size=4))
def test_any_parallel_env_action_steps_or_names_the_agent(values):
    env = marl.parallel_env(robot="cdpr4", max_cycles=5)
    env.reset(seed=1)
    try:
        _, rewards, *_ = env.step(dict(zip(env.agents, values)))
    except (ValueError, TypeError) as error:
        assert "cable_" in str(error)
        return
    assert all(np.isfinite(r) for r in rewards.values())


@given(values=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2**60), 2**60)),
                       min_size=8, max_size=8))
def test_any_batch_and_gymnasium_action_steps_or_names_env_and_agent(values):
    array = np.array(values, dtype=np.float64).reshape(2, 4)
    batch = marl.make_batch(robot="cdpr4", num_envs=2, seed=0, max_cycles=5)
    batch.reset()
    single = marl.single_agent_env(robot="cdpr4", max_cycles=5)
    single.reset(seed=0)
    finite = bool(np.isfinite(array).all())
    if finite:
        _, rewards, *_ = batch.step(array)
        assert np.isfinite(rewards).all()
        single.step(array[0])
    else:
        with pytest.raises(ValueError, match="env \\d, agent cable_\\d"):
            batch.step(array)
        if not np.isfinite(array[0]).all():
            with pytest.raises(ValueError, match="cable"):
                single.step(array[0])


@given(values=st.lists(st.floats(width=32, allow_nan=True, allow_infinity=True), min_size=8, max_size=8))
def test_any_torchrl_action_steps_or_is_refused(values):
    torch = pytest.importorskip("torch")
    from marl.torchrl import CDPREnv

    env = CDPREnv(robot="cdpr4", num_envs=2, seed=0)
    td = env.reset()
    td["cable", "action"] = torch.tensor(values, dtype=torch.float32).reshape(2, 4, 1)
    if all(math.isfinite(v) for v in values):
        out = env.step(td)
        assert torch.isfinite(out["next", "cable", "reward"]).all()
    else:
        with pytest.raises(ValueError, match="not finite"):
            env.step(td)
