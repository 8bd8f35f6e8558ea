"""The evaluation harness (marl.eval): the PID baseline, statistics, artefacts, report."""

import json

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from scipy.stats import mannwhitneyu

import marl
from marl.eval import (
    CallableController,
    Controller,
    IncompatibleRobotError,
    PIDController,
    compare_to_baseline,
    controller_from_spec,
    evaluate,
    mark,
    run_evaluation,
)
from marl.eval.report import robustness_table, write_report
from marl.rollout import CableLengthController

#: Mean tracking error of the shipped PID on cdpr4's spiral with j_max 12 stays below
#: this (the same bound as rust/cdpr/tests/control.rs; measured value in docs/results.md).
SPIRAL12_MEAN_ERROR_BOUND_M = 0.018


def naive(name="naive"):
    """A second controller to compare with the PID: the per-cable law of marl.rollout."""
    return CallableController(CableLengthController(), per_cable=True, name=name)


class RecordingPID(Controller):
    """The PID, recording the currents each command asks for."""

    name = "pid"
    uses_pose_estimate = True

    def __init__(self):
        self.pid = PIDController()
        self.commanded = []

    def reset(self, robot, *, seeds=(0,), pose_noise_std=0.0):
        self.pid.reset(robot, seeds=seeds, pose_noise_std=pose_noise_std)

    def act(self, batch):
        actions = self.pid.act(batch)
        self.commanded.append(self.pid.commanded_current.copy())
        return actions


def test_pid_tracks_the_real_robot_safe_spiral_within_the_current_limits():
    controller = RecordingPID()
    evaluation = run_evaluation(controller, "cdpr4", "spiral", j_max=12, progress=False)
    (run,) = evaluation.runs
    assert run.status == "completed" and run.tracking_error.size == 960
    assert run.tracking_error.mean() < SPIRAL12_MEAN_ERROR_BOUND_M
    commanded = np.concatenate(controller.commanded)
    robot = marl.Robot("cdpr4")
    assert commanded.shape == (960, 4)
    assert commanded.min() >= robot.current_limits[0] and commanded.max() <= robot.current_limits[1]
    assert not run.saturated.any()  # the env never had to clip a PID command
    summary = evaluation.summary.iloc[0]
    assert summary["saturation_share"] == 0.0
    assert summary["error_mean_m"] == pytest.approx(run.tracking_error.mean())


def test_the_same_pid_drives_every_shipped_robot():
    summary = evaluate("pid", marl.shipped_robots(), "cardioid", max_cycles=300, progress=False)
    assert list(summary["robot"]) == marl.shipped_robots()
    assert (summary["status"] == "completed").all()
    assert (summary["error_mean_m"] < 0.1).all(), summary[["robot", "error_mean_m"]]


def test_statistics_agree_with_scipy():
    evaluation = run_evaluation(["pid", naive()], "cdpr4", ["spiral", "cardioid"], max_cycles=200, progress=False)
    table = compare_to_baseline(evaluation.runs)
    assert len(table) == 2
    for _, row in table.iterrows():
        errors = {r.controller: r.tracking_error for r in evaluation.runs if r.trajectory == row["trajectory"]}
        less = mannwhitneyu(errors["pid"], errors["naive"], alternative="less")
        greater = mannwhitneyu(errors["pid"], errors["naive"], alternative="greater")
        assert row["u_statistic"] == less.statistic
        assert row["p_less"] == less.pvalue and row["p_greater"] == greater.pvalue
        assert row["mark"] == mark(less.pvalue, greater.pvalue)


@pytest.mark.parametrize(
    ("p_less", "p_greater", "expected"),
    [(1e-5, 1.0, "-***"), (0.005, 0.995, "-**"), (0.03, 0.97, "-*"), (0.5, 0.5, "n.s."), (0.9999, 2e-4, "+***"), (0.99, 0.008, "+**"), (0.96, 0.04, "+*")],
)
def test_star_notation(p_less, p_greater, expected):
    assert mark(p_less, p_greater) == expected


@pytest.fixture(scope="module")
def small_results(tmp_path_factory):
    """A small evaluation written to disk: PID and the naive controller on cdpr4 (two
    masses) and cdpr8, every default trajectory, 150 steps."""
    out = tmp_path_factory.mktemp("results")
    summary = evaluate(
        ["pid", naive()], ["cdpr4", "cdpr8"], masses=[1.0, 1.45], max_cycles=150, out=out, progress=False
    )
    return out, summary


def test_artifacts_are_written_with_seeds_and_configuration(small_results):
    out, summary = small_results
    assert len(summary) == 2 * 2 * 2 * 4  # controllers x robots x masses x trajectories
    assert (pd.read_csv(out / "summary.csv")["seed"] == 0).all()
    config = json.loads((out / "config.json").read_text())
    assert config["seeds"] == [0] and config["controllers"]["pid"]["settings"]["kp"] > 0
    assert sorted(p.name for p in (out / "robots").iterdir())[0].startswith("cdpr4__m1.45")
    steps = sorted((out / "steps").iterdir())
    assert len(steps) == len(summary)
    first_line = steps[0].read_text().splitlines()[0]
    assert json.loads(first_line.lstrip("# "))["seed"] == 0
    records = pd.read_csv(steps[0], comment="#")
    assert len(records) == 150 and {"error_m", "current_a_0", "set_speed_rps_3", "saturated_0"} <= set(records.columns)
    text = (out / "summary.md").read_text()
    assert "Mann-Whitney" in text and "| pid | cdpr4 |" in text and "naive" in text
    assert len(pd.read_csv(out / "mann_whitney.csv")) == 16


def test_plots_are_produced_and_not_blank(small_results):
    out, _ = small_results
    pictures = sorted((out / "plots").iterdir())
    assert len(pictures) == 2 * 4  # violin + paths for each of 2 robots x 2 masses
    for picture in pictures:
        image = matplotlib.image.imread(picture)[..., :3]
        non_white = (image < 0.9).any(axis=-1).mean()
        assert non_white > 0.02, f"{picture.name} is nearly blank"


def test_a_rerun_with_the_same_seeds_gives_identical_summaries(tmp_path):
    for folder in ("a", "b"):
        evaluate(["pid", naive()], "cdpr4", ["noisy_fixed", "insect"], seeds=[3, 4], max_cycles=120, out=tmp_path / folder, plots=False, progress=False)
    for name in ("summary.csv", "mann_whitney.csv", "config.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    summary = pd.read_csv(tmp_path / "a" / "summary.csv")
    noisy = summary[(summary["trajectory"] == "noisy_fixed") & (summary["controller"] == "pid")]
    assert noisy["error_mean_m"].nunique() == 2  # the seeds draw different noisy targets


def test_pose_noise_applies_to_the_pid_only():
    summary = evaluate(["pid", naive()], "cdpr4", "cardioid", pose_noise=[0.0, 0.01], max_cycles=200, progress=False)
    by = summary.set_index(["controller", "pose_noise_m"])["error_mean_m"]
    assert by[("pid", 0.01)] > by[("pid", 0.0)]
    assert by[("naive", 0.01)] == by[("naive", 0.0)]


def test_robustness_report_marks_come_from_runs(small_results, tmp_path):
    out, _ = small_results
    table = robustness_table(pd.read_csv(out / "summary.csv"), error_bound=1.0).set_index("condition")
    assert table.loc["trained configuration", "pid"] == "✓"
    assert table.loc["noisy fixed target", "pid"] == "✓"
    assert table.loc["different mass", "pid"] == "✓"
    assert table.loc["different number of cables", "pid"] == "✓"
    assert table.loc["error in position estimation", "pid"] == "not run"
    assert table.loc["model mismatch", "pid"] == "not run"
    strict = robustness_table(pd.read_csv(out / "summary.csv"), error_bound=1e-6).set_index("condition")
    assert strict.loc["trained configuration", "pid"] == "×"
    assert "over the bound" in strict.loc["trained configuration", "pid (numbers)"]
    path = write_report([out], tmp_path / "report.md")
    text = path.read_text()
    assert "Pass rule" in text and "not run" in text and "worst mean error" in text


def test_pid_ff_spec_feeds_the_target_velocity_forward():
    summary = evaluate(["pid", controller_from_spec("pid_ff")], "cdpr4", "cardioid", max_cycles=300, progress=False)
    errors = dict(zip(summary["controller"], summary["error_mean_m"]))
    # The feed-forward removes most of the PID's lag on the moving target.
    assert errors["pid_ff"] < 0.5 * errors["pid"]


def test_pid_spec_takes_settings():
    proportional = controller_from_spec("p=pid:ki=0,kd=0")
    assert (proportional.name, proportional.config["ki"], proportional.config["kd"]) == ("p", 0.0, 0.0)
    assert controller_from_spec("pid_ff:kp=50").config["feedforward"] == 1.0
    assert controller_from_spec("pid:pose_bias=[0.01,0,0]").config["pose_bias"] == [0.01, 0.0, 0.0]
    # A NAME= prefix is optional where a setting or a path holds '='.
    assert controller_from_spec("pid:kp=50").name == "pid"
    summary = evaluate(["pid", proportional], "cdpr4", "cardioid", max_cycles=300, progress=False)
    errors = dict(zip(summary["controller"], summary["error_mean_m"]))
    # Without its integral and derivative terms the PID lags the moving target more.
    assert errors["p"] > 1.5 * errors["pid"]
    with pytest.raises(marl.ConfigError, match="`kq`: unknown field"):
        controller_from_spec("pid:kq=1")
    with pytest.raises(marl.ConfigError, match="`kp`: invalid type"):
        controller_from_spec("pid:kp=fast")
    with pytest.raises(ValueError, match="write the settings as KEY=VALUE"):
        controller_from_spec("pid:kp")
    with pytest.raises(ValueError, match="cannot read the settings 'kp=\\[1,2'"):
        controller_from_spec("pid:kp=[1,2")


def test_bad_input_gives_clear_errors():
    with pytest.raises(ValueError, match="unknown controller 'pdi'"):
        controller_from_spec("pdi")
    with pytest.raises(marl.ConfigError, match='unknown robot "cdpr5"'):
        evaluate("pid", "cdpr5", "spiral", progress=False)
    with pytest.raises(marl.ConfigError, match='unknown trajectory "spirale"'):
        evaluate("pid", "cdpr4", "spirale", progress=False)
    with pytest.raises(marl.ConfigError, match="mass"):
        evaluate("pid", "cdpr4", "spiral", masses=[-1.0], progress=False)
    with pytest.raises(marl.ConfigError, match="`dynamics`.*rigid"):
        evaluate("pid", "cdpr4", "spiral", dynamics="rigid", progress=False)
    with pytest.raises(marl.ConfigError, match="kp"):
        PIDController(kp=-2.0)
    with pytest.raises(marl.ConfigError, match="unknown field `kq`"):
        PIDController(kq=2.0)
    with pytest.raises(ValueError, match="unique"):
        evaluate(["pid", "pid"], "cdpr4", "spiral", progress=False)
    wrong_shape = CallableController(lambda batch: np.zeros(3), name="short")
    with pytest.raises(ValueError, match=r"cannot reshape|shape"):
        evaluate(wrong_shape, "cdpr4", "spiral", max_cycles=5, progress=False)
    nan = CallableController(lambda batch: np.full((1, 4), np.nan), name="nan")
    with pytest.raises(ValueError, match="'nan' returned non-finite actions for cables"):
        evaluate(nan, "cdpr4", "spiral", max_cycles=5, progress=False)


def test_the_pid_never_imports_torch():
    import subprocess
    import sys

    code = "import sys, marl.eval; marl.eval.evaluate('pid', 'cdpr4', 'spiral', max_cycles=10, progress=False); print('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


def test_incompatible_controllers_are_recorded_when_asked():
    class FourCablesOnly(Controller):
        name = "four"

        def reset(self, robot, *, seeds=(0,), pose_noise_std=0.0):
            if robot.n_cables != 4:
                raise IncompatibleRobotError(f"built for 4 cables, {robot.name} has {robot.n_cables}")

        def act(self, batch):
            return np.zeros((1, 4))

    with pytest.raises(IncompatibleRobotError, match="cdpr8 has 8"):
        evaluate(FourCablesOnly(), "cdpr8", "spiral", progress=False)
    summary = evaluate(FourCablesOnly(), ["cdpr4", "cdpr8"], "spiral", max_cycles=10, on_incompatible="record", progress=False)
    assert list(summary["status"]) == ["completed", "incompatible"]
    assert summary["steps"].tolist() == [10, 0] and np.isnan(summary["error_mean_m"].iloc[1])


def test_summary_reports_how_much_of_the_path_the_current_limits_allow():
    """The spiral at 2 kg on cdpr4 needs more force than the current limits give on over
    a third of its points (the mass row of table 5.1); noisy_fixed has no path."""
    summary = evaluate("pid", "cdpr4", ["spiral", "noisy_fixed"], masses=[1.0, 2.0], j_max=12, max_cycles=20, progress=False)
    share = summary.set_index(["trajectory", "mass_kg"])["path_infeasible_share"]
    assert share["spiral", 2.0] > 0.3 > share["spiral", 1.0]
    assert np.isnan(share["noisy_fixed", 1.0])
    nominal = summary.set_index(["trajectory", "mass_kg"])["error_nominal_mean_m"]
    assert np.isnan(nominal["spiral", 1.0]) and nominal["noisy_fixed", 1.0] >= 0


def test_current_floor_bounds_the_current_and_is_left_out_where_it_bounds_nothing():
    """No controller draws less than the floor of the path it took; the PID on cdpr4's
    cardioid comes within about 2 % of the floor within the current limits (its lower
    cables sit near the lower limit), and that floor lies above the one that lets slack
    cables carry nothing; a standing-still target has a floor at its hold; elastic cables
    and cable failures, where the floor bounds nothing, report NaN."""
    summary = evaluate(["pid", naive()], "cdpr4", ["cardioid", "noisy_fixed"], progress=False)
    for _, row in summary.iterrows():
        assert 0.3 < row["current_floor_a"] < row["current_mean_a"], row.to_dict()
        assert row["current_floor_a"] < row["current_floor_within_limits_a"] - 0.1, row.to_dict()
    pid = summary.set_index(["controller", "trajectory"]).loc["pid"]
    assert pid.loc["cardioid", "current_floor_within_limits_a"] == pytest.approx(pid.loc["cardioid", "current_mean_a"], rel=0.03)
    assert pid.loc["cardioid", "target_current_floor_a"] == pytest.approx(pid.loc["cardioid", "current_floor_a"], rel=0.02)
    assert np.isnan(pid.loc["noisy_fixed", "target_current_floor_a"])
    other = evaluate("pid", "cdpr8", "cardioid", dynamics="elastic", faults=["none", "cable_0:break@0.5"], max_cycles=100, progress=False)
    floors = ["current_floor_a", "current_floor_within_limits_a", "target_current_floor_a", "target_current_floor_within_limits_a"]
    assert other[floors].isna().all().all()


def _alone(robot, trajectory, seed, act, steps):
    """One run stepped alone, as the harness stepped runs before it batched them: a core
    env reset with the run's seed, ``act(outputs)`` giving each step's actions."""
    env = marl.envs.spec.EnvSpec.build(robot, "collaborative", trajectory, steps).core_env(0)
    out = env.buffers()
    env.reset(seed)
    records = {name: [] for name in ("tracking_error", "ee_position", "current", "tension", "action", "saturated")}
    while True:
        env.step(act(out))
        for name, values in records.items():
            values.append(out[name].copy())
        if out["terminated"] or out["truncated"]:
            return {name: np.array(values) for name, values in records.items()}, bool(out["terminated"])


def test_batched_runs_equal_runs_stepped_alone():
    """Every run of a batched evaluation (PID rows of one batch with different seeds and
    pose noise, PID rows that terminate early, a Python controller beside them) records
    what the same run stepped alone reports, bit for bit."""
    evaluation = run_evaluation(
        ["pid", naive()], "cdpr4", ["spiral", "noisy_fixed"], masses=[1.0, 2.0], seeds=[0, 4], pose_noise=[0.0, 0.003],
        max_cycles=700, progress=False,
    )  # fmt: skip
    assert len(evaluation.runs) == 2 * 2 * 2 * 2 * 2
    assert {run.status for run in evaluation.runs} == {"completed", "terminated"}
    law = CableLengthController()
    for run in evaluation.runs:
        robot = marl.Robot("cdpr4", mass=run.mass_kg)
        if run.controller == "pid":
            settings = {"pose_noise_std": run.pose_noise_m} if run.pose_noise_m else None
            pid = marl._core.PidController(robot._core, settings, run.seed)

            def act(out, pid=pid):
                return pid.act(out["cable_length"], out["winding_speed"], out["target_position"].copy())
        else:

            def act(out):
                return law(out["observation"]).reshape(-1).astype(np.float64)

        records, terminated = _alone(robot, run.trajectory, run.seed, act, 700)
        assert run.status == ("terminated" if terminated else "completed"), run.run_id
        for name, values in records.items():
            recorded = getattr(run, name)
            assert recorded.dtype == values.dtype and recorded.flags.c_contiguous, (run.run_id, name)
            np.testing.assert_array_equal(recorded, values, err_msg=f"{run.run_id} {name}")


def test_a_controller_with_state_runs_its_runs_one_after_another():
    """A controller that is not stateless is reset for one run and stepped to its end
    before the next run's reset; a stateless one is stepped with all of its runs."""
    events = []

    class Counting(Controller):
        name = "counting"

        def reset(self, robot, *, seeds=(0,), pose_noise_std=0.0):
            events.append(("reset", seeds))

        def act(self, batch):
            events.append(("act", batch.batch_size))
            return np.zeros((1, 4))

    run_evaluation(Counting(), "cdpr4", "spiral", seeds=[1, 2], max_cycles=3, progress=False)
    assert events == [("reset", (1,)), *[("act", 1)] * 3, ("reset", (2,)), *[("act", 1)] * 3]
    Counting.stateless = True
    events.clear()
    run_evaluation(Counting(), "cdpr4", "spiral", seeds=[1, 2], max_cycles=3, progress=False)
    assert events == [("reset", (1,)), ("reset", (2,)), *[("act", 1)] * 6]


def test_a_pid_subclass_that_overrides_act_runs_through_its_act():
    """The core's PID stands in for PIDController only while its act is the shipped one."""
    calls = []

    class Halting(PIDController):
        def act(self, batch):
            calls.append(batch.batch_size)
            return np.zeros((batch.batch_size, 4))

    evaluation = run_evaluation({"pid": "pid", "halting": Halting(name="halting")}, "cdpr4", "cardioid", max_cycles=50, progress=False)
    runs = {run.controller: run for run in evaluation.runs}
    assert calls == [1] * 50
    np.testing.assert_array_equal(runs["halting"].action, 0.0)
    assert np.abs(runs["pid"].action).max() > 0
