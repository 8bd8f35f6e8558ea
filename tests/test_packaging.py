"""The wheel works outside the source tree: presets and data files ship inside the package.

An editable install hides a missing data file (the source tree is on the path), so this
builds the wheel with maturin, installs it alone into a fresh virtualenv and runs the CLI
from a folder that knows nothing of the repository.
"""

import json
import shutil
import subprocess
import sysconfig
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DISTRIBUTION = "marl-cdpr"  # `marl` on the public index is an unrelated project


def _run(args, cwd):
    result = subprocess.run(args, cwd=cwd, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(map(str, args))} failed:\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}"
    return result.stdout


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    maturin = shutil.which("maturin")
    if maturin is None:
        pytest.fail("maturin is not on PATH: it builds the wheel under test (pip install maturin)")
    work = tmp_path_factory.mktemp("wheel")
    _run([maturin, "build", "--release", "--quiet", "--out", str(work / "dist")], cwd=ROOT)
    (wheel,) = (work / "dist").glob("*.whl")
    env = work / "venv"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    # Only marl comes from the wheel; its dependencies (torch is 5 GB) are read from the
    # test's own environment, appended to the new one's path (its editable marl.pth is
    # not processed there, so the source tree stays out of reach).
    purelib = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=work).strip())
    (purelib / "outer_site.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([python, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)], cwd=work)
    return work, env


def test_wheel_is_named_for_the_free_distribution(wheel_env):
    work, env = wheel_env
    meta = _run(
        [env / "bin" / "python", "-c", f"import importlib.metadata as m, json; print(json.dumps(m.metadata('{DISTRIBUTION}').json))"],
        cwd=work,
    )
    assert json.loads(meta)["name"] == DISTRIBUTION


def test_wheel_version_is_the_cargo_workspace_version(wheel_env):
    work, env = wheel_env
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    versions = _run(
        [env / "bin" / "python", "-c", f"import importlib.metadata as m, marl; print(m.version('{DISTRIBUTION}'), marl.__version__)"],
        cwd=work,
    )
    assert versions.split() == [cargo, cargo]


def test_wheel_imports_from_its_own_install(wheel_env):
    work, env = wheel_env
    where = Path(_run([env / "bin" / "python", "-c", "import marl; print(marl.__file__)"], cwd=work).strip())
    assert env in where.parents and ROOT not in where.parents


def test_wheel_trains_and_evaluates_outside_the_source_tree(wheel_env):
    work, env = wheel_env
    marl = env / "bin" / "marl"
    _run([marl, "train", "--algo", "ppo", "--preset", "smoke", "--out", "run", "--quiet"], cwd=work)
    assert (work / "run" / "best.pt").is_file() and (work / "run" / "config.yaml").is_file()
    _run(
        [marl, "evaluate", "--controller", "pid", "actuator:run/best.pt", "--trajectory", "cardioid",
         "--no-plots", "--no-steps", "--quiet", "--out", "results"],
        cwd=work,
    )
    assert (work / "results" / "summary.csv").is_file()


def test_wheel_ships_robot_and_trajectory_data(wheel_env):
    work, env = wheel_env
    shipped = _run([env / "bin" / "python", "-c", "import marl; print(','.join(marl.shipped_robots()))"], cwd=work)
    assert {"cdpr4", "cdpr8", "cdpr12"} <= set(shipped.strip().split(","))
