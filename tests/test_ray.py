"""Ray collection and sweeps (docs/scaling.md): `collector: ray` trains reproducibly on a
local Ray instance of 2 CPUs, a 2-trial sweep writes its table and resumes, sweep files
are checked, and without the ray extra both say which extra to install. The tests that
run Ray are skipped only when Ray is not installed (CI installs the extra)."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import pytest
import yaml

from marl import cli
from marl.train import load_config, train
from marl.train.ray_backend import MissingExtraError
from marl.train.sweep import load_sweep, run_sweep, run_trial


def metrics(run):
    with open(run / "metrics.csv") as file:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(file)]


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance of 2 CPUs of its own (no GPU, no dashboard) for the module's
    tests (address local: never one that another process on this machine started)."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, num_gpus=0, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def write_sweep(path, **document):
    path.write_text(yaml.safe_dump({"algo": "ppo", "preset": "smoke", **document}))
    return path


@pytest.mark.parametrize("recurrent_units", [0, 8])
def test_ray_collection_trains_as_the_process_workers_do(tmp_path, local_ray, recurrent_units):
    """Two Ray actors, each a batch of half the envs, seeded in worker order with torch
    and numpy and reset as the process workers are: the run is the one `collector:
    process` gives with as many workers (reproducible: tests/test_train.py), metrics,
    losses and validations alike, a recurrent policy's too (its memory carried by each
    worker's envs); the weights reach the actors every iteration, or their batches would
    differ from the second on."""
    settings = {"workers": 2, "recurrent_units": recurrent_units}
    ray_run = train(load_config("ppo", "smoke", {"collector": "ray", **settings}), tmp_path / "ray", progress=False)
    process = train(load_config("ppo", "smoke", {"collector": "process", **settings}), tmp_path / "process", progress=False)
    assert ray_run.frames == process.frames >= 2048
    assert metrics(tmp_path / "ray") == metrics(tmp_path / "process")
    assert len(metrics(tmp_path / "ray")) == 4 and ray_run.final_validation_error_m == process.final_validation_error_m


def test_ray_address_needs_the_ray_collector(tmp_path):
    with pytest.raises(ValueError, match="ray_address: only collector: ray"):
        train(load_config("ppo", "smoke"), tmp_path / "run", ray_address="auto")


def test_a_two_trial_sweep_writes_its_table_and_resumes(tmp_path, local_ray):
    spec = write_sweep(tmp_path / "two.yaml", set={"total_frames": 1024}, grid={"seed": [0, 1]})
    result = run_sweep(load_sweep(spec), tmp_path / "sweep", verbose=0)
    assert [row["seed"] for row in result.rows] == [0, 1] and all(row["status"] == "done" for row in result.rows)
    with open(result.table_csv) as file:
        table = list(csv.DictReader(file))
    assert [row["run"] for row in table] == [row["run"] for row in result.rows]
    for row in table:
        run = Path(row["run"])
        assert run.parent == (tmp_path / "sweep" / "runs").resolve()
        assert (run / "final.pt").is_file() and (run / "best.pt").is_file()
        assert yaml.safe_load((run / "config.yaml").read_text())["seed"] == int(row["seed"])
        assert float(row["best_val_error_m"]) <= float(row["final_val_error_m"])
        assert int(row["frames"]) == 1024
    assert metrics(Path(table[0]["run"])) != metrics(Path(table[1]["run"]))  # two seeds, two runs
    assert "| trial | seed | status | final_val_error_m" in result.table_md.read_text()

    with pytest.raises(FileExistsError, match="already holds a sweep"):
        run_sweep(load_sweep(spec), tmp_path / "sweep", verbose=0)
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep(load_sweep(spec, {"actor_lr": 1e-3}), tmp_path / "sweep", resume=True, verbose=0)
    with pytest.raises(FileNotFoundError, match="no sweep to resume"):
        run_sweep(load_sweep(spec), tmp_path / "elsewhere", resume=True, verbose=0)
    # A finished sweep resumes into the same table without training again.
    before = {row["run"]: (Path(row["run"]) / "metrics.csv").stat().st_mtime_ns for row in table}
    again = run_sweep(load_sweep(spec), tmp_path / "sweep", resume=True, verbose=0)
    assert again.rows == result.rows
    assert before == {row["run"]: (Path(row["run"]) / "metrics.csv").stat().st_mtime_ns for row in table}


def test_a_trial_continues_the_run_an_interrupted_attempt_left(tmp_path):
    """A resumed sweep starts its unfinished trials again: each continues its run folder
    from the last checkpoint, instead of refusing the folder or training from scratch."""
    run = tmp_path / "00000_seed=0"
    train(load_config("ppo", "smoke", {"total_frames": 1024}), run, progress=False)
    sweep = load_sweep(write_sweep(tmp_path / "s.yaml", set={"total_frames": 2048}, grid={"seed": [0]}))
    row = run_trial(sweep, {"seed": 0}, run)
    assert row["frames"] == 2048
    assert [r["frames"] for r in metrics(run)] == ["512", "1024", "1536", "2048"]
    # A folder without a complete checkpoint (killed before its first one) starts afresh.
    (tmp_path / "fresh").mkdir()
    (tmp_path / "fresh" / "metrics.csv").write_text("iteration\n")
    assert run_trial(sweep, {"seed": 0}, tmp_path / "fresh")["frames"] == 2048


def test_sweep_files_are_checked_before_ray_starts(tmp_path):
    with pytest.raises(ValueError, match=r"unknown sweep keys \['grids'\]"):
        load_sweep(write_sweep(tmp_path / "a.yaml", grids={"seed": [0]}))
    with pytest.raises(ValueError, match="grid.seed must be a non-empty list"):
        load_sweep(write_sweep(tmp_path / "b.yaml", grid={"seed": 3}))
    with pytest.raises(ValueError, match="search.actor_lr must be one of"):
        load_sweep(write_sweep(tmp_path / "c.yaml", search={"actor_lr": {"normal": [0, 1]}}))
    with pytest.raises(ValueError, match=r"trial \{'actor_lr': -1\}: actor_lr: must be a positive number"):
        load_sweep(write_sweep(tmp_path / "d.yaml", grid={"actor_lr": [1e-4, -1]}))
    with pytest.raises(ValueError, match="both fixed and swept"):
        load_sweep(write_sweep(tmp_path / "e.yaml", set={"seed": 1}, grid={"seed": [0]}))
    with pytest.raises(ValueError, match="resources takes cpu and gpu"):
        load_sweep(write_sweep(tmp_path / "f.yaml", resources={"cpus": 2}))
    with pytest.raises(ValueError, match=r"unknown training settings \['actor_rate'\]"):
        load_sweep(write_sweep(tmp_path / "g.yaml", search={"actor_rate": {"loguniform": [1e-4, 1e-3]}}))


@pytest.mark.parametrize("name", ["seeds", "ppo_fast_alpha3"])
def test_shipped_sweeps_load(name):
    from marl.train.config import CONFIG_DIR

    sweep = load_sweep(CONFIG_DIR.parents[2] / "configs" / "sweeps" / f"{name}.yaml")
    assert sweep.algo == "ppo" and sweep.preset == "fast" and "seed" in sweep.grid
    assert sweep.resources == {"cpu": 1, "gpu": 0}


def test_without_the_ray_extra_both_commands_name_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(MissingExtraError, match=r'--collector ray needs Ray.*pip install -e "\.\[ray\]"'):
        train(load_config("ppo", "smoke", {"collector": "ray", "workers": 2}), tmp_path / "run", progress=False)
    spec = write_sweep(tmp_path / "s.yaml", grid={"seed": [0]})
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "sweep")]) == 2
    assert 'marl sweep: error: marl sweep needs Ray, which marl installs only with its optional \'ray\' extra: run pip install -e ".[ray]"' in capsys.readouterr().err
