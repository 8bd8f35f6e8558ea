"""Pictures and comparison tables a reader can trust: figures big enough, no text cut
off or on top of other text, legends off the data, log error axes, marks above the
violins and explained, colour bars that show both signs; tables with every statistic."""

from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

import marl.workspace
from marl.eval import CallableController, compare_to_baseline, run_evaluation
from marl.eval.artifacts import write_artifacts
from marl.eval.metrics import ERROR_THRESHOLD_M
from marl.eval.plots import MIN_SIZE_IN, overlay_plot, violin_plot
from marl.eval.stats import ERROR_STATISTICS, side_by_side
from marl.rollout import CableLengthController

ROOT = Path(__file__).resolve().parents[1]


def _tick_labels(axis):
    """The tick labels drawn on ``axis``: those of its current ticks inside the view."""
    low, high = sorted(axis.get_view_interval())
    for locs, ticks in ((axis.get_majorticklocs(), axis.get_major_ticks), (axis.get_minorticklocs(), axis.get_minor_ticks)):
        for loc, tick in zip(locs, ticks(len(locs))):
            if low - 1e-9 * abs(high - low) <= loc <= high + 1e-9 * abs(high - low):
                yield from (tick.label1, tick.label2)


def _texts(figure: Figure):
    """(text, pixel box) of every text drawn on the figure: its own (titles, captions),
    the legends', and per axes its title, axis labels, annotations and tick labels."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    texts = list(figure.texts)
    for legend in [*figure.legends, *(ax.get_legend() for ax in figure.axes)]:
        if legend is not None:
            texts += [legend.get_title(), *legend.get_texts()]
    for ax in figure.axes:
        if ax.get_visible():
            texts += [ax.title, ax.xaxis.label, ax.yaxis.label, *ax.texts, *_tick_labels(ax.xaxis), *_tick_labels(ax.yaxis)]
    return [(t, t.get_window_extent(renderer)) for t in texts if t.get_visible() and t.get_text().strip()]


def legibility_problems(figure: Figure, min_px: tuple[float, float] = tuple(np.array(MIN_SIZE_IN) * 100)) -> list[str]:
    """What makes a figure hard to read: smaller than ``min_px`` (default: the
    evaluation pictures' minimum at 100 dpi), text outside the canvas, texts on top of
    one another."""
    problems = []
    width, height = figure.get_size_inches() * figure.dpi
    min_width, min_height = min_px
    if width < min_width or height < min_height:
        problems.append(f"{width:.0f}x{height:.0f} px is under {min_width:.0f}x{min_height:.0f}")
    boxes = _texts(figure)
    canvas = figure.bbox
    for text, box in boxes:
        if box.x0 < canvas.x0 - 1 or box.y0 < canvas.y0 - 1 or box.x1 > canvas.x1 + 1 or box.y1 > canvas.y1 + 1:
            problems.append(f"{text.get_text()!r} is outside the canvas")
    for i, (a, box_a) in enumerate(boxes):
        for b, box_b in boxes[i + 1 :]:
            common = Bbox.intersection(box_a, box_b)
            if common is not None and common.width > 1 and common.height > 1:
                problems.append(f"{a.get_text()!r} overlaps {b.get_text()!r}")
    return problems


def test_the_legibility_check_catches_cut_and_overlapping_text():
    figure = Figure(figsize=(3.2, 3.0), dpi=100)
    ax = figure.subplots()
    ax.set_title("a title far too long for this small figure to hold on its canvas at all")
    figure.text(0.5, 0.5, "one")
    figure.text(0.5, 0.5, "two")
    problems = legibility_problems(figure)
    assert any("under" in p for p in problems)
    assert any("outside the canvas" in p for p in problems)
    assert any("overlaps" in p for p in problems)


def naive(name="naive"):
    return CallableController(CableLengthController(), per_cable=True, name=name)


@pytest.fixture(scope="module")
def evaluations():
    """Two controllers on a planar and a spatial robot; one trajectory alone (the case
    whose picture was too small) and three."""
    one = run_evaluation(["pid", naive()], "cdpr4", ["noisy_fixed"], max_cycles=150, progress=False)
    three = run_evaluation(["pid", "pid_ff", naive()], "cdpr8", ["spiral", "cardioid", "insect"], max_cycles=150, progress=False)
    return one, three


def test_violin_and_path_figures_are_legible(evaluations):
    for evaluation in evaluations:
        marks = compare_to_baseline(evaluation.runs)
        title = "cdpr8, m = 1 kg, ideal, pose noise 0 m, anchors off by up to 0.01 m, seeds 0, 1, 2"
        for figure in (violin_plot(evaluation.runs, marks, title), overlay_plot(evaluation.runs, title)):
            assert legibility_problems(figure) == []
            # Legends sit outside every axes.
            renderer = figure.canvas.get_renderer()
            for legend in figure.legends:
                box = legend.get_window_extent(renderer)
                assert not any(box.overlaps(ax.get_window_extent(renderer)) for ax in figure.axes)


def test_violins_use_a_log_error_axis_with_marks_above_the_data_and_explained(evaluations):
    _, evaluation = evaluations
    marks = compare_to_baseline(evaluation.runs)
    figure = violin_plot(evaluation.runs, marks, "cdpr8")
    ax_error = figure.axes[0]
    assert ax_error.get_yscale() == "log"
    annotations = [t for t in ax_error.texts if t.get_text() in set(marks["mark"])]
    assert len(annotations) == len(marks) == 6  # pid_ff and naive on three trajectories
    for annotation in annotations:
        x, y = annotation.xy
        trajectory = ["spiral", "cardioid", "insect"][round(x)]
        controller = "pid_ff" if x == pytest.approx(round(x)) else "naive"  # pid left, pid_ff centre, naive right
        run = next(r for r in evaluation.runs if r.trajectory == trajectory and r.controller == controller)
        assert y == pytest.approx(100 * run.tracking_error.max(), rel=1e-6)  # at the whisker's top
        assert annotation.get_position()[1] > 0 and annotation.get_va() == "bottom"  # and above it
    caption = figure.get_supxlabel()
    assert "Mann-Whitney" in caption and "p < 0.001" in caption


def test_side_by_side_table_has_every_statistic_and_the_marks(evaluations):
    _, evaluation = evaluations
    table = side_by_side(evaluation.runs)
    assert {"runs", "terminated", "mark", "p_less", "p_greater", *ERROR_STATISTICS} <= set(table.columns)
    assert len(table) == 3 * 3 and set(table.loc[table["controller"] == "pid", "mark"]) == {""}
    for _, row in table.iterrows():
        run = next(r for r in evaluation.runs if r.trajectory == row["trajectory"] and r.controller == row["controller"])
        e = run.tracking_error
        assert row["mean_m"] == pytest.approx(e.mean()) and row["max_m"] == pytest.approx(e.max())
        assert row["p95_m"] == pytest.approx(np.percentile(e, 95))
        assert row["over_5cm_share"] == pytest.approx((e > ERROR_THRESHOLD_M).mean())


def test_summary_reports_the_share_of_steps_over_the_threshold(evaluations, tmp_path):
    one, _ = evaluations
    summary = one.summary
    for run, (_, row) in zip(one.runs, summary.iterrows()):
        assert row["error_over_5cm_share"] == (run.tracking_error > 0.05).mean()
    write_artifacts(one, tmp_path, plots=False, step_records=False)
    text = (tmp_path / "summary.md").read_text()
    header = next(line for line in text.splitlines() if line.startswith("| robot") and "median_m" in line)
    for column in ("median_m", "mean_m", "p95_m", "max_m", "over_5cm_share", "terminated", "mark"):
        assert f"| {column} |" in header
    assert "error_over_5cm_share" in text


@pytest.mark.parametrize(("robot", "resolution"), [("cdpr4", 0.2), ("cdpr8", 0.2), ("cdpr8_crossed", 0.1)])
def test_workspace_maps_are_legible_with_complete_colour_bars(robot, resolution):
    # cdpr8_crossed at 0.1 m: its top plane is infeasible but for a few corner poses.
    m = marl.workspace.analyze(robot, resolution=resolution, progress=False)
    figure = marl.workspace.plot(m)
    # A row is as tall as its plane's aspect needs: cdpr4's one 6.8 m x 2.6 m row is wide and low.
    assert legibility_problems(figure, min_px=(1200, 320)) == []
    margin_bars = [ax.images[0].colorbar for ax in figure.axes if ax.get_title().startswith("capacity margin")]
    assert margin_bars
    for bar, ax in zip(margin_bars, [ax for ax in figure.axes if ax.get_title().startswith("capacity margin")]):
        values = ax.images[0].get_array()
        ticks = bar.get_ticks()
        if values.min() < 0 < values.max():
            assert (ticks < 0).any() and (ticks > 0).any() and 0 in ticks, ticks
            assert bar.norm.vcenter == 0
    # The cable-distance scale spans the plane's own values, not a fixed 1 mm - 1 m.
    for ax in figure.axes:
        if ax.get_title().startswith("smallest cable distance"):
            norm = ax.images[0].norm
            assert norm.vmax / norm.vmin < 1000


def _fake_checkpoint(tmp_path, folder, stem):
    """The shipped policy (PPO, fast preset, thesis layout) saved as a trainer's checkpoint."""
    from marl.train.checkpoint import load_policy, save_policy

    loaded = load_policy(ROOT / "policies" / "cdpr4_actuator.pt")
    return save_policy(tmp_path / folder / f"{stem}.pt", loaded.module, loaded.metadata)


def test_transfer_names_policies_by_file_or_label_never_by_run_folder(tmp_path):
    from marl.eval import controller_from_spec
    from marl.train.checkpoint import load_policy
    from marl.train.zero_shot import _split_label

    best = _fake_checkpoint(tmp_path, "main", "best")
    final = _fake_checkpoint(tmp_path, "main", "final")
    renamed = _fake_checkpoint(tmp_path, "main", "cdpr4_actuator")
    assert load_policy(best).default_name == "ppo_fast"
    assert load_policy(final).default_name == "ppo_fast_final"
    assert load_policy(renamed).default_name == "cdpr4_actuator"
    # marl evaluate names a checkpoint by the same rule, and NAME= still wins.
    assert controller_from_spec(f"actuator:{best}").name == "ppo_fast"
    assert controller_from_spec(f"mine=actuator:{best}").name == "mine"
    assert _split_label(f"mine={best}") == ("mine", best)
    assert _split_label(str(best)) == (None, best)
    with pytest.raises(ValueError, match="label 'a b'"):
        _split_label(f"a b={best}")


def test_transfer_table_and_headline_compare_on_every_statistic(tmp_path):
    from marl.train import transfer

    best = _fake_checkpoint(tmp_path, "main", "best")
    with pytest.raises(ValueError, match="label it NAME="):
        transfer([best, best], robots=["cdpr4"], out=tmp_path / "dup", progress=False)
    result = transfer(
        [f"shipped={best}"], robots=["cdpr4", "cdpr8"], out=tmp_path / "t", trajectories=["cardioid"], masses=[1.45],
        j_max=12, plots=False, progress=False,
    )
    text = result["transfer"].read_text()
    header = next(line for line in text.splitlines() if line.startswith("| robot"))
    for column in ("policy_median_m", "pid_median_m", "vs_own", "vs_pid", "policy_mean_m", "pid_mean_m", "policy_p95_m",
                   "pid_p95_m", "policy_max_m", "pid_max_m", "policy_over_5cm_share", "pid_over_5cm_share",
                   "policy_terminated", "pid_terminated", "mann_whitney"):
        assert f"| {column} |" in header, column
    assert "## shipped (" in text and "main" not in header
    headline = next(line for line in text.splitlines() if line.startswith("Against the PID"))
    for statistic in ("median", "mean", "95th-percentile", "largest", "over 5 cm", "early terminations", "Mann-Whitney"):
        assert statistic in headline
    assert "| shipped |" in result["report"].read_text()


def test_gallery_shows_every_picture_with_its_command_and_stays_small():
    text = (ROOT / "docs" / "gallery.md").read_text()
    images = sorted((ROOT / "docs" / "gallery").glob("*.png"))
    assert {"render_cdpr4.png", "workspace_cdpr8_crossed.png", "violin_cdpr4_m2.png", "paths_cdpr8.png", "learning_curves.png"} <= {p.name for p in images}
    for image in images:
        assert f"(gallery/{image.name})" in text, image.name
        assert image.stat().st_size < 150_000, image.name
    assert sum(p.stat().st_size for p in images) < 2_000_000
    sections = text.split("\n## ")[1:]
    assert all("```bash\n" in section and "![" in section for section in sections)
