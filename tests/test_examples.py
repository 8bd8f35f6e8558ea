"""The torchrl example scripts run as they are (a few iterations of the smoke preset),
and the transfer-evaluation notebook executes on a small budget."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_script(path: Path, *args: str, cwd: Path) -> str:
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", RL_WARNINGS="False")
    done = subprocess.run([sys.executable, str(path), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{path.name} failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.mark.parametrize(
    "script, extra, expected",
    [
        ("ppo_shared_policy.py", [], "cdpr12"),
        ("ddpg_shared_policy.py", ["--out", "policy.pt"], "validation on the spiral"),
        ("sac_shared_policy.py", [], "cdpr8"),
    ],
)
def test_example_runs(tmp_path, script, extra, expected):
    out = run_script(ROOT / "examples" / script, "--preset", "smoke", "--iterations", "4", *extra, cwd=tmp_path)
    assert expected in out
    if script.startswith("ddpg"):
        assert (tmp_path / "policy.pt").is_file()


def test_transfer_notebook_executes(tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("MARL_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")
    notebook = nbformat.read(ROOT / "notebooks" / "transfer_evaluation.ipynb", as_version=4)
    NotebookClient(notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 4, "the notebook shows the violin and path plots"
    text = "\n".join(str(o.get("data", {}).get("text/markdown", "")) for o in outputs)
    assert "cdpr12" in text and "vs_own" in text
