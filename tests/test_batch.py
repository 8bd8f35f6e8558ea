"""The numpy batch API: the same episodes as parallel_env, zero-copy outputs, bad input."""

import numpy as np
import pytest

import marl
from marl.envs.cdpr import INFO_KEYS, ROBOT_INFO_KEYS


def _parallel_step(env, actions_row):
    return env.step({a: actions_row[k : k + 1] for k, a in enumerate(env.possible_agents)})


def _assert_infos_equal(batch_infos, i, infos, context):
    """Env i's infos in the batch equal a parallel env's per-agent infos."""
    for k, agent in enumerate(infos):  # the parallel env's infos are in agent order
        for key in INFO_KEYS:
            got = batch_infos[key][i] if key in ROBOT_INFO_KEYS else batch_infos[key][i, k]
            assert np.array_equal(got, infos[agent][key]), f"{context}: {key} of {agent}: {got} != {infos[agent][key]}"


def _assert_batch_replays_parallel_envs(robot, reward_mode, trajectory, max_cycles, action_scale=0.2, **overrides):
    """Env i of a batch seeded s and parallel_env reset with env_seed(s, i) see the same
    observations, rewards, ends and infos for the same actions, across episode ends
    (the batch resets an env as the parallel env's reset() without a seed does).
    Returns the parallel envs' infos (every agent's) at the steps that terminated episodes."""
    num_envs, seed = 3, 5
    batch = marl.make_batch(
        robot=robot, num_envs=num_envs, reward_mode=reward_mode, trajectory=trajectory, max_cycles=max_cycles, seed=seed, **overrides
    )
    assert batch.possible_agents == marl.Robot(robot, **overrides).cable_names
    envs = [
        marl.parallel_env(robot=robot, reward_mode=reward_mode, trajectory=trajectory, max_cycles=max_cycles, **overrides)
        for _ in range(num_envs)
    ]
    obs, infos = batch.reset()
    for i, env in enumerate(envs):
        p_obs, p_infos = env.reset(seed=marl.env_seed(seed, i))
        assert np.array_equal(obs[i], np.stack([p_obs[a] for a in env.possible_agents]))
        _assert_infos_equal(infos, i, p_infos, f"reset of env {i}")
    rng = np.random.default_rng(0)
    ends, terminations = 0, []
    for step in range(90):
        actions = rng.uniform(-action_scale, action_scale, size=(num_envs, batch.n_cables)).astype(np.float32)
        obs, rewards, terminated, truncated, infos = batch.step(actions)
        for i, env in enumerate(envs):
            context = f"env {i}, step {step}"
            p_obs, p_rewards, p_term, p_trunc, p_infos = _parallel_step(env, actions[i])
            agents = env.possible_agents
            assert rewards[i].tolist() == [p_rewards[a] for a in agents], context
            assert terminated[i].tolist() == [p_term[a] for a in agents], context
            assert truncated[i].tolist() == [p_trunc[a] for a in agents], context
            if env.agents:
                assert np.array_equal(obs[i], np.stack([p_obs[a] for a in agents])), context
                _assert_infos_equal(infos, i, p_infos, context)
                continue
            if p_term[agents[0]]:
                terminations.append(p_infos)
            ends += 1
            assert np.array_equal(infos["final_observation"][i], np.stack([p_obs[a] for a in agents])), context
            _assert_infos_equal(infos["final_info"], i, p_infos, context + " (final)")
            p_obs, p_infos = env.reset()
            assert np.array_equal(obs[i], np.stack([p_obs[a] for a in agents])), context + " (reset)"
            _assert_infos_equal(infos, i, p_infos, context + " (reset)")
    assert ends >= num_envs
    return terminations


@pytest.mark.parametrize("trajectory", ["random", "insect"])
def test_batch_replays_parallel_envs_exactly(robot_name, reward_mode, trajectory):
    _assert_batch_replays_parallel_envs(robot_name, reward_mode, trajectory, max_cycles=40)


def test_batch_replays_elastic_dynamics_and_check_terminations():
    """The elastic model, slack cables and episodes ended by the checks (an obstacle under
    the start, slack and wrench infeasibility terminating) step in the batch exactly as in
    parallel_env."""
    terminations = _assert_batch_replays_parallel_envs(
        "cdpr4",
        "collaborative",
        "random",
        max_cycles=60,
        action_scale=0.6,
        dynamics="elastic",
        obstacles=[{"shape": "sphere", "centre": [3.41445, 0.75], "radius": 0.3}],
        terminate_on=["workspace", "obstacle_collision", "slack", "wrench_infeasible"],
    )
    causes = [
        [cause for cause in ("obstacle_collision", "slack", "wrench_infeasible") if _failed(infos, cause)]
        for infos in terminations
    ]
    assert any(causes), f"no episode was ended by a check: {causes}"


def _failed(infos, cause):
    """Whether the check `cause` (a termination cause) failed in a parallel env's infos."""
    if cause == "slack":
        return any(info["slack"] for info in infos.values())
    if cause == "wrench_infeasible":
        return not infos["cable_0"]["wrench_feasible"]
    return infos["cable_0"][cause]


def test_outputs_are_views_overwritten_in_place_unless_copied():
    batch = marl.make_batch(num_envs=4, seed=0)
    obs0, infos0 = batch.reset()
    actions = np.full((4, 4), 0.05, np.float32)
    obs1, rewards1, *_ , infos1 = batch.step(actions)
    assert obs1 is obs0 and infos1 is infos0  # the same buffers, refilled
    assert obs1.dtype == np.float32 and obs1.shape == (4, 4, 6) and obs1.flags.c_contiguous
    assert rewards1.shape == (4, 4) and rewards1.dtype == np.float64
    before = obs1.copy()
    batch.step(actions)
    assert not np.array_equal(before, obs1), "the view shows the new step"
    copying = marl.make_batch(num_envs=4, seed=0, copy=True)
    first, _ = copying.reset()
    second, *_ = copying.step(actions)
    assert not np.shares_memory(first, second)
    np.testing.assert_array_equal(second, before)  # same seed, same actions: same step


def test_views_keep_the_batch_alive():
    obs, infos = marl.make_batch(num_envs=2, seed=1).reset()
    del infos
    import gc

    gc.collect()
    assert np.isfinite(obs).all() and obs.shape == (2, 4, 6)


def test_shapes_of_outputs_and_infos(robot_name):
    robot = marl.Robot(robot_name)
    n, dof, num_envs = robot.n_cables, robot.dof, 3
    batch = marl.make_batch(robot=robot_name, num_envs=num_envs, seed=0)
    batch.reset()
    obs, rewards, terminated, truncated, infos = batch.step(np.zeros((num_envs, n), np.float32))
    assert obs.shape == (num_envs, n, 6)
    assert rewards.shape == terminated.shape == truncated.shape == (num_envs, n)
    assert terminated.dtype == truncated.dtype == np.bool_
    for key in ("ee_position", "ee_velocity", "target_position"):
        assert infos[key].shape == (num_envs, dof), key
    for key in ("tracking_error", "min_cable_distance", "capacity_margin"):
        assert infos[key].shape == (num_envs,) and infos[key].dtype == np.float64, key
    for key in ("interference", "ee_collision", "obstacle_collision", "wrench_feasible"):
        assert infos[key].shape == (num_envs,) and infos[key].dtype == np.bool_, key
    for key in ("cable_length", "target_length", "current", "tension", "set_speed", "saturated", "slack"):
        assert infos[key].shape == (num_envs, n), key
    assert set(INFO_KEYS) <= set(infos)
    assert infos["final_observation"].shape == obs.shape
    assert batch.state().shape == (num_envs, 5 * dof + n)
    assert batch.episode_steps.tolist() == [1] * num_envs


def test_actions_are_validated_and_converted():
    batch = marl.make_batch(num_envs=3, seed=0, max_cycles=100)
    twin = marl.make_batch(num_envs=3, seed=0, max_cycles=100)
    batch.reset()
    twin.reset()
    with pytest.raises(ValueError, match=r"shape \(num_envs, n_cables\) = \(3, 4\).*got \(3, 5\)"):
        batch.step(np.zeros((3, 5), np.float32))
    with pytest.raises(ValueError, match=r"got \(4,\)"):
        batch.step(np.zeros(4, np.float32))
    with pytest.raises(TypeError, match="real numbers"):
        batch.step(np.zeros((3, 4), bool))
    bad = np.zeros((3, 4), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"env 1, agent cable_2 is not finite \(NaN\)"):
        batch.step(bad)
    bad[1, 2] = -np.inf
    with pytest.raises(ValueError, match=r"env 1, agent cable_2 is not finite"):
        batch.step(bad)
    assert batch.episode_steps.tolist() == [0, 0, 0], "a rejected step moves no env"
    # Out of range is clipped; float64, lists, (N, n, 1) and Fortran order are converted.
    wild = np.array([[7.0, -3.0, 1.5, 0.2]] * 3)
    clipped = np.clip(wild, -1, 1).astype(np.float32)
    a = batch.step(wild)[0].copy()
    b = twin.step(clipped)[0].copy()
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(batch.step(clipped.tolist())[0], twin.step(clipped[..., None])[0])
    np.testing.assert_array_equal(batch.step(np.asfortranarray(clipped))[0], twin.step(clipped)[0])


def test_thread_count_does_not_change_results():
    def run(num_threads):
        batch = marl.make_batch(robot="cdpr8", num_envs=40, seed=3, num_threads=num_threads, max_cycles=20, copy=True)
        rng = np.random.default_rng(1)
        out = [batch.reset()[0]]
        for _ in range(45):
            out.append(batch.step(rng.uniform(-0.3, 0.3, (40, 8)).astype(np.float32))[0])
        return np.stack(out)

    np.testing.assert_array_equal(run(1), run(None))
    np.testing.assert_array_equal(run(1), run(2))


def test_partial_reset_and_no_auto_reset():
    batch = marl.make_batch(num_envs=3, seed=0, max_cycles=2, auto_reset=False)
    assert not batch.auto_reset and "final_observation" not in batch.reset()[1]
    zeros = np.zeros((3, 4), np.float32)
    batch.step(zeros)
    _, _, _, truncated, _ = batch.step(zeros)
    assert truncated.all()
    with pytest.raises(marl.EnvStateError, match="env 0: the episode has ended"):
        batch.step(zeros)
    kept = batch.state()[1].copy()
    batch.reset(env_mask=np.array([True, False, True]))
    np.testing.assert_array_equal(batch.state()[1], kept)
    with pytest.raises(marl.EnvStateError, match="env 1: "):
        batch.step(zeros)
    assert batch.episode_steps.tolist() == [0, 2, 0]
    with pytest.raises(ValueError, match="env_mask must be a boolean array of shape"):
        batch.reset(env_mask=[1, 0, 1])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        marl.make_batch(num_envs=0)
    with pytest.raises(ValueError, match="num_threads"):
        marl.make_batch(num_envs=2, num_threads=0)
    with pytest.raises(marl.ConfigError, match="`mass`"):
        marl.make_batch(num_envs=2, mass=-1.0)
    with pytest.raises(marl.ConfigError, match="reward_mode"):
        marl.make_batch(num_envs=2, reward_mode="selfish")
    with pytest.raises(ValueError, match="seed"):
        marl.make_batch(num_envs=2).reset(seed=-1)


def test_env_seed_is_stable_and_spreads():
    assert marl.env_seed(0, 0) == 0xE220A8397B1DCDAF  # SplitMix64's first output from 0
    seeds = {marl.env_seed(7, i) for i in range(1000)}
    assert len(seeds) == 1000
    assert seeds.isdisjoint(marl.env_seed(8, i) for i in range(1000))


def _step_a_fresh_batch():
    batch = marl.make_batch(num_envs=64, seed=4)
    batch.reset()
    for _ in range(3):
        obs, *_ = batch.step(np.full((64, 4), 0.05, np.float32))
    return obs.tolist()


def test_batches_step_in_a_forked_child():
    """The thread pool a fork copies has no threads: the child steps serially, with the
    same results, instead of hanging."""
    import multiprocessing
    import warnings

    expected = _step_a_fresh_batch()  # starts the thread pool in this process
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # Python >= 3.12 warns about fork with threads
        with multiprocessing.get_context("fork").Pool(1) as pool:
            assert pool.apply_async(_step_a_fresh_batch).get(timeout=120) == expected


_SHAPES = {"scalar": (), "cable": ("n",), "point": ("dof",), "observation": ("n", "obs")}


def test_the_core_env_is_a_row_of_the_batch_for_every_output_field(robot_name):
    """Every field of the core's table has a view in _core.Env.buffers() and
    _core.Batch.buffers() (env axis first), of its dtype and shape; a single env seeded
    env_seed(s, 0) fills them exactly as row 0 of a batch seeded s, winding speeds included."""
    from marl import _core
    from marl.envs.cdpr import OUTPUT_FIELDS

    robot = marl.Robot(robot_name)
    n, dof, obs = robot.n_cables, robot.dof, len(robot.observation_entries)
    sizes = {"n": n, "dof": dof, "obs": obs}
    sizes.update(zip(("central_observation", "state"), _core.central_dims(n, dof)))
    sizes["episode_parameters"] = len(robot.episode_parameter_names)
    env = _core.Env(robot._core, "collaborative", "spiral", 1000, marl.env_seed(9, 0))
    batch = _core.Batch(robot._core, "collaborative", "spiral", 1000, 9, 2)
    single, rows = env.buffers(), batch.buffers()
    names = [f["name"] for f in OUTPUT_FIELDS]
    assert list(single) == list(rows) == names
    assert {"winding_speed", "cable_length", "target_position", "action"} <= set(names)
    for field in OUTPUT_FIELDS:
        shape = tuple(sizes[s] for s in _SHAPES.get(field["shape"], (field["shape"],)))
        dtype = {"f32": np.float32, "f64": np.float64, "bool": np.bool_}[field["dtype"]]
        assert single[field["name"]].shape == shape and single[field["name"]].dtype == dtype, field
        assert rows[field["name"]].shape == (2, *shape) and rows[field["name"]].dtype == dtype, field
    env.reset()
    batch.reset()
    hold = single["set_speed"] / robot.speed_limit  # the static hold the reset starts in
    moved = False
    for step in range(40):
        actions = (hold + 0.05 * np.sin(step + np.arange(n))).astype(np.float32)
        env.step(actions.astype(np.float64))
        batch.step(np.stack([actions, actions]))
        for name in names:
            assert np.array_equal(single[name], rows[name][0], equal_nan=True), f"{name} at step {step}"
        moved |= bool(np.abs(single["winding_speed"]).max() > 1e-6)
    assert moved, "the cables should wind"


def test_info_keys_come_from_the_core_field_table():
    """Python lists no output: the info keys are the core's info fields, in table order,
    then the episode's draws; the robot-wide ones are those not per cable."""
    from marl.envs.cdpr import EPISODE_INFO_KEYS, OUTPUT_FIELDS

    info_fields = [f for f in OUTPUT_FIELDS if f["info"]]
    assert INFO_KEYS == (*(f["name"] for f in info_fields), *EPISODE_INFO_KEYS)
    assert {f["name"] for f in info_fields if f["shape"] != "cable"} <= set(ROBOT_INFO_KEYS)
    assert not {f["name"] for f in info_fields if f["shape"] == "cable"} & set(ROBOT_INFO_KEYS)
    assert all(f["doc"] and f["dtype"] in ("f32", "f64", "bool") for f in OUTPUT_FIELDS)


def test_core_env_views_are_zero_copy():
    from marl import _core

    robot = marl.Robot("cdpr4")
    env = _core.Env(robot._core, "collaborative", "random", 1000, 0)
    views = env.buffers()
    env.reset()
    before = views["cable_length"].copy()
    env.step(np.full(4, 0.3))
    assert not np.array_equal(before, views["cable_length"]), "the view shows the new step"
    assert np.shares_memory(views["state"], env.buffers()["state"])


def test_the_core_env_converts_its_infos_to_fresh_python_objects(robot_name):
    """copy_infos and cable_infos (what the PettingZoo and gymnasium envs build their infos
    with) give the values of the buffers' info views, as new objects of their types:
    arrays of the view's dtype and shape, Python floats and bools for scalars and per
    cable; a cable out of range is refused."""
    from marl import _core
    from marl.envs.cdpr import OUTPUT_FIELDS

    robot = marl.Robot(robot_name)
    n = robot.n_cables
    env = _core.Env(robot._core, "collaborative", "spiral", 1000, 3)
    views = env.buffers()
    env.reset()
    env.step(np.full(n, 0.2))
    fields = [f for f in OUTPUT_FIELDS if f["info"]]
    copies: dict = {}
    env.copy_infos(copies)
    assert list(copies) == [f["name"] for f in fields]
    robot_wide: dict = {}
    env.copy_infos(robot_wide, cables=False)
    assert list(robot_wide) == [f["name"] for f in fields if f["shape"] != "cable"]
    for f in fields:
        view, value = views[f["name"]], copies[f["name"]]
        if f["shape"] == "scalar":
            assert type(value) is type(view.item()) and value == view.item(), f
        else:
            assert value.dtype == view.dtype and value.shape == view.shape, f
            assert np.array_equal(value, view) and not np.shares_memory(value, view), f
    template = {"kept": 1}
    extra = [("episode_x", [f"x{k}" for k in range(n)])]
    per_cable = env.cable_infos(template, extra)
    assert len(per_cable) == n and template == {"kept": 1}
    cable_fields = [f["name"] for f in fields if f["shape"] == "cable"]
    for k, info in enumerate(per_cable):
        assert list(info) == ["kept", *cable_fields, "episode_x"] and info["episode_x"] == f"x{k}"
        for name in cable_fields:
            expected = views[name].tolist()[k]
            assert type(info[name]) is type(expected) and info[name] == expected, name
    assert [i["cable_length"] for i in env.cable_infos({}, extra, [n - 1, 0])] == views["cable_length"][[n - 1, 0]].tolist()
    with pytest.raises(ValueError, match=f"cable {n} is out of range"):
        env.cable_infos({}, [], [n])
