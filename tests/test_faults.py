"""Cable failures through every env API (docs/faults.md, docs/model.md §10): a broken
cable's agent leaves the PettingZoo envs (the API tests pass), the batch and torchrl env
carry the alive mask with zeroed observations and rewards, the batch replays parallel
envs under env_seed, and bad fault specs are rejected with the field named."""

import copy

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test
from pettingzoo.utils import parallel_to_aec

import marl

BREAK_3 = {"scheduled": [{"cable": 3, "kind": "break", "time": 0.1}]}
RANDOM = {"random": {"probability": 0.7, "time": [0.0, 0.2]}, "scheduled": [{"cable": 0, "kind": "stuck", "time": 0.05}]}


def test_a_broken_cables_agent_leaves_the_parallel_env():
    env = marl.parallel_env(robot="cdpr8", trajectory="noisy_fixed", max_cycles=40, faults=BREAK_3)
    env.reset(seed=0)
    for step in range(1, 41):
        live = list(env.agents)
        obs, rewards, terminations, truncations, infos = env.step({a: np.zeros(1, np.float32) for a in live})
        assert set(obs) == set(rewards) == set(terminations) == set(infos) == set(live)
        if step <= 10:
            assert "cable_3" in env.agents and not terminations["cable_3"]
            assert infos["cable_3"]["alive"] and infos["cable_3"]["fault_time"] == -1.0
        elif step == 11:  # the failure at 0.1 s acts in the step that starts then
            assert terminations["cable_3"] and "cable_3" not in env.agents
            info = infos["cable_3"]
            assert not info["alive"] and info["fault_kind"] == 1.0 and info["fault_time"] == pytest.approx(0.1)
            assert np.any(obs["cable_3"]) and rewards["cable_3"] == 0.0  # its final observation
            assert not any(terminations[a] for a in live if a != "cable_3")
        else:
            assert "cable_3" not in live and not np.any(env._buffers["observation"][3])
        if not env.agents:
            break
    with pytest.raises(ValueError, match="left"):
        env.reset(seed=0)
        for _ in range(11):
            env.step({a: 0.0 for a in env.agents})
        env.step({a: 0.0 for a in env.possible_agents[:-1]})


@pytest.mark.parametrize("robot", ["cdpr8", "cdpr12"])
def test_pettingzoo_api_tests_pass_with_faults(robot):
    parallel_api_test(marl.parallel_env(robot=robot, faults=RANDOM), num_cycles=300)
    api_test(parallel_to_aec(marl.parallel_env(robot=robot, faults=RANDOM)), num_cycles=200)
    api_test(marl.env(robot=robot, faults=BREAK_3), num_cycles=100)


def test_batch_masks_dead_cables_and_replays_parallel_envs():
    faults = {"random": {"probability": 1.0, "time": [0.0, 0.1]}}
    num_envs, seed = 3, 4
    batch = marl.make_batch(robot="cdpr12", num_envs=num_envs, trajectory="noisy_fixed", max_cycles=30, seed=seed, faults=faults)
    envs = [marl.parallel_env(robot="cdpr12", trajectory="noisy_fixed", max_cycles=30, faults=faults) for _ in range(num_envs)]
    batch.reset()
    for i, env in enumerate(envs):
        env.reset(seed=marl.env_seed(seed, i))
    rng = np.random.default_rng(0)
    left = np.zeros((num_envs, batch.n_cables), dtype=bool)  # broke before this step
    for step in range(25):
        actions = rng.uniform(-0.05, 0.05, size=(num_envs, batch.n_cables)).astype(np.float32)
        obs, rewards, terminated, truncated, infos = batch.step(actions)
        alive = infos["alive"]
        assert not np.any(obs[left]) and not np.any(rewards[~alive])
        left = ~alive.copy()
        for i, env in enumerate(envs):
            p_obs, p_rewards, p_term, _, p_infos = env.step({a: actions[i, k] for k, a in enumerate(env.possible_agents) if a in env.agents})
            for agent in p_obs:
                k = env.possible_agents.index(agent)
                assert np.array_equal(obs[i, k], p_obs[agent]), (step, i, agent)
                assert rewards[i, k] == p_rewards[agent]
                assert alive[i, k] == p_infos[agent]["alive"]
                assert infos["fault_time"][i, k] == p_infos[agent]["fault_time"]
    # Probability 1 within the first 0.1 s: every env lost one cable.
    assert (~batch._infos["alive"]).sum(axis=1).tolist() == [1] * num_envs


def test_torchrl_env_carries_the_mask():
    from torchrl.envs.utils import check_env_specs

    from marl.torchrl import CDPREnv

    env = CDPREnv(robot="cdpr8", num_envs=2, trajectory="noisy_fixed", max_cycles=20, seed=1, faults=BREAK_3)
    assert ("cable", "mask") in env.observation_spec.keys(True)
    rollout = env.rollout(15)
    mask = rollout["next", "cable", "mask"]
    assert mask.shape == (2, 15, 8)
    assert mask[:, :10].all() and not mask[:, 10:, 3].any() and mask[:, 10:, [0, 1, 2, 4, 5, 6, 7]].all()
    assert rollout["next", "cable", "observation"][:, 10, 3].any(-1).all()  # its final observation, then zeros
    assert not rollout["next", "cable", "observation"][:, 11:, 3].any()
    assert not rollout["next", "cable", "reward"][:, 10:, 3].any()
    check_env_specs(env)


def test_gymnasium_env_reports_the_mask():
    env = marl.single_agent_env(robot="cdpr8", trajectory="noisy_fixed", max_cycles=20, faults=BREAK_3)
    env.reset(seed=0)
    for _ in range(11):
        _, reward, terminated, _, info = env.step(np.zeros(8, np.float32))
    assert info["alive"].tolist() == [True, True, True, False, True, True, True, True]
    assert reward < 0.0 and not terminated  # the others' shared reward, not the broken one's zero


def test_a_copy_continues_with_its_failures():
    env = marl.parallel_env(robot="cdpr8", trajectory="noisy_fixed", max_cycles=60, faults=RANDOM)
    env.reset(seed=3)
    for _ in range(12):
        env.step({a: 0.01 for a in env.agents})
    twin = copy.deepcopy(env)
    assert twin.agents == env.agents
    for _ in range(20):
        if not env.agents:
            break
        actions = {a: 0.02 for a in env.agents}
        a, b = env.step(actions), twin.step(actions)
        assert a[1] == b[1] and a[2] == b[2]


@pytest.mark.parametrize(
    ("faults", "field"),
    [
        ({"scheduled": [{"cable": 8, "kind": "break", "time": 1.0}]}, "faults.scheduled[0].cable"),
        ({"scheduled": [{"cable": 1, "kind": "break", "time": -1.0}]}, "faults.scheduled[0].time"),
        ({"scheduled": [{"cable": 1, "kind": "melt", "time": 1.0}]}, "faults.scheduled[0].kind"),
        ({"random": {"probability": 2.0, "time": [0.0, 1.0]}}, "faults.random.probability"),
    ],
)
def test_bad_fault_specs_name_the_field(faults, field):
    with pytest.raises(marl.ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        marl.parallel_env(robot="cdpr8", faults=faults)


@pytest.mark.parametrize(
    ("spec", "part"),
    [
        ("cable_3:break", "not cable_K:KIND@TIME"),
        ("cable3:break@2.0", "the cable 'cable3'"),
        ("cable_3:snap@2.0", "unknown kind 'snap'"),
        ("cable_3:break@soon", "the time 'soon'"),
        ("cable_3:break=0.5@2.0", "only weak takes a factor"),
        ("cable_1:break@1.0,cable_2:weak=x@1.0", "the factor 'x'"),
    ],
)
def test_fault_specs_name_the_bad_part(spec, part):
    from marl.eval.faults import parse_fault

    with pytest.raises(ValueError, match=part):
        parse_fault(spec)


def test_parse_fault_gives_the_scheduled_failures():
    from marl.eval.faults import failure_time, parse_fault

    assert parse_fault("none") == []
    assert parse_fault("cable_3:break@2.0, cable_0:weak=0.3@1.5") == [
        {"cable": 3, "kind": "break", "time": 2.0},
        {"cable": 0, "kind": "weak", "time": 1.5, "factor": 0.3},
    ]
    assert failure_time("cable_3:break@2.0,cable_0:stuck@1.5") == 1.5


def test_evaluate_and_report_cable_failures(tmp_path, capsys):
    from marl.cli import main

    out = tmp_path / "faults"
    code = main(
        ["evaluate", "--controller", "pid", "pid_known", "--robot", "cdpr8", "--trajectory", "spiral", "--j-max", "3",
         "--fault", "cable_3:break@1.0", "--fault", "none", "--out", str(out), "--no-plots", "--no-steps", "--quiet"]
    )
    assert code == 0
    import pandas as pd

    summary = pd.read_csv(out / "summary.csv", keep_default_na=False, na_values=[""])
    assert sorted(set(summary["fault"])) == ["cable_3:break@1.0", "none"]
    failed = summary[summary["fault"] != "none"]
    assert failed["error_before_fault_median_m"].notna().all() and failed["error_after_fault_median_m"].notna().all()
    assert summary.loc[summary["fault"] == "none", "error_after_fault_median_m"].isna().all()
    report = tmp_path / "report.md"
    assert main(["report", "--results", str(out), "--trained-robot", "cdpr8", "--out", str(report)]) == 0
    text = report.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| cable failure"))
    assert "not run" not in row
    assert "of 1 finished; median error before the failure" in text
    # A bad condition names its bad part, before anything runs.
    assert main(["evaluate", "--fault", "cable_3:break@x", "--out", str(tmp_path / "bad"), "--quiet"]) == 2
    assert "the time 'x'" in capsys.readouterr().err


def test_evaluations_say_whether_the_rest_of_the_path_can_be_held(tmp_path):
    """cdpr8's insect track cannot be held without cable 0 from the break on (the core's
    check with the failure in effect), with cable 4 gone it can; NaN without a failure. The
    before/after picture is drawn."""
    import matplotlib.image

    summary = marl.eval.evaluate(
        "pid_known", robots="cdpr8", trajectories="insect", faults=["cable_0:break@2.0", "cable_4:break@2.0", "none"],
        max_cycles=600, out=tmp_path, step_records=False, progress=False,
    ).set_index("fault")["path_unholdable_after_fault_share"]
    assert summary["cable_0:break@2.0"] > 0 and summary["cable_4:break@2.0"] == 0 and np.isnan(summary["none"])
    image = matplotlib.image.imread(tmp_path / "plots" / "violin_faults_cdpr8_m1_ideal_pn0.png")
    assert image.ndim == 3 and np.ptp(image[..., :3]) > 0.5


def test_a_workspace_map_after_a_failure(tmp_path, capsys):
    """A map after a break holds less of the workspace, says so and is named for it; the
    LP, which models no failure, is refused naming the setting."""
    from marl.cli import main

    without = marl.workspace.analyze(marl.Robot("cdpr8", faults=BREAK_3), 0.2, progress=False)
    intact = marl.workspace.analyze("cdpr8", 0.2, progress=False)
    assert without.failures == ("cable_3 break",) and intact.failures == ()
    assert without.wrench_feasible.mean() < intact.wrench_feasible.mean()
    with pytest.raises(marl.ConfigError, match="method"):
        marl.workspace.analyze(marl.Robot("cdpr8", faults=BREAK_3), 0.2, method="lp", progress=False)
    assert main(["workspace", "--robot", "cdpr8", "--fault", "cable_3:break@0", "--resolution", "0.2",
                 "--out", str(tmp_path), "--quiet"]) == 0
    assert "After cable_3:break@0" in capsys.readouterr().out
    assert (tmp_path / "cdpr8__fcable_3-break-0.png").exists()


def test_the_fault_table_of_results_md_is_what_its_command_prints():
    import importlib.util
    import shlex
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "results.md").read_text()
    lines = [line for line in text.splitlines() if line.startswith("python scripts/fault_table.py ")]
    assert len(lines) == 3
    spec = importlib.util.spec_from_file_location("fault_table", root / "scripts" / "fault_table.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    for line in lines:
        words = shlex.split(line)[2:]
        folders = [str(root / f) for f in words if not f.startswith("--")]
        if "--unholdable" in words:
            expected = script.unholdable_table(folders)
        elif "--intact" in words:
            expected = script.intact_table(folders)
        else:
            expected = script.fault_table(folders)
        start = text.index("\n|", text.index(line)) + 1
        end = text.find("\n\n", start)
        assert text[start:end].strip() == expected, line
