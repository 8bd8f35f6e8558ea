import os

import pytest
from hypothesis import HealthCheck, settings

import marl

# Property tests (tests/test_properties.py) draw the same examples on every run: CI
# reproduces a failure exactly. HYPOTHESIS_PROFILE=explore draws fresh, more examples.
settings.register_profile(
    "ci", derandomize=True, max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("explore", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ROBOTS = marl.shipped_robots()
REWARD_MODES = marl.reward_modes()


@pytest.fixture(params=ROBOTS)
def robot_name(request):
    return request.param


@pytest.fixture(params=REWARD_MODES)
def reward_mode(request):
    return request.param
