"""Rerun every learning-curve command of docs/results.md that reads committed run records
(docs/results/training_runs) and put each regenerated table into the page, below its
command. tests/test_docs.py checks, with the same parsing, that the page and the tables
agree.

    python scripts/regenerate_learning_tables.py
"""

import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "results.md"
RECORDS = "docs/results/training_runs/"


def commands(text: str) -> list[tuple[str, list[Path], bool, Path]]:
    """The page's learning-curve commands that read committed records: (command line, run
    folders, --per-run, the --table file)."""
    found = []
    for line in re.findall(r"^python scripts/learning_curves\.py .*$", text, flags=re.MULTILINE):
        words = shlex.split(line)
        patterns = [w for w in words[2:] if w.startswith(RECORDS)]
        if patterns:
            folders = sorted({p for pattern in patterns for p in ROOT.glob(pattern) if p.is_dir()})
            found.append((line, folders, "--per-run" in words, ROOT / words[words.index("--table") + 1]))
    return found


def table_span(text: str, line: str) -> tuple[int, int]:
    """(start, end) of the first markdown table after ``line`` in ``text``."""
    start = text.index("\n|", text.index(line)) + 1
    end = text.find("\n\n", start)
    return start, end if end >= 0 else len(text)


def main() -> None:
    text = PAGE.read_text()
    for line, _, _, table_file in commands(text):
        subprocess.run(f"{shlex.quote(sys.executable)} {line.removeprefix('python ')}", shell=True, cwd=ROOT, check=True, capture_output=True)
        start, end = table_span(text, line)
        text = text[:start] + table_file.read_text().strip() + text[end:]
        print(f"regenerated the table of: {line}")
    PAGE.write_text(text)


if __name__ == "__main__":
    main()
