"""Per-step checks in the envs (collisions, wrench feasibility, slack), which of them end
an episode, the elastic dynamics through the env, and bad input for the new config keys."""

import math

import numpy as np
import pytest

import marl

CHECK_KEYS = ("slack", "interference", "min_cable_distance", "ee_collision", "obstacle_collision", "wrench_feasible", "capacity_margin")


def _step(env, value):
    return env.step({a: np.full(1, value, np.float32) for a in env.agents})


def test_infos_carry_the_checks_from_reset_on(robot_name):
    env = marl.parallel_env(robot=robot_name)
    _, infos = env.reset(seed=0)
    for key in CHECK_KEYS:
        assert key in marl.INFO_KEYS
    info = infos["cable_0"]
    assert info["wrench_feasible"] is True and info["capacity_margin"] > 1.0
    assert info["interference"] is False and info["ee_collision"] is False and info["obstacle_collision"] is False
    assert info["slack"] is False
    assert info["min_cable_distance"] > 2 * env.robot.cable_radius  # inf for the point-mass cdpr4
    _, _, _, _, infos = _step(env, 0.0)
    assert {type(infos[a]["slack"]) for a in env.possible_agents} == {bool}
    # Robot-wide checks are the same for every agent.
    assert len({infos[a]["capacity_margin"] for a in env.possible_agents}) == 1


def test_single_agent_env_reports_the_checks():
    env = marl.single_agent_env(robot="cdpr12")
    _, info = env.reset(seed=0)
    assert info["slack"].shape == (12,) and info["slack"].dtype == bool
    assert info["wrench_feasible"] and info["capacity_margin"] > 0
    assert math.isfinite(info["min_cable_distance"])


def test_checks_switched_off_read_false_and_nan():
    env = marl.parallel_env(robot="cdpr8", checks={"collisions": False, "wrench_feasibility": False, "terminate_on": ["workspace"]})
    _, infos = env.reset(seed=0)
    info = infos["cable_0"]
    assert info["interference"] is False and info["wrench_feasible"] is False
    assert math.isnan(info["min_cable_distance"]) and math.isnan(info["capacity_margin"])


def test_obstacle_collision_terminates_by_default_and_can_be_only_reported():
    obstacle = [{"shape": "sphere", "centre": [3.41445, 0.7], "radius": 0.3}]

    def fall(**overrides):
        env = marl.parallel_env(robot="cdpr4", obstacles=obstacle, trajectory="noisy_fixed", **overrides)
        env.reset(seed=0)
        first_hit = None
        for step in range(1, 200):
            _, _, terminations, truncations, infos = _step(env, -0.3)  # pay out: the end effector falls
            if infos["cable_0"]["obstacle_collision"] and first_hit is None:
                first_hit = step
            if terminations["cable_0"] or truncations["cable_0"]:
                return first_hit, step, terminations["cable_0"]
        return first_hit, 200, False

    hit, end, terminated = fall()
    assert terminated and hit == end
    hit, end, terminated = fall(terminate_on=["workspace"])
    assert hit is not None and end > hit


def test_wrench_infeasible_can_end_episodes():
    # Rising into the top band where the cables cannot hold the mass.
    env = marl.parallel_env(robot="cdpr4", trajectory="noisy_fixed", terminate_on=["workspace", "wrench_infeasible"])
    env.reset(seed=0)
    for _ in range(200):
        actions = {a: np.full(1, 0.4 if a in ("cable_0", "cable_1") else -0.05, np.float32) for a in env.agents}
        _, _, terminations, _, infos = env.step(actions)
        if terminations["cable_0"]:
            break
    assert terminations["cable_0"]
    assert not infos["cable_0"]["wrench_feasible"] and infos["cable_0"]["capacity_margin"] < 0
    assert infos["cable_0"]["ee_position"][1] > 1.9


def test_elastic_dynamics_runs_in_the_env_and_reports_slack():
    env = marl.parallel_env(robot="cdpr4", dynamics="elastic", trajectory="noisy_fixed", terminate_on=["workspace"])
    _, infos = env.reset(seed=0)
    assert env.robot.dynamics == "elastic"
    assert all(infos[a]["tension"] > 0 and not infos[a]["slack"] for a in env.agents)
    # Pull hard to the left for 0.15 s, then release every winch: the end effector runs on
    # towards the left anchors faster than their drums reel in, and those cables go slack.
    slack_steps = 0
    for t in range(40):
        left = 1.0 if t < 15 else -1.0
        actions = {a: np.full(1, left if a in ("cable_0", "cable_3") else -1.0, np.float32) for a in env.agents}
        _, _, terminations, _, infos = env.step(actions)
        slack = [a for a in env.possible_agents if infos[a]["slack"]]
        slack_steps += bool(slack)
        assert all(infos[a]["tension"] == 0.0 for a in slack)
        assert all(infos[a]["tension"] > 0.0 for a in env.possible_agents if a not in slack)
        if terminations["cable_0"]:
            break
    assert slack_steps > 0


def test_ideal_and_elastic_follow_the_same_commands_closely():
    """With stiff cables and light winches the elastic env tracks like the ideal one."""

    def track(**overrides):
        env = marl.parallel_env(robot="cdpr4", trajectory="cardioid", obs_noise=0.0, **overrides)
        obs, _ = env.reset(seed=0)
        positions = []
        for _ in range(150):
            actions = {a: np.clip(80 * (o[3:4] - o[4:5]), -1, 1) for a, o in obs.items()}
            obs, _, _, _, infos = env.step(actions)
            positions.append(infos["cable_0"]["ee_position"])
        return np.array(positions)

    ideal = track()
    stiff = track(dynamics="elastic", elastic={"cable_stiffness": 1e6, "motor_inertia": 5e-7})
    assert np.abs(ideal - stiff).max() < 2e-3


# -- bad input for the new keys ----------------------------------------------------


def test_unknown_field_messages_say_what_is_expected():
    with pytest.raises(marl.ConfigError, match=r"unknown variant `cube`.*box.*sphere.*convex"):
        marl.Robot("cdpr4", obstacles=[{"shape": "cube"}])
    with pytest.raises(marl.ConfigError, match=r"unknown variant `colision`"):
        marl.Robot("cdpr4", terminate_on=["colision"])


def test_attachment_inside_the_body_is_refused():
    cables = marl.Robot("cdpr8").config["cables"]
    cables[3]["attachment"] = [0.05, 0.0, 0.0]
    with pytest.raises(marl.ConfigError, match=r"`cables\[3\].attachment`: .* inside the end-effector body"):
        marl.Robot("cdpr8", cables=cables)


def test_start_pose_in_collision_is_refused():
    with pytest.raises(marl.ConfigError, match=r"`start`.*obstacle_collision"):
        marl.parallel_env(robot="cdpr4", obstacles=[{"shape": "sphere", "centre": [3.41445, 1.3115], "radius": 0.1}])


def test_valid_obstacles_round_trip_through_yaml(tmp_path):
    obstacles = [
        {"shape": "box", "min": [1.0, 2.1], "max": [1.2, 2.3]},
        {"shape": "sphere", "centre": [5.0, 1.0], "radius": 0.2},
        {"shape": "convex", "points": [[5.8, 2.0], [6.2, 2.0], [6.0, 2.3]]},
    ]
    robot = marl.Robot("cdpr4", obstacles=obstacles, terminate_on=["workspace"])
    path = tmp_path / "robot.yaml"
    path.write_text(robot.to_yaml())
    again = marl.Robot(path)
    assert again.config["obstacles"] == robot.config["obstacles"]
    assert again.config["checks"]["terminate_on"] == ["workspace"]
