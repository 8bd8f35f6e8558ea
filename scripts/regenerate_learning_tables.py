"""Rerun every learning-curve command of docs/results.md that reads committed run records
(docs/results/training_runs) and put each regenerated table into the page, below its
command. tests/test_docs.py checks that the page and the tables agree.

    python scripts/regenerate_learning_tables.py
"""

import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "results.md"


def main() -> None:
    text = PAGE.read_text()
    for line in re.findall(r"^python scripts/learning_curves\.py .*$", text, flags=re.MULTILINE):
        words = shlex.split(line)
        if not any(w.startswith("docs/results/training_runs/") for w in words):
            continue
        subprocess.run(f"{shlex.quote(sys.executable)} {line.removeprefix('python ')}", shell=True, cwd=ROOT, check=True, capture_output=True)
        table = (ROOT / words[words.index("--table") + 1]).read_text().strip()
        at = text.index(line)
        start = text.index("\n|", at) + 1
        end = text.find("\n\n", start)
        text = text[:start] + table + text[end:]
        print(f"regenerated the table of: {line}")
    PAGE.write_text(text)


if __name__ == "__main__":
    main()
