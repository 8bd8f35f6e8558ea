"""Bad input gets a clear exception naming the field, agent or value; never a crash."""

import re
import warnings

import numpy as np
import pytest

import marl

CDPR4 = marl._core.shipped_robot_yaml("cdpr4")


def _write(tmp_path, text, name="robot.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _zero(env):
    return {a: np.zeros(1, np.float32) for a in env.agents}


# -- configs ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"mass": -1.0}, "mass"),
        ({"mass": 0.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"dt": float("inf")}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"motor": {"current_limits": [6.0, 0.3]}}, "motor.current_limits"),
        ({"motor": {"drum_radius": 0.0}}, "motor.drum_radius"),
        ({"speed_limit": -5.0}, "motor.speed_limit"),
        ({"obs_noise": -1.0}, "observation.noise_std"),
        ({"reward": {"alpha": [0, 0, 0, 0]}}, "reward.alpha"),
        ({"reward": {"scale": -1}}, "reward.scale"),
        ({"start": [100.0, 1.0]}, "start"),
        ({"start": [1.0]}, "start"),
        ({"cables": [{"anchor": [0, 0], "attachment": [0, 0]}] * 2}, "cables"),
        ({"frame": {"min": [0, 0], "max": [0, 1]}}, "frame"),
        ({"trajectories": {"spiral": {"j_max": 0}}}, "trajectories.spiral.j_max"),
        # the checks, obstacles and elastic model (docs/model.md §3b, §8)
        ({"obstacles": [{"shape": "cube", "min": [0, 0], "max": [1, 1]}]}, "obstacles[0].shape"),
        ({"obstacles": [{"shape": "sphere", "centre": [1, 1]}]}, "obstacles[0].radius"),
        ({"obstacles": [{"shape": "sphere", "centre": [1, 1], "radius": -0.1}]}, "obstacles[0].radius"),
        ({"obstacles": [{"shape": "sphere", "centre": [1, 1, 1], "radius": 0.1}]}, "obstacles[0].centre"),
        ({"obstacles": [{"shape": "box", "min": [1, 1], "max": [0, 2]}]}, "obstacles[0]"),
        ({"obstacles": [{"shape": "box", "min": [1, float("nan")], "max": [2, 2]}]}, "obstacles[0].min"),
        ({"obstacles": [{"shape": "convex", "points": [[0, 0], [1, 1], [2, 2]]}]}, "obstacles[0].points"),
        ({"obstacles": [{"shape": "convex", "points": [[0, 0], [1, 1, 1], [2, 0]]}]}, "obstacles[0].points[1]"),
        ({"obstacles": {"shape": "box"}}, "obstacles"),
        ({"terminate_on": ["workspace", "colision"]}, "checks.terminate_on[1]"),
        ({"checks": {"collisions": False}}, "checks.terminate_on[1]"),
        ({"checks": {"wrench_feasibility": False, "terminate_on": ["wrench_infeasible"]}}, "checks.terminate_on[0]"),
        ({"checks": {"required_wrench": {"min": [0, 5], "max": [0, 1]}}}, "checks.required_wrench"),
        ({"checks": {"required_wrench": {"min": [0, 0, 0], "max": [1, 1, 1]}}}, "checks.required_wrench.min"),
        ({"checks": {"sample_rate": 2}}, "checks"),
        ({"dynamics": "springy"}, "dynamics"),
        ({"elastic": {"cable_stiffness": 0.0}}, "elastic.cable_stiffness"),
        ({"elastic": {"cable_damping": -1.0}}, "elastic.cable_damping"),
        ({"elastic": {"motor_inertia": float("inf")}}, "elastic.motor_inertia"),
        ({"elastic": {"stiffness": 1e4}}, "elastic"),
        ({"observation": {"layout": "preview"}}, "observation.layout"),
        ({"reward": {"error_smoothing": -0.01}}, "reward.error_smoothing"),
        ({"reward": {"error_smoothing": float("nan")}}, "reward.error_smoothing"),
        ({"reward": {"gap_smoothing": -1.0}}, "reward.gap_smoothing"),
        ({"reward": {"action_change": -0.1}}, "reward.action_change"),
        ({"reward": {"action_change": float("inf")}}, "reward.action_change"),
        ({"reward": {"pretension": -1.0}}, "reward.pretension"),
    ],
)
def test_invalid_override_names_the_field(overrides, field):
    with pytest.raises(marl.ConfigError, match=re.escape(f"`{field}")) as info:
        marl.parallel_env(robot="cdpr4", **overrides)
    assert isinstance(info.value, ValueError)


def test_unknown_override_key_lists_valid_keys():
    with pytest.raises(marl.ConfigError, match=r"`masss`: unknown config key; valid keys are: .*mass"):
        marl.parallel_env(masss=2.0)


def test_unknown_nested_key_is_rejected():
    with pytest.raises(marl.ConfigError, match=r"reward.*unknown field `scael`"):
        marl.parallel_env(reward={"scael": 2.0})


def test_wrong_type_names_the_field():
    with pytest.raises(marl.ConfigError, match=r"`mass`"):
        marl.parallel_env(mass="heavy")


def test_too_few_cables(tmp_path):
    text = CDPR4.replace("  - {anchor: [0.0, 0.0], attachment: [0.0, 0.0]}       # cable_3: bottom left\n", "")
    text = text.replace("  - {anchor: [6.8289, 0.0], attachment: [0.0, 0.0]}    # cable_2: bottom right\n", "")
    with pytest.raises(marl.ConfigError, match=r"`cables`: a 2-DOF robot needs at least 3 cables"):
        marl.Robot(_write(tmp_path, text))


def test_coincident_anchors(tmp_path):
    text = CDPR4.replace("{anchor: [6.8289, 0.0], attachment", "{anchor: [0.0, 0.0], attachment")
    with pytest.raises(marl.ConfigError, match=r"`cables\[3\].anchor`: coincides with cables\[2\].anchor"):
        marl.Robot(_write(tmp_path, text))


def test_nan_in_yaml(tmp_path):
    text = CDPR4.replace("torque_constant: 0.123", "torque_constant: .nan")
    with pytest.raises(marl.ConfigError, match=r"`motor.torque_constant`: must be a finite number"):
        marl.Robot(_write(tmp_path, text))


def test_unknown_key_in_yaml(tmp_path):
    text = CDPR4.replace("gravity: 9.81", "gravity: 9.81\nwind: 3.0")
    with pytest.raises(marl.ConfigError, match=r"unknown field `wind`"):
        marl.Robot(_write(tmp_path, text))


def test_broken_parallelogram_pair():
    cables = marl.Robot("cdpr12").config["cables"]
    cables[1]["anchor"] = [0.3, 0.0, 2.623]
    with pytest.raises(marl.ConfigError, match=r"`parallelogram_pairs\[0\]`: cables 0 and 1 do not form a parallelogram"):
        marl.Robot("cdpr12", cables=cables)


# -- Python values in a config (rust/py/src/convert.rs) ---------------------------------


def test_numpy_values_convert_as_the_numbers_and_lists_they_hold():
    wrench = {"min": [-1.0, 0.0], "max": [1.0, 2.0]}
    as_numpy = {"min": np.array([-1.0, 0.0]), "max": (np.float32(1.0), np.int64(2))}
    plain = marl.Robot("cdpr4", mass=2.0, checks={"required_wrench": wrench})
    converted = marl.Robot("cdpr4", mass=np.float64(2.0), checks={"required_wrench": as_numpy})
    assert converted.config == plain.config


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_a_non_finite_value_reaches_the_core_which_names_its_field(value):
    """The converter passes NaN and inf on as they are (it rejects nothing by value), so
    the core's validation reports the field, wherever in a nested value it sits."""
    wrench = {"min": np.array([0.0, value]), "max": [1.0, 1.0]}
    with pytest.raises(marl.ConfigError, match=re.escape("`checks.required_wrench.min")):
        marl.Robot("cdpr4", checks={"required_wrench": wrench})
    with pytest.raises(marl.ConfigError, match=re.escape("`trajectories.spiral.j_max`")):
        marl.Robot("cdpr4", trajectories={"spiral": {"j_max": value}})


def test_an_unconvertible_value_names_its_path():
    with pytest.raises(marl.ConfigError, match=r"`trajectories.spiral.j_max`: cannot use a value of type object"):
        marl.Robot("cdpr4", trajectories={"spiral": {"j_max": object()}})
    obstacle = {"shape": "box", "min": [1.0, object()], "max": [2.0, 2.0]}
    with pytest.raises(marl.ConfigError, match=re.escape("`obstacles[0].min[1]`: cannot use a value of type object")):
        marl.Robot("cdpr4", obstacles=[obstacle])
    with pytest.raises(marl.ConfigError, match=r"`trajectories.spiral`: keys must be strings, got 1"):
        marl.Robot("cdpr4", trajectories={"spiral": {1: 3}})
    with pytest.raises(marl.ConfigError, match=r"`kp`: cannot use a value of type object"):
        marl._core.pid_config({"kp": object()})


def test_single_pose_and_track_arguments_name_the_argument():
    with pytest.raises(marl.ConfigError, match=r"`wrench.min`: must have 2 coordinates, got 3"):
        marl.workspace.capacity_margin("cdpr4", [3.41, 1.3], wrench=([0, 0, 0], [1, 1]))
    with pytest.raises(marl.ConfigError, match=r"`wrench.max`: must be finite, got NaN"):
        marl.workspace.capacity_margin("cdpr4", [3.41, 1.3], wrench=([0, 0], [1, np.nan]))
    with pytest.raises(marl.ConfigError, match=r"`wrench`: min \[1.0, 1.0\] must not exceed max"):
        marl.workspace.wrench_feasible("cdpr4", [3.41, 1.3], wrench=([1, 1], [0, 0]))
    with pytest.raises(marl.ConfigError, match=r"`dt`: must be positive and finite, got -0.01"):
        marl._core.synthesize_insect_csv(1, 5.0, -0.01, [0, 0, 0], [1, 1, 1], 2.0, 20.0)
    with pytest.raises(marl.ConfigError, match=r"`bounds_min`: \[0.0, 2.0, 0.0\] must be below bounds_max"):
        marl._core.synthesize_insect_csv(1, 5.0, 0.01, [0, 2, 0], [1, 1, 1], 2.0, 20.0)


def test_missing_yaml_file(tmp_path):
    with pytest.raises(marl.ConfigError, match=r"cannot read"):
        marl.Robot(tmp_path / "nope.yaml")


def test_unknown_robot_name():
    with pytest.raises(marl.ConfigError, match=r"unknown robot \"cdpr5\"; shipped robots are cdpr4, cdpr8, cdpr8_crossed, cdpr12"):
        marl.parallel_env(robot="cdpr5")


def test_unknown_reward_mode():
    with pytest.raises(marl.ConfigError, match=r"`reward_mode`: unknown reward mode \"selfish\"; choose one of collaborative, individual"):
        marl.parallel_env(reward_mode="selfish")


def test_unknown_trajectory():
    with pytest.raises(marl.ConfigError, match=r"`trajectory`: unknown trajectory \"zigzag\""):
        marl.parallel_env(trajectory="zigzag")


def test_trajectory_that_leaves_the_target_box():
    with pytest.raises(marl.ConfigError, match=r"`trajectories.spiral`: the target leaves the target box"):
        marl.parallel_env(trajectory={"kind": "spiral", "radius": 5.0})


def test_recorded_trajectory_needs_a_track():
    with pytest.raises(marl.ConfigError, match=r"`trajectories.recorded.track`: set the path"):
        marl.parallel_env(trajectory="recorded")


def test_recorded_track_errors_name_the_line(tmp_path):
    track = tmp_path / "track.csv"
    track.write_text("t,x,y,z\n0.0,3.4,1.5,1.3\n0.01,3.4,oops,1.3\n")
    with pytest.raises(marl.ConfigError, match=r"line 3"):
        marl.parallel_env(trajectory={"kind": "recorded", "track": str(track)})


def test_bad_render_mode_and_max_cycles():
    with pytest.raises(ValueError, match=r"render_mode"):
        marl.parallel_env(render_mode="ascii")
    with pytest.raises(ValueError, match=r"max_cycles"):
        marl.parallel_env(max_cycles=0)


def test_overrides_on_a_robot_object_are_refused():
    with pytest.raises(TypeError, match=r"overrides \['mass'\] cannot be applied"):
        marl.parallel_env(robot=marl.Robot("cdpr4"), mass=2.0)


def _front_ends():
    """Every env API, each called with the same keyword arguments (EnvSpec)."""
    import marl.torchrl
    from marl.eval import run_evaluation

    def harness(reward_mode="collaborative", trajectory="cardioid", max_cycles=None, robot="cdpr4", **overrides):
        assert reward_mode == "collaborative", "the harness has no reward mode"
        return run_evaluation("pid", robot, trajectory, max_cycles=max_cycles, robot_overrides=overrides, progress=False)

    return {
        "parallel_env": marl.parallel_env,
        "single_agent_env": lambda reward_mode="collaborative", **kw: marl.single_agent_env(**kw),
        "make_batch": lambda **kw: marl.make_batch(num_envs=2, **kw),
        "CDPREnv": lambda **kw: marl.torchrl.CDPREnv(num_envs=2, **kw),
        "harness": harness,
    }


@pytest.mark.parametrize(
    "kwargs",
    [
        {"robot": "cdpr5"},
        {"trajectory": "spirale"},
        {"trajectory": {"kind": "spiral", "j_max": -3}},
        {"max_cycles": 0},
        {"max_cycles": -4},
        {"max_cycles": 2.5},
        {"max_cycles": True},
        {"max_cycles": 10**10},
        {"mass": -1.0},
        {"reward": {"scale": float("nan")}},
    ],
    ids=repr,
)
def test_every_env_api_gives_the_same_error_for_the_same_input(kwargs):
    errors = {}
    for name, make in _front_ends().items():
        if name == "harness" and isinstance(kwargs.get("trajectory"), dict):
            continue  # the harness takes trajectory names (parameters go through robot_overrides)
        with pytest.raises(Exception) as caught:
            make(**kwargs)
        errors[name] = (type(caught.value), str(caught.value))
    assert len(set(errors.values())) == 1, errors


def test_every_env_api_gives_the_same_error_for_a_bad_reward_mode():
    errors = set()
    for name, make in _front_ends().items():
        if name in ("single_agent_env", "harness"):
            continue  # both are collaborative only
        with pytest.raises(marl.ConfigError) as caught:
            make(reward_mode="selfish")
        errors.add(str(caught.value))
    assert len(errors) == 1 and "`reward_mode`" in errors.pop()


def test_every_env_api_applies_one_seed_rule():
    import marl.torchrl

    messages = set()
    for reset in (
        lambda seed: marl.parallel_env().reset(seed=seed),
        lambda seed: marl.single_agent_env().reset(seed=seed),
        lambda seed: marl.make_batch(num_envs=2, seed=seed),
        lambda seed: marl.make_batch(num_envs=2).reset(seed=seed),
        lambda seed: marl.torchrl.CDPREnv(num_envs=2).set_seed(seed),
        lambda seed: marl.env_seed(seed, 0),
    ):
        for bad in (-1, 2**64, 1.5, True):
            with pytest.raises(ValueError, match=r"seed must be a non-negative integer below 2\*\*64") as caught:
                reset(bad)
            messages.add(str(caught.value).split(",")[0])
    assert len(messages) == 1


# -- actions ----------------------------------------------------------------------


def test_step_before_reset():
    env = marl.parallel_env()
    with pytest.raises(marl.EnvStateError, match=r"before reset"):
        env.step({"cable_0": np.zeros(1)})


def test_step_after_the_episode_ended():
    env = marl.parallel_env(max_cycles=2)
    env.reset(seed=0)
    env.step(_zero(env))
    env.step(_zero(env))
    assert env.agents == []
    with pytest.raises(marl.EnvStateError, match=r"episode has ended"):
        env.step({"cable_0": np.zeros(1)})


def test_unknown_agent():
    env = marl.parallel_env()
    env.reset(seed=0)
    actions = _zero(env)
    actions["cable_9"] = np.zeros(1)
    with pytest.raises(ValueError, match=r"unknown agents \['cable_9'\]"):
        env.step(actions)


def test_missing_agent():
    env = marl.parallel_env()
    env.reset(seed=0)
    actions = _zero(env)
    del actions["cable_2"]
    with pytest.raises(ValueError, match=r"missing actions for live agents \['cable_2'\]"):
        env.step(actions)


def test_unknown_agent_space():
    env = marl.parallel_env()
    with pytest.raises(KeyError, match=r"unknown agent 'cable_4'"):
        env.action_space("cable_4")


@pytest.mark.parametrize(
    ("action", "error", "message"),
    [
        (np.zeros(2), ValueError, r"action of cable_1 must have shape \(1,\), got shape \(2,\)"),
        (np.zeros((1, 1)), ValueError, r"shape \(1, 1\)"),
        (np.array(["a"]), TypeError, r"action of cable_1 must be a real number, got dtype <U1"),
        (np.array([1 + 2j]), TypeError, r"dtype complex128"),
        (True, TypeError, r"boolean"),
        ("0.5", TypeError, r"must be a real number"),
        (None, TypeError, r"cable_1"),
    ],
)
def test_malformed_actions_name_the_agent(action, error, message):
    env = marl.parallel_env()
    env.reset(seed=0)
    actions = _zero(env)
    actions["cable_1"] = action
    with pytest.raises(error, match=message):
        env.step(actions)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise(value):
    env = marl.parallel_env()
    env.reset(seed=0)
    actions = _zero(env)
    actions["cable_3"] = np.array([value], np.float32)
    with pytest.raises(ValueError, match=r"action of agent cable_3 is not finite"):
        env.step(actions)
    # The env is still usable after a refused step.
    env.step(_zero(env))


def test_scalars_and_int_arrays_are_accepted():
    env = marl.parallel_env(obs_noise=0.0)
    env.reset(seed=0)
    env.step({"cable_0": 0.1, "cable_1": np.float64(0.1), "cable_2": np.array([0], np.int64), "cable_3": np.array(0.1)})


def test_out_of_range_actions_are_clipped():
    make = lambda: marl.parallel_env(obs_noise=0.0)  # noqa: E731
    big, clipped = make(), make()
    big.reset(seed=0)
    clipped.reset(seed=0)
    obs_big, *_ = big.step({a: np.array([5.0]) for a in big.agents})
    obs_one, *_ = clipped.step({a: np.array([1.0]) for a in clipped.agents})
    for agent in obs_big:
        np.testing.assert_array_equal(obs_big[agent], obs_one[agent])


def test_bad_seed():
    env = marl.parallel_env()
    with pytest.raises(ValueError, match=r"seed must be a non-negative integer"):
        env.reset(seed=-1)


def test_robot_methods_reject_bad_input():
    robot = marl.Robot("cdpr4")
    with pytest.raises(ValueError, match=r"`position`: must have 2 coordinates"):
        robot.inverse_kinematics([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"cable length 1 must be a finite non-negative number"):
        robot.forward_kinematics([1.0, np.nan, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"no cable tensions within the current limits"):
        robot.static_tensions([3.41, 2.6])
    with pytest.raises(ValueError, match=r"points must have shape \(n, 2\)"):
        robot.path_current_floor(np.zeros((5, 3)))
    with pytest.raises(marl.ConfigError, match=r"points\[1\]"):
        robot.path_current_floor(np.array([[3.4, 1.3], [np.nan, 1.3], [3.4, 1.3]]))
    with pytest.raises(ValueError, match=r"dt must be a positive number of seconds, got -0.01"):
        robot.path_current_floor(np.array([[3.4, 1.3]] * 3), dt=-0.01)


def test_a_core_panic_is_an_ordinary_exception():
    """Every binding entry turns a Rust panic into marl.InternalError, which `except
    Exception` catches (pyo3's PanicException is a BaseException)."""
    assert issubclass(marl.InternalError, Exception)
    with pytest.raises(marl.InternalError, match="internal error in the marl core"):
        marl._core._force_panic()
    assert repr(marl.ConfigError("x")).startswith("ConfigError") and marl.ConfigError.__module__ == "marl"


def test_values_that_once_aborted_or_hung_are_refused():
    """The issue's examples: a 2^31-turn spiral (an allocation abort), a huge period or
    duration, dt = 1e300 (NaN outputs), a huge substeps (a step that never ends)."""
    cases = [
        (dict(trajectory="spiral", trajectories={"spiral": {"j_max": 2**31}}), "trajectories.spiral.j_max"),
        (dict(trajectory="spiral", trajectories={"spiral": {"period": 1e12}}), "trajectories.spiral.period"),
        (dict(trajectory="cardioid", trajectories={"cardioid": {"duration": 1e12}}), "trajectories.cardioid.duration"),
        (dict(dt=1e300), "`dt`"),
        (dict(substeps=10**9), "`substeps`"),
        (dict(max_cycles=10**12), "max_cycles"),
    ]
    for kwargs, field in cases:
        with pytest.raises(marl.ConfigError, match=field.replace("[", r"\[")):
            marl.parallel_env(robot="cdpr4", **kwargs)


def test_huge_actions_clip_and_non_finite_ones_name_the_agent():
    """Every numeric action converts without overflow: huge values clip (as documented),
    NaN and inf raise ValueError naming the env and agent, in every env API."""
    env = marl.parallel_env(robot="cdpr4")
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: (2**2000 if k == 0 else -(10**400)) for k, a in enumerate(env.agents)})
    assert infos["cable_0"]["tracking_error"] >= 0  # stepped: no OverflowError
    with pytest.raises(ValueError, match="cable_2"):
        env.step({a: (float("nan") if k == 2 else 0.0) for k, a in enumerate(env.agents)})

    batch = marl.make_batch(robot="cdpr4", num_envs=3, seed=0)
    batch.reset()
    huge = np.zeros((3, 4))
    huge[1, 2] = 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow warning either
        batch.step(huge)
    assert batch._buffers["action"][1, 2] == 1.0
    huge[2, 3] = np.inf
    with pytest.raises(ValueError, match="env 2, agent cable_3 is not finite"):
        batch.step(huge)

    single = marl.single_agent_env(robot="cdpr4")
    single.reset(seed=0)
    single.step(np.array([1e300, -1e300, 0.0, 0.0]))
    with pytest.raises(ValueError, match="agent cable_1 is not finite"):
        single.step(np.array([0.0, np.nan, 0.0, 0.0]))


def test_a_batch_group_refuses_bad_input_with_the_batch_named():
    """The harness's core group (marl._core.BatchGroup): every bad call raises a clear
    Python exception naming the output, batch or env; none moves an env."""
    from marl import _core

    robot = marl.Robot("cdpr4")
    with pytest.raises(marl.ConfigError, match="unknown output `tracking_eror`"):
        _core.BatchGroup(record=["tracking_eror"])
    group = _core.BatchGroup(record=["tracking_error"])
    with pytest.raises(marl.ConfigError, match="pid: .*kp"):
        group.add(robot._core, "collaborative", "spiral", 20, 1, [({"kp": -1.0}, 0)])
    with pytest.raises(marl.ConfigError, match="1 PIDs .* 2 envs"):
        group.add(robot._core, "collaborative", "spiral", 20, 2, [(None, 0)])
    assert group.add(robot._core, "collaborative", "spiral", 20, 1, [(None, 0)]) == 0
    assert group.add(robot._core, "collaborative", "spiral", 20, 2) == 1
    actions = np.zeros((2, 4))
    with pytest.raises(marl.EnvStateError, match="batch 0: env 0: step\\(\\) called before reset"):
        group.step([None, actions])
    with pytest.raises(marl.ConfigError, match="one list of seeds per batch"):
        group.reset([[0]])
    group.reset([[0], [1, 2]])
    with pytest.raises(marl.ConfigError, match="batch 0 is driven by its PID"):
        group.step([actions[:1], actions])
    with pytest.raises(marl.ConfigError, match="batch 1 has no PID"):
        group.step([None, None])
    with pytest.raises(ValueError, match="batch 1: action of env 1, agent cable_2 is not finite"):
        group.step([None, np.array([[0.0] * 4, [0.0, 0.0, np.nan, 0.0]])])
    with pytest.raises(ValueError, match="batch 1: expected 8 actions"):
        group.step([None, np.zeros((1, 4))])
    with pytest.raises(ValueError, match="batch 5 out of range"):
        group.buffers(5)
    assert [len(errors) for errors in group.history(1)["tracking_error"]] == [0, 0]  # nothing moved
    assert group.step([None, actions]) == 3
    assert [len(errors) for errors in group.history(1)["tracking_error"]] == [1, 1]
