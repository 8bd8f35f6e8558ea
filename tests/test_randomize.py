"""Domain randomisation and the mixture trajectory through every env API (docs/model.md §9):
the draws are reported from reset on, the batch replays parallel envs under env_seed,
and bad ranges are rejected with the field named."""

import numpy as np
import pytest

import marl
from marl.envs.cdpr import EPISODE_INFO_KEYS, ROBOT_INFO_KEYS
from tests.test_batch import _assert_batch_replays_parallel_envs

RANDOMIZE = {
    "mass": [0.5, 2.0],
    "observation_noise": [0.0, 1.0e-4],
    "anchor_error": 0.01,
    "speed_gain_scale": [0.9, 1.1],
}
MIXTURE = {
    "mixture": {
        "components": [
            {"kind": "random", "weight": 0.5},
            {"kind": "hold", "weight": 0.25},
            {"kind": "noisy_fixed", "weight": 0.25, "settings": {"amplitude": 0.05}},
        ]
    }
}


def test_parallel_env_reports_each_episodes_draw():
    env = marl.parallel_env(robot="cdpr4", randomize=RANDOMIZE)
    assert env.robot.randomized and not marl.Robot("cdpr4").randomized
    masses = []
    for seed in range(5):
        _, infos = env.reset(seed=seed)
        for k, agent in enumerate(env.possible_agents):
            info = infos[agent]
            assert set(EPISODE_INFO_KEYS) <= set(info)
            assert 0.5 <= info["episode_mass"] <= 2.0
            assert info["episode_anchor_offset"].shape == (2,)
            assert np.abs(info["episode_anchor_offset"]).max() <= 0.01
            assert info["episode_trajectory_component"] == -1.0
        # Robot-wide draws are the same for every agent; offsets are each cable's own.
        assert len({infos[a]["episode_mass"] for a in env.possible_agents}) == 1
        assert len({tuple(infos[a]["episode_anchor_offset"]) for a in env.possible_agents}) == 4
        masses.append(infos["cable_0"]["episode_mass"])
        _, _, _, _, step_infos = env.step({a: np.zeros(1, np.float32) for a in env.agents})
        assert step_infos["cable_0"]["episode_mass"] == masses[-1]
    assert len(set(masses)) == 5
    # Seeded: a second env drew the same.
    _, infos = marl.parallel_env(robot="cdpr4", randomize=RANDOMIZE).reset(seed=4)
    assert infos["cable_0"]["episode_mass"] == masses[-1]


def test_without_randomize_the_infos_hold_the_nominal_values():
    _, infos = marl.parallel_env(robot="cdpr8", mass=1.45).reset(seed=0)
    info = infos["cable_3"]
    assert info["episode_mass"] == 1.45
    assert info["episode_torque_constant"] == marl.Robot("cdpr8").torque_constant
    assert not info["episode_anchor_offset"].any()


@pytest.mark.parametrize("trajectory", ["random", "mixture"])
def test_batch_replays_randomised_parallel_envs_exactly(trajectory):
    overrides = {"randomize": RANDOMIZE, "trajectories": MIXTURE}
    _assert_batch_replays_parallel_envs("cdpr4", "individual", trajectory, max_cycles=30, **overrides)
    _assert_batch_replays_parallel_envs("cdpr8", "collaborative", trajectory, max_cycles=30, **overrides)


def test_batch_episode_infos_have_per_env_rows():
    batch = marl.make_batch(robot="cdpr12", num_envs=5, seed=1, randomize=RANDOMIZE)
    _, infos = batch.reset()
    assert infos["episode_mass"].shape == (5,)
    assert infos["episode_anchor_offset"].shape == (5, 12, 3)
    assert len(set(infos["episode_mass"].tolist())) == 5


def test_single_agent_and_torchrl_envs_report_the_draws():
    env = marl.single_agent_env(robot="cdpr4", randomize=RANDOMIZE)
    _, info = env.reset(seed=3)
    assert 0.5 <= info["episode_mass"] <= 2.0
    assert info["episode_anchor_offset"].shape == (4, 2)
    _, _, _, _, info2 = env.step(np.zeros(4))
    assert info2["episode_mass"] == info["episode_mass"]

    pytest.importorskip("torchrl")
    from marl.torchrl import CDPREnv

    torch_env = CDPREnv(robot="cdpr4", num_envs=3, seed=2, return_info=True, randomize=RANDOMIZE)
    td = torch_env.reset()
    masses = td["cable", "info", "episode_mass"]
    assert masses.shape == (3, 4)
    assert (masses == masses[:, :1]).all()  # robot-wide: the same for every cable
    batch = marl.make_batch(robot="cdpr4", num_envs=3, seed=2, randomize=RANDOMIZE)
    _, infos = batch.reset()
    np.testing.assert_allclose(masses[:, 0].numpy(), infos["episode_mass"], rtol=1e-6)
    assert td["cable", "info", "episode_anchor_offset"].shape == (3, 4, 2)
    assert "episode_mass" in ROBOT_INFO_KEYS


def test_mixture_components_are_drawn_and_reported():
    env = marl.parallel_env(robot="cdpr4", trajectory="mixture", trajectories=MIXTURE)
    components = []
    for seed in range(60):
        _, infos = env.reset(seed=seed)
        components.append(int(infos["cable_0"]["episode_trajectory_component"]))
    counts = np.bincount(components, minlength=3)
    assert counts.sum() == 60 and (counts > 5).all(), counts


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"randomize": {"mass": [2.0, 1.0]}}, "randomize.mass"),
        ({"randomize": {"anchor_error": -1.0}}, "randomize.anchor_error"),
        ({"randomize": {"speed_gain_scale": [0.0, 1.0]}}, "randomize.speed_gain_scale"),
        ({"randomize": {"mas": [1.0, 2.0]}}, "randomize"),
        ({"trajectories": {"mixture": {"components": [{"kind": "random", "weight": -0.5}]}}}, "components[0].weight"),
        ({"trajectories": {"mixture": {"components": [{"kind": "spin", "weight": 1.0}]}}}, "components[0].kind"),
    ],
)
def test_bad_ranges_and_weights_name_the_field(overrides, field):
    with pytest.raises(marl.ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        marl.parallel_env(robot="cdpr4", **overrides)


def test_a_mixture_needs_components():
    with pytest.raises(marl.ConfigError, match="trajectories.mixture.components"):
        marl.parallel_env(robot="cdpr4", trajectory="mixture")
