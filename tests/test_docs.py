"""Docs stay true: the README's example runs, and CI runs the README's test command."""

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(language):
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.DOTALL)


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one():
    commands = [b.strip() for b in _blocks("bash")]
    assert len(commands) == 2
    main, test = commands
    assert "marl train" in main and "--preset fast" in main and "marl transfer --policy runs/main/best.pt" in main
    assert "pytest" in test and "cargo test" in test
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test in ci


def test_readme_python_example_runs(capsys):
    example = _blocks("python")[0]
    exec(compile(example, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == ["cdpr4", "cdpr8", "cdpr12"]


def test_readme_batch_example_runs(capsys):
    example = _blocks("python")[1]
    exec(compile(example, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("mean tracking error over 1024 robots")
    assert printed[1] == "torch.Size([256, 50, 4, 1])"


def _script(name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_tracks_are_what_their_script_writes():
    """The recorded test and selection tracks in configs/trajectories are what
    scripts/make_unseen_tracks.py writes (to the printed precision)."""
    import numpy as np

    script = _script("make_unseen_tracks")
    for name, make in script.ALL_TRACKS.items():
        committed = np.loadtxt(ROOT / "configs" / "trajectories" / f"{name}.csv", delimiter=",", skiprows=1)
        np.testing.assert_allclose(committed, make(), atol=1e-6, err_msg=name)


def test_learning_curve_tables_are_what_their_commands_write():
    """Numbers cannot drift from their commands: each table in docs/results.md that
    scripts/learning_curves.py writes from docs/results/training_runs is regenerated and
    compared, with its --table file and with the text of the page."""
    script, pages = _script("learning_curves"), _script("regenerate_tables")
    text = (ROOT / "docs" / "results.md").read_text()
    commands = pages.commands(text)
    assert len(commands) >= 3
    for line, folders, per_run, summary, table_file in commands:
        assert folders, f"{line}: no run folders"
        table = script.learning_table(script.group_runs(folders, per_run), summary)
        assert table_file.read_text().strip() == table, f"{table_file} differs from what `{line}` writes"
        start, end = pages.table_span(text, line)
        assert text[start:end].strip() == table, f"docs/results.md's table after `{line}` differs from what it writes"


def test_comparison_tables_are_what_their_commands_print():
    """The same for the controller comparisons: each table of docs/results.md after a
    `scripts/comparison_table.py docs/results/evaluations/...` command is what that command
    prints from the committed evaluation summaries."""
    pages = _script("regenerate_tables")
    text = (ROOT / "docs" / "results.md").read_text()
    commands = pages.comparison_commands(text)
    assert commands, "docs/results.md has no comparison table made from docs/results/evaluations"
    for line, arguments in commands:
        start, end = pages.table_span(text, line)
        assert text[start:end].strip() == pages.comparison_table(arguments), f"docs/results.md's table after `{line}` differs from what it prints"


def test_a_command_without_its_own_table_is_refused_not_given_the_next_one():
    """A table belongs to the command above it: one whose code block is followed by
    another command's block, not a table, must not take (and overwrite) that one's table."""
    pages = _script("regenerate_tables")
    command = "python scripts/comparison_table.py docs/results/evaluations/first"
    text = f"```\n{command}\n```\n\n```\npython scripts/comparison_table.py docs/results/evaluations/second\n```\n\n| a |\n|---|\n| 1 |\n"
    with pytest.raises(ValueError, match="no table follows the command"):
        pages.table_span(text, command)
    own = f"```\n{command}\n```\n\nWhat it shows:\n\n| a |\n|---|\n| 1 |\n\nMore.\n"
    start, end = pages.table_span(own, command)
    assert own[start:end] == "| a |\n|---|\n| 1 |"


def test_a_command_that_begins_another_finds_its_own_table():
    """`... --against pid` is the beginning of `... --against pid_ff`: each gets the table
    below its own line, wherever the longer one stands."""
    pages = _script("regenerate_tables")
    short = "python scripts/comparison_table.py docs/results/evaluations/x --against pid"
    text = f"```\n{short}_ff\n```\n\n| a |\n|---|\n| 1 |\n\n```\n{short}\n```\n\n| b |\n|---|\n| 2 |\n\nMore.\n"
    start, end = pages.table_span(text, short)
    assert text[start:end] == "| b |\n|---|\n| 2 |"


def test_robustness_page_is_what_its_report_command_writes(tmp_path):
    """docs/robustness.md is `marl report` run on the committed result folders its header
    names: rerun, it writes the same page."""
    import shlex

    from marl.cli import main

    page = (ROOT / "docs" / "robustness.md").read_text()
    command = re.search(r"^Command: `(marl report .*)`$", page, flags=re.MULTILINE).group(1)
    words = shlex.split(command)[1:]  # without "marl"
    assert all((ROOT / folder).is_dir() for folder in words[words.index("--results") + 1 : words.index("--robots")])
    out = tmp_path / "robustness.md"
    words[words.index("--out") + 1] = str(out)
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)
        assert main(words) == 0
    finally:
        os.chdir(cwd)
    assert out.read_text().replace(str(out), "docs/robustness.md") == page


def test_against_table_counts_the_pairs_a_controller_beats_the_reference_on(tmp_path):
    """comparison_table.py --against: per controller, the robot-path pairs where it finished,
    matched the reference's median and mean error and drew less current (seeds pooled)."""
    import pandas as pd

    keys = {"j_max": 12.0, "mass_kg": 1.0, "dynamics": "ideal", "pose_noise_m": 0.0, "anchor_error_m": 0.0, "status": "completed"}
    rows = []
    for path, (pid, policy) in {"spiral": ((0.03, 0.04, 2.0), (0.01, 0.02, 1.5)), "cardioid": ((0.005, 0.006, 1.0), (0.006, 0.005, 0.9))}.items():
        for controller, (median, mean, current) in {"pid": pid, "policy": policy}.items():
            for seed, terminated in enumerate([False, controller == "policy" and path == "cardioid"]):
                rows.append({**keys, "robot": "cdpr4", "trajectory": path, "controller": controller, "seed": seed,
                             "terminated": terminated, "error_median_m": median, "error_mean_m": mean, "current_mean_a": current})
    pd.DataFrame(rows).to_csv(tmp_path / "summary.csv", index=False)
    table = _script("comparison_table").against_table([tmp_path], "pid")
    assert table.splitlines()[2] == "| policy | 2 | 1 | 1 | 2 | 2 | 1 |"


def test_ratio_table_gives_errors_and_current_as_multiples_of_the_reference(tmp_path):
    """comparison_table.py --ratio-to: per robot, path and other controller, its median and
    mean error and mean current over the reference's (seeds pooled)."""
    import pandas as pd

    keys = {"robot": "cdpr4", "trajectory": "cardioid", "j_max": 12.0, "mass_kg": 1.0, "dynamics": "ideal",
            "pose_noise_m": 0.0, "anchor_error_m": 0.0, "status": "completed", "terminated": False}
    runs = {"nominal": [(0.002, 0.003, 2.0), (0.002, 0.003, 2.0)], "robust": [(0.002, 0.003, 3.0), (0.003, 0.004, 2.0)]}
    rows = [{**keys, "controller": controller, "seed": seed, "error_median_m": median, "error_mean_m": mean, "current_mean_a": current}
            for controller, seeds in runs.items() for seed, (median, mean, current) in enumerate(seeds)]
    pd.DataFrame(rows).to_csv(tmp_path / "summary.csv", index=False)
    table = _script("comparison_table").ratio_table([tmp_path], "nominal")
    assert table.splitlines()[2:] == ["| cdpr4 | cardioid | robust | yes | 0.25 | 1.25 | 0.35 | 1.167 | 1.25 |"]
