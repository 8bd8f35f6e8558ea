import pytest

import marl

ROBOTS = marl.shipped_robots()
REWARD_MODES = marl.reward_modes()


@pytest.fixture(params=ROBOTS)
def robot_name(request):
    return request.param


@pytest.fixture(params=REWARD_MODES)
def reward_mode(request):
    return request.param
