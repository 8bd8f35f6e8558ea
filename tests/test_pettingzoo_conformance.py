"""PettingZoo's own test suite is the definition of "conforms": every shipped robot,
both reward modes."""

import functools
import types

import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test, state_test
from pettingzoo.utils import parallel_to_aec

import marl
from marl.envs import cdpr_v0


def test_parallel_api(robot_name, reward_mode):
    env = marl.parallel_env(robot=robot_name, reward_mode=reward_mode)
    parallel_api_test(env, num_cycles=1000)


def test_aec_api_checks_observations_in_space(robot_name, reward_mode):
    # api_test's play test asserts every observation lies in its space.
    env = parallel_to_aec(marl.parallel_env(robot=robot_name, reward_mode=reward_mode))
    api_test(env, num_cycles=300)


def test_aec_env_function_api(robot_name):
    api_test(marl.env(robot=robot_name), num_cycles=100)


def test_max_cycles(robot_name, reward_mode):
    module = types.SimpleNamespace(
        parallel_env=functools.partial(cdpr_v0.parallel_env, robot=robot_name, reward_mode=reward_mode),
        env=functools.partial(cdpr_v0.env, robot=robot_name, reward_mode=reward_mode),
    )
    max_cycles_test(module)


def test_state(robot_name, reward_mode):
    state_test(
        marl.env(robot=robot_name, reward_mode=reward_mode),
        marl.parallel_env(robot=robot_name, reward_mode=reward_mode),
        num_cycles=200,
    )


@pytest.mark.parametrize("trajectory", ["random", "spiral"])
def test_render(robot_name, trajectory):
    render_test(functools.partial(marl.env, robot=robot_name, trajectory=trajectory))
