"""The `marl` command line."""

import csv
import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest

from marl.cli import main


def test_rollout_writes_summary_and_pictures(tmp_path, capsys):
    code = main(["rollout", "--robots", "cdpr4", "cdpr12", "--steps", "120", "--out", str(tmp_path), "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "cdpr4" in printed and "cdpr12" in printed
    with open(tmp_path / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["robot"] for r in rows] == ["cdpr4", "cdpr12"]
    # A rollout is a harness run: its metrics, under the harness's names.
    from marl.eval import CallableController, evaluate
    from marl.rollout import CableLengthController

    law = CallableController(CableLengthController(), per_cable=True)
    summary = evaluate(law, ["cdpr4", "cdpr12"], "spiral", j_max=12, max_cycles=120, progress=False)
    for row, (_, expected) in zip(rows, summary.iterrows()):
        assert int(row["steps"]) == 120
        assert 0.0 < float(row["error_mean_m"]) < 0.2
        for column in ("error_mean_m", "error_p95_m", "current_mean_a", "saturation_share"):
            assert float(row[column]) == expected[column], column
        image = matplotlib.image.imread(tmp_path / f"rollout_{row['robot']}.png")
        assert image.ndim == 3 and np.ptp(image[..., :3]) > 0.5  # not blank


def test_bad_arguments_give_a_clear_error(tmp_path, capsys):
    code = main(["rollout", "--robots", "cdpr5", "--out", str(tmp_path), "--quiet"])
    assert code == 2
    assert 'unknown robot "cdpr5"' in capsys.readouterr().err


def test_python_dash_m_entry_point():
    result = subprocess.run([sys.executable, "-m", "marl", "--version"], capture_output=True, text=True, check=True)
    assert result.stdout.startswith("marl ")


def test_evaluate_and_report_commands(tmp_path, capsys):
    results = tmp_path / "results"
    code = main(["evaluate", "--controller", "pid", "--robot", "cdpr4", "cdpr8", "--trajectory", "spiral", "noisy_fixed", "--max-cycles", "60", "--out", str(results), "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "4 runs" in printed and "cdpr8" in printed
    assert "steps/, plots/)" in printed
    assert (results / "summary.md").is_file() and len(list((results / "plots").glob("*.png"))) == 4
    config = (results / "config.json").read_text()
    assert "marl evaluate --controller pid --robot cdpr4 cdpr8" in config
    code = main(["report", "--results", str(results), "--out", str(tmp_path / "report.md")])
    assert code == 0
    report = (tmp_path / "report.md").read_text()
    assert "| model mismatch | not run |" in report
    assert "| noisy fixed target |" in report


def test_evaluate_names_only_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "bare"
    assert main(["evaluate", "--trajectory", "cardioid", "--max-cycles", "20", "--no-steps", "--no-plots", "--out", str(out), "--quiet"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.endswith("(summary.md, summary.csv, mann_whitney.csv)"), last
    assert not (out / "steps").exists() and not (out / "plots").exists()


def test_evaluate_reports_bad_input_clearly(tmp_path, capsys):
    assert main(["evaluate", "--controller", "lqr", "--out", str(tmp_path), "--quiet"]) == 2
    assert "unknown controller 'lqr'" in capsys.readouterr().err
    assert main(["evaluate", "--dynamics", "rigid", "--out", str(tmp_path), "--quiet"]) == 2
    assert "`dynamics`" in capsys.readouterr().err
    assert main(["report", "--results", str(tmp_path / "nothing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_train_flags_left_out_leave_the_preset_and_set_alone(tmp_path, capsys):
    """--robot and the other flags override only when given: --set robot=... and a preset's
    own robot (ppo's faults preset trains on cdpr8) are not replaced by cdpr4."""
    import yaml

    run = tmp_path / "run"
    assert main(["train", "--preset", "smoke", "--set", "robot=cdpr8", "total_frames=512", "--out", str(run), "--quiet"]) == 0
    assert yaml.safe_load((run / "config.yaml").read_text())["robot"] == "cdpr8"
    from marl.train import load_config

    assert load_config("ppo", "faults").robot == "cdpr8"
    flagged = tmp_path / "flagged"
    assert main(["train", "--preset", "smoke", "--robot", "cdpr12", "--set", "robot=cdpr8", "total_frames=512",
                 "--seed", "3", "--out", str(flagged), "--quiet"]) == 0
    config = yaml.safe_load((flagged / "config.yaml").read_text())
    assert (config["robot"], config["seed"], config["reward_mode"]) == ("cdpr12", 3, "collaborative")


def test_train_then_transfer_commands(tmp_path, capsys):
    """The README's main job at smoke size: train, then the transfer report."""
    run = tmp_path / "run"
    code = main(["train", "--algo", "ppo", "--reward-mode", "individual", "--preset", "smoke", "--out", str(run), "--quiet"])
    assert code == 0
    assert "Run written to" in capsys.readouterr().out
    assert (run / "best.pt").is_file() and (run / "final.pt").is_file()
    out = tmp_path / "transfer"
    code = main(["transfer", "--policy", str(run / "best.pt"), str(run / "final.pt"), "--robots", "cdpr4", "cdpr12",
                 "--trajectory", "cardioid", "--mass", "1.45", "--out", str(out), "--no-plots", "--quiet"])
    assert code == 0
    table = (out / "transfer.md").read_text()
    assert "cdpr12" in table and "vs_own" in table and "final.pt" in table
    report = (out / "report.md").read_text()
    # Table 5.1 with both policies, the PID and the PID with feed-forward, every row run.
    header = next(line for line in report.splitlines() if line.startswith("| condition"))
    assert header == "| condition | ppo_smoke | ppo_smoke_final | pid | pid_ff |"  # named by algorithm and preset, not folder
    table_rows = [line for line in report.split("## The numbers")[0].splitlines() if line.startswith("| ")]
    assert len(table_rows) == 1 + 8 and not any("not run" in line for line in table_rows)
    assert "| parameter errors |" in report and "distance to the nominal point" in report
    assert "Spiral j_max" in report


def test_train_refuses_bad_settings_clearly(tmp_path, capsys):
    code = main(["train", "--preset", "smoke", "--set", "gamma=2", "--out", str(tmp_path / "run"), "--quiet"])
    assert code == 2
    assert "gamma: must lie in [0, 1]" in capsys.readouterr().err


def test_train_repeated_set_keeps_every_override(tmp_path, capsys):
    """A second --set adds to the first (it used to replace it, dropping gamma=2 here)."""
    code = main(["train", "--preset", "smoke", "--set", "gamma=2", "--set", "actor_lr=1e-4", "--out", str(tmp_path / "run"), "--quiet"])
    assert code == 2
    assert "gamma: must lie in [0, 1]" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_train_observation_flag_then_transfer_in_that_layout(tmp_path, capsys):
    """--observation anticipation trains a 7-entry policy; transfer builds its robots in that layout."""
    import yaml

    run = tmp_path / "run"
    code = main(["train", "--algo", "td3", "--preset", "smoke", "--observation", "anticipation", "--out", str(run), "--quiet"])
    assert code == 0
    assert yaml.safe_load((run / "config.yaml").read_text())["env_overrides"]["observation"]["layout"] == "anticipation"
    out = tmp_path / "transfer"
    code = main(["transfer", "--policy", str(run / "best.pt"), "--robots", "cdpr4", "cdpr8", "--trajectory", "cardioid",
                 "--mass", "1.45", "--out", str(out), "--no-plots", "--quiet"])
    assert code == 0
    summary = (out / "transfer.md").read_text()
    assert "cdpr8" in summary and "incompatible" not in summary


def test_user_errors_are_one_line_without_traceback(tmp_path, capsys):
    """A missing checkpoint, a file that is no checkpoint and an existing run folder: one
    line on stderr naming the culprit, exit code 2; --debug shows the traceback."""
    run = tmp_path / "run"
    assert main(["train", "--preset", "smoke", "--out", str(run), "--quiet"]) == 0
    capsys.readouterr()
    cases = [
        (["transfer", "--policy", str(tmp_path / "mian" / "best.pt")], "no policy checkpoint"),
        (["transfer", "--policy", str(run / "metrics.csv")], "is not a marl policy checkpoint"),
        (["train", "--preset", "smoke", "--out", str(run), "--quiet"], "already holds a run"),
        (["evaluate", "--controller", f"actuator:{tmp_path / 'none.pt'}"], "does not exist"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and "Traceback" not in err, err
        assert "weights_only=False" not in err
    with pytest.raises(FileNotFoundError):
        main(["--debug", "transfer", "--policy", str(tmp_path / "mian" / "best.pt")])


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--preset", "smoke", "--set", "total_frames=-1"],
        ["train", "--robot", "cdpr5", "--preset", "smoke"],
        ["train", "--preset", "smoke", "--collector", "process", "--workers", "0"],
        ["transfer", "--policy", "README.md"],
        ["evaluate", "--robot", "cdpr5"],
        ["workspace", "--robot", "cdpr4", "cdpr5"],
        ["workspace", "--robot", "cdpr4", "--resolution", "-1"],
        ["rollout", "--robots", "cdpr5"],
        ["sweep", "configs/sweeps/none.yaml"],
        ["sweep", "README.md"],
        ["sweep", "configs/sweeps/seeds.yaml", "--set", "grid=3"],
    ],
    ids=lambda argv: " ".join(argv[:3]),
)
def test_nothing_is_written_before_the_inputs_are_validated(tmp_path, capsys, argv):
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    assert not out.exists(), f"{argv} wrote {out} before failing"
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured


def test_every_option_has_help_with_its_default():
    import argparse

    from marl.cli import _parser

    parser = _parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    missing = []
    for name, sub in [("marl", parser), *commands.choices.items()]:
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)) or action.required:
                continue
            if not action.help or "default" not in action.help:
                missing.append(f"{name} {action.option_strings[0]}")
    assert missing == [], f"options without help naming their default: {missing}"
