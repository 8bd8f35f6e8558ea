"""marl.workspace: maps of the checks on a grid, single-pose queries, pictures, the CLI."""

import math

import matplotlib.image
import numpy as np
import pytest

import marl
import marl.workspace
from marl.cli import main


def test_cdpr4_map_known_answers():
    m = marl.workspace.analyze("cdpr4", resolution=0.05, progress=False)
    assert m.axes == ("x", "z") and m.shape == (len(m.coordinates["x"]), len(m.coordinates["z"]))
    # Symmetric about the frame's vertical mid-line (the grid is centred).
    assert np.array_equal(m.wrench_feasible, m.wrench_feasible[::-1, :])
    assert np.allclose(m.capacity_margin, m.capacity_margin[::-1, :], atol=1e-9)
    # The middle is feasible; the row just under the top edge is not, except right next to
    # the top anchors (there the top cable pulls steeply up).
    nx = len(m.coordinates["x"])
    middle = (nx // 2, len(m.coordinates["z"]) // 2)
    assert m.wrench_feasible[middle] and m.capacity_margin[middle] > 5
    assert not m.wrench_feasible[nx // 10 : -nx // 10, -1].any()
    # A point mass: no pair of cables can interfere, nothing to collide with.
    assert m.interference_free.all() and m.collision_free.all() and np.isinf(m.min_cable_distance).all()
    assert (m.stiffness > 0).all()


def test_single_pose_queries_agree_with_the_map():
    robot = marl.Robot("cdpr4")
    middle, top = [3.41445, 1.3115], [3.41445, 2.613]
    for method in marl.workspace.METHODS:
        assert marl.workspace.wrench_feasible(robot, middle, method=method)
        assert not marl.workspace.wrench_feasible(robot, top, method=method)
    assert marl.workspace.capacity_margin(robot, middle) > 5 > 0 > marl.workspace.capacity_margin(robot, top)
    # A required force box shrinks the margin by its reach, and can make a pose infeasible.
    margin = marl.workspace.capacity_margin(robot, middle)
    assert marl.workspace.capacity_margin(robot, middle, wrench=([-1, -1], [1, 1])) < margin
    big = ([0, 0], [0, 2 * margin + 50])
    assert not marl.workspace.wrench_feasible(robot, middle, wrench=big)
    report = marl.workspace.check_pose("cdpr8_crossed", [3.41445, 1.5, 1.3115])
    assert set(report) >= {"interference", "min_cable_distance", "closest_pair", "wrench_feasible", "capacity_margin"}


def test_spatial_map_slices_and_planes_agree():
    full = marl.workspace.analyze("cdpr8_crossed", resolution=0.2, progress=False)
    assert full.axes == ("x", "y", "z")
    y = float(full.coordinates["y"][3])
    sliced = full.slice("y", y)
    plane = marl.workspace.analyze("cdpr8_crossed", resolution=0.2, plane=("y", y), progress=False)
    assert plane.axes == ("x", "z") and plane.plane == ("y", y)
    for name in ("wrench_feasible", "capacity_margin", "interference_free", "stiffness"):
        assert np.array_equal(getattr(plane, name), getattr(sliced, name)), name
    assert marl.workspace.analyze("cdpr8", resolution=0.2, plane="z=1.0", progress=False).plane == ("z", 1.0)
    assert marl.workspace.analyze("cdpr8", resolution=0.2, plane={"x": 2.0}, progress=False).axes == ("y", "z")


def test_crossed_robot_has_interference_regions_that_cdpr8_has_not():
    straight = marl.workspace.analyze("cdpr8", resolution=0.1, progress=False)
    crossed = marl.workspace.analyze("cdpr8_crossed", resolution=0.1, progress=False)
    assert straight.interference_free.all()
    assert 0.01 < 1 - crossed.interference_free.mean() < 0.5


def test_lp_map_agrees_with_the_closed_form():
    closed = marl.workspace.analyze("cdpr12", resolution=0.4, progress=False)
    lp = marl.workspace.analyze("cdpr12", resolution=0.4, method="lp", progress=False)
    disagree = closed.wrench_feasible != lp.wrench_feasible
    assert (np.abs(closed.capacity_margin[disagree]) < 1e-6).all()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"resolution": 0.0}, "`resolution`"),
        ({"resolution": 1e-4}, "`resolution`"),
        ({"plane": ("y", 1.0)}, "`plane`"),  # cdpr4 is planar
        ({"method": "simplex"}, "`method`"),
    ],
)
def test_bad_map_arguments_name_the_argument(kwargs, message):
    with pytest.raises(marl.ConfigError, match=message):
        marl.workspace.analyze("cdpr4", progress=False, **kwargs)


def test_bad_plane_arguments():
    with pytest.raises(marl.ConfigError, match="`plane`: axis must be one of x, y, z"):
        marl.workspace.analyze("cdpr8", resolution=0.3, plane=("w", 1.0), progress=False)
    with pytest.raises(marl.ConfigError, match="outside the workspace"):
        marl.workspace.analyze("cdpr8", resolution=0.3, plane=("y", 9.0), progress=False)
    with pytest.raises(ValueError, match="plane value must be a number"):
        marl.workspace.analyze("cdpr8", resolution=0.3, plane=("y", "middle"), progress=False)
    with pytest.raises(ValueError, match="position"):
        marl.workspace.wrench_feasible("cdpr8", [1.0, 2.0])


def test_a_raising_progress_callback_stops_the_map():
    class Stop(Exception):
        pass

    class Bar:
        total, n = None, 0

        def reset(self, total):
            self.total = total

        def update(self, k):
            raise Stop

    with pytest.raises(Stop):
        marl.workspace.analyze("cdpr8", resolution=0.1, progress=Bar())


def test_save_and_plot(tmp_path):
    m = marl.workspace.analyze("cdpr8", resolution=0.25, progress=False)
    path = m.save(tmp_path / "cdpr8.npz")
    data = np.load(path)
    assert str(data["robot"]) == "cdpr8" and list(data["axes"]) == ["x", "y", "z"]
    assert np.array_equal(data["wrench_feasible"], m.wrench_feasible)
    assert np.array_equal(data["coordinate_y"], m.coordinates["y"])
    figure = marl.workspace.plot(m)
    assert len(figure.axes) >= 6  # two planes x three quantities (plus colour bars)
    figure.savefig(tmp_path / "cdpr8.png")
    image = matplotlib.image.imread(tmp_path / "cdpr8.png")
    assert image.ndim == 3 and np.ptp(image[..., :3]) > 0.5
    summary = m.summary()
    assert 0 < summary["wrench_feasible"] < 1 and summary["interference_free"] == 1.0
    assert math.isclose(summary["points"], m.wrench_feasible.size)


def test_workspace_command_writes_maps(tmp_path, capsys):
    code = main(["workspace", "--robot", "cdpr4", "cdpr8_crossed", "--resolution", "0.2", "--out", str(tmp_path), "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "cdpr4" in printed and "cdpr8_crossed" in printed
    for name in ("cdpr4", "cdpr8_crossed"):
        assert (tmp_path / f"{name}.npz").exists()
        image = matplotlib.image.imread(tmp_path / f"{name}.png")
        assert image.ndim == 3 and np.ptp(image[..., :3]) > 0.5


def test_workspace_command_bad_robot(tmp_path, capsys):
    assert main(["workspace", "--robot", "cdpr5", "--out", str(tmp_path), "--quiet"]) == 2
    assert 'unknown robot "cdpr5"' in capsys.readouterr().err


def test_a_callers_progress_bar_is_updated_and_left_open():
    import io

    from tqdm import tqdm

    bar = tqdm(file=io.StringIO())
    workspace_map = marl.workspace.analyze("cdpr4", resolution=0.2, progress=bar)
    assert bar.total == bar.n == int(workspace_map.summary()["points"])
    assert not bar.disable  # the caller closes it
    bar.close()
