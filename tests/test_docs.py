"""Docs stay true: the README's example runs, and CI runs the README's test command."""

import re
from pathlib import Path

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
