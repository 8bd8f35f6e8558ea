"""Rendering: pictures of every robot, headless, in both modes."""

import numpy as np
import pytest

import marl
from marl.render import Renderer


def _frames(robot, mode, steps=30):
    env = marl.parallel_env(robot=robot, trajectory="spiral", render_mode=mode)
    env.reset(seed=0)
    first = env.render()
    for _ in range(steps):
        env.step({a: np.zeros(1, np.float32) for a in env.agents})
    last = env.render()
    env.close()
    return first, last


def test_rgb_array_pictures_show_the_robot_and_change_as_it_moves(robot_name):
    first, last = _frames(robot_name, "rgb_array")
    for frame in (first, last):
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50  # drawn, not blank
    assert np.any(first != last)  # the title step counter and the cables moved


def test_human_mode_without_a_display_draws_off_screen(robot_name):
    first, last = _frames(robot_name, "human", steps=3)
    assert first is None and last is None


def test_spatial_robots_have_projections(tmp_path):
    robot = marl.Robot("cdpr12")
    for view in ("3d", "xz", "xy", "yz"):
        renderer = Renderer(robot, "rgb_array", view=view, width=320, height=240)
        renderer.record(robot.start, robot.start, np.full(robot.n_cables, 10.0))
        assert renderer.render().shape == (240, 320, 3)
        renderer.save(tmp_path / f"{view}.png")
        renderer.close()
        assert (tmp_path / f"{view}.png").stat().st_size > 1000


def test_bad_renderer_arguments():
    robot = marl.Robot("cdpr4")
    with pytest.raises(ValueError, match=r"view"):
        Renderer(robot, "rgb_array", view="3d")
    with pytest.raises(ValueError, match=r"render_mode"):
        Renderer(robot, "ansi")
    renderer = Renderer(robot, "rgb_array")
    with pytest.raises(ValueError, match=r"tension"):
        renderer.record(robot.start, robot.start, np.zeros(3))
