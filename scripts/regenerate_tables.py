"""Rerun every table command of docs/results.md that reads committed records and put each
regenerated table into the page, below its command:

- learning-curve tables: `python scripts/learning_curves.py docs/results/training_runs/...`
  (run records: resolved config.yaml and metrics.csv);
- controller comparisons: `python scripts/comparison_table.py docs/results/evaluations/...`
  (evaluation summaries: summary.csv and mann_whitney.csv of `marl evaluate --out`).

tests/test_docs.py checks, with the same parsing, that the page and the tables agree.

    python scripts/regenerate_tables.py
"""

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "results.md"
RECORDS = "docs/results/training_runs/"
EVALUATIONS = "docs/results/evaluations/"


def commands(text: str) -> list[tuple[str, list[Path], bool, bool, Path]]:
    """The page's learning-curve commands that read committed records: (command line, run
    folders, --per-run, --summary, the --table file)."""
    found = []
    for line in re.findall(r"^python scripts/learning_curves\.py .*$", text, flags=re.MULTILINE):
        words = shlex.split(line)
        patterns = [w for w in words[2:] if w.startswith(RECORDS)]
        if patterns:
            folders = sorted({p for pattern in patterns for p in ROOT.glob(pattern) if p.is_dir()})
            found.append((line, folders, "--per-run" in words, "--summary" in words, ROOT / words[words.index("--table") + 1]))
    return found


def comparison_commands(text: str) -> list[tuple[str, list[str]]]:
    """The page's comparison-table commands that read committed evaluations: (command line,
    its arguments)."""
    found = []
    for line in re.findall(r"^python scripts/comparison_table\.py .*$", text, flags=re.MULTILINE):
        words = shlex.split(line)[2:]
        if any(w.startswith(EVALUATIONS) for w in words):
            found.append((line, words))
    return found


def comparison_table(arguments: list[str]) -> str:
    """What scripts/comparison_table.py prints for ``arguments`` (folders relative to the
    repository root)."""
    spec = importlib.util.spec_from_file_location("comparison_table", ROOT / "scripts" / "comparison_table.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    args = script.parser().parse_args(arguments)
    args.results = [ROOT / folder for folder in args.results]
    return script.table(args)


def table_span(text: str, line: str) -> tuple[int, int]:
    """(start, end) of the markdown table that belongs to the command ``line``: the first
    after the command's code block, before the next code block or heading (a command
    without one is an error, not a licence to overwrite the next command's table)."""
    # The command as a whole line: one command may begin with another's text.
    after_block = text.index("\n```", text.index(f"\n{line}\n")) + len("\n```")
    start = text.find("\n|", after_block) + 1
    limits = [i for i in (text.find("\n```", after_block), text.find("\n#", after_block)) if i >= 0]
    if start == 0 or (limits and start > min(limits)):
        raise ValueError(f"no table follows the command {line!r} before the next code block or heading: put one there")
    end = text.find("\n\n", start)
    return start, end if end >= 0 else len(text)


def main() -> None:
    text = PAGE.read_text()
    for line, _, _, _, table_file in commands(text):
        subprocess.run(f"{shlex.quote(sys.executable)} {line.removeprefix('python ')}", shell=True, cwd=ROOT, check=True, capture_output=True)
        start, end = table_span(text, line)
        text = text[:start] + table_file.read_text().strip() + text[end:]
        print(f"regenerated the table of: {line}")
    for line, arguments in comparison_commands(text):
        start, end = table_span(text, line)
        text = text[:start] + comparison_table(arguments) + text[end:]
        print(f"regenerated the table of: {line}")
    PAGE.write_text(text)


if __name__ == "__main__":
    main()
