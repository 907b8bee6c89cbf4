import json
import subprocess
import sys

import numpy as np
import pytest
import shapely
from matplotlib.colors import to_rgb
from PIL import Image
from shapely.geometry import box

import derrt
from derrt.cli import main
from derrt.envs import DEMOS, demo


def derrt_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "derrt.cli", *args], capture_output=True, text=True, timeout=120)


def rgb(name: str) -> np.ndarray:
    return np.array(to_rgb(name)) * 255


def pixels(fig, img: np.ndarray, points) -> np.ndarray:
    """The written picture's (n, 3) colours at world ``points``: the figure's data-to-pixel transform
    (``plot`` draws at the resolution it writes, so display units are the file's pixels)."""
    assert img.shape[:2] == (round(fig.bbox.height), round(fig.bbox.width))
    fig.canvas.draw()   # the equal aspect ratio places the axes only when drawn
    xy = fig.axes[0].transData.transform(np.asarray(points, float))
    cols, rows = np.floor(xy[:, 0]).astype(int), np.floor(img.shape[0] - xy[:, 1]).astype(int)
    return img[rows, cols, :3].astype(float)


def outside_legend(fig, points) -> np.ndarray:
    fig.canvas.draw()
    frame = fig.axes[0].get_legend().get_window_extent().expanded(1.05, 1.05)
    return np.array([not frame.contains(*xy) for xy in fig.axes[0].transData.transform(np.asarray(points))])


@pytest.mark.slow
def test_cli_plans_a_demo_world_and_draws_the_path_over_free_space_and_the_obstacles(tmp_path):
    out = tmp_path / "plan.png"
    run = derrt_cli("plan", "--world", "channel", "--samples", "1500", "--seed", "2", "--out", str(out))
    assert run.returncode == 0 and "status=EXACT" in run.stdout and f"wrote {out}" in run.stdout
    assert run.stderr == ""
    img = np.asarray(Image.open(out).convert("RGB"))
    scenario = demo("channel")
    problem = scenario.problem
    planned = derrt.plan(problem, max_samples=1500, seed=2, step_size=scenario.step_size)   # the same run
    assert f"status=EXACT cost={planned.cost:.3f}" in run.stdout
    result = planned.simplified(seed=2)   # what the command draws: the path simplified
    assert f"simplified_cost={result.cost:.3f}" in run.stdout and result.cost <= planned.cost
    fig = derrt.viz.plot(result, problem)
    # the path: points along its edges, away from the start and goal markers, are in the path's colour
    along = np.concatenate([a + np.linspace(0, 1, 40)[:, None] * (b - a)
                            for a, b in zip(result.path[:-1], result.path[1:])])
    keep = (np.linalg.norm(along - problem.start, axis=1) > 2) & (np.linalg.norm(along - problem.goal, axis=1) > 3)
    keep &= outside_legend(fig, along)
    colours = pixels(fig, img, along[keep])
    assert keep.sum() > 50
    red = (colours[:, 0] > 150) & (colours[:, 0] - colours[:, 1] > 70) & (colours[:, 0] - colours[:, 2] > 70)
    assert red.mean() > 0.9, colours[~red][:5]
    # the obstacles: points well inside them are in the obstacles' colour (no tree, no path over them)
    grid = np.stack(np.meshgrid(np.linspace(0, 60, 61), np.linspace(0, 30, 31)), -1).reshape(-1, 2)
    inner = shapely.unary_union(problem.world.obstacles).buffer(-0.4)
    inside = shapely.contains_xy(inner, grid[:, 0], grid[:, 1]) & outside_legend(fig, grid)
    assert inside.sum() > 400
    assert np.abs(pixels(fig, img, grid[inside]) - rgb(derrt.viz.OBSTACLE_COLOR)).max() < 12
    # and free space far from the tree stays white somewhere: the picture is not a blank or grey canvas
    assert (pixels(fig, img, grid[~inside & outside_legend(fig, grid)]).min(axis=1) > 245).mean() > 0.05


@pytest.mark.slow
def test_a_passage_narrower_than_the_path_line_stays_visible(tmp_path):
    """A 0.2-unit channel across a 60-unit world is 3-4 pixels, less than the path line: the picture
    must still show its walls around the path (a bright pixel between the dark walls in every column)."""
    world = derrt.World([(0, 60), (0, 30)], [box(12, 0, 48, 15.9), box(12, 16.1, 48, 30)])
    problem = derrt.Problem(world, (8, 16), (52, 16), goal_radius=1.0)
    path = tmp_path / "gap.json"
    path.write_text(json.dumps(problem.to_dict() | {"step_size": 6.0}))
    out = tmp_path / "gap.png"
    run = derrt_cli("plan", "--world", str(path), "--goal-bias", "1", "--samples", "20", "--out", str(out))
    assert run.returncode == 0 and "status=EXACT" in run.stdout
    result = derrt.plan(problem, max_samples=20, goal_bias=1.0, step_size=6.0)   # straight down the channel
    assert np.allclose(result.path[:, 1], 16.0)
    fig = derrt.viz.plot(result, problem)
    img = np.asarray(Image.open(out).convert("RGB"))
    for x in np.linspace(14, 46, 17):
        column = pixels(fig, img, [(x, y) for y in np.linspace(15.5, 16.5, 41)])
        light = column.min(axis=1) > 170                          # a wall's outline, or free space
        red = (column[:, 0] > 150) & (column[:, 0] - column[:, 1] > 60)
        dark = np.abs(column - rgb(derrt.viz.OBSTACLE_COLOR)).max(axis=1) < 12
        assert light.any() and red.any() and dark[0] and dark[-1], (x, column.astype(int).tolist())


def test_cli_reads_a_world_file(tmp_path, capsys):
    problem = demo("maze").problem
    data = problem.to_dict() | {"step_size": 10.0}
    path = tmp_path / "world.json"
    path.write_text(json.dumps(data))
    # 300 samples do not solve the maze: the run is done, without a path (exit status 3)
    assert main(["plan", "--world", str(path), "--samples", "300", "--collision", "fcl"]) == 3
    printed = capsys.readouterr()
    assert "samples=300" in printed.out and "status=APPROXIMATE" in printed.out
    assert "no path reached the goal in 300 samples" in printed.err


def test_cli_reports_bad_input_as_an_error(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"bounds": [[0, 1], [0, 1]], "start": [5, 5], "goal": [0.5, 0.5]}))
    assert main(["plan", "--world", str(path)]) == 2
    assert "outside the world bounds" in capsys.readouterr().err
    assert main(["plan", "--world", str(tmp_path / "missing.json")]) == 2
    with pytest.raises(SystemExit) as exit_:
        main(["plan", "--samples", "many"])
    assert exit_.value.code == 2 and "invalid int value: 'many'" in capsys.readouterr().err


def test_plot_draws_every_demo_world(tmp_path):
    for name in DEMOS:
        problem = demo(name).problem
        result = derrt.plan(problem, max_samples=200, seed=0)
        fig = derrt.viz.plot(result, problem, path=tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
        ax = fig.axes[0]
        assert len(ax.collections) >= 1 and ax.get_xlim() == tuple(problem.world.bounds[0])


def test_demo_name_errors():
    with pytest.raises(derrt.InvalidInputError, match="unknown demo world 'nope'; valid names"):
        demo("nope")


def test_cli_uses_the_world_files_step_size(tmp_path, capsys):
    problem = demo("empty").problem
    path = tmp_path / "w.json"
    for step in (1.0, 50.0):
        path.write_text(json.dumps(problem.to_dict() | {"step_size": step}))
        # goal bias 1: every sample is the goal; with a step of 1 the tree crawls 1 m per
        # iteration and never arrives (127 m away: exit status 3); with 50 it arrives in 3 steps
        assert main(["plan", "--world", str(path), "--samples", "40", "--goal-bias", "1.0"]) == \
            (0 if step == 50.0 else 3)
        out = capsys.readouterr().out
        assert ("status=EXACT" in out) == (step == 50.0)


def test_cli_reports_an_unwritable_picture_before_planning(tmp_path, capsys):
    assert main(["plan", "--world", "empty", "--samples", "20", "--out", str(tmp_path / "no" / "x.png")]) == 2
    printed = capsys.readouterr()
    assert "--out" in printed.err and "does not exist" in printed.err and "status=" not in printed.out


def test_cli_plans_with_a_shipped_model_on_a_generated_instance(tmp_path, capsys):
    out = tmp_path / "np.png"
    assert main(["plan", "--world", "narrow_passage:test:3", "--model", "narrow_passage_gru", "--samples", "600",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "status=EXACT" in printed and "steer_time=" in printed and out.stat().st_size > 0
    # the same run through the API, with the model's carried settings
    from derrt.envs import narrow_passage
    from derrt.models import pretrained

    r = derrt.plan(narrow_passage("test", 3).problem, model=pretrained("narrow_passage_gru"), max_samples=600,
                   seed=0)
    assert f"cost={r.cost:.3f}" in printed


def test_cli_model_errors(tmp_path, capsys):
    assert main(["plan", "--world", "channel", "--model", "no_such_model"]) == 2
    assert "neither a shipped model" in capsys.readouterr().err
    assert main(["plan", "--world", "channel", "--k", "5"]) == 2
    assert "give --model too" in capsys.readouterr().err
    assert main(["plan", "--world", "narrow_passage:test"]) == 2
    assert "ENV:SPLIT:SEED" in capsys.readouterr().err


def test_plot_checks_its_arguments_types():
    problem = demo("empty").problem
    result = derrt.plan(problem, max_samples=20, seed=0)
    with pytest.raises(derrt.InvalidTypeError, match="problem must be a derrt.Problem, got int"):
        derrt.viz.plot(None, 3)
    with pytest.raises(derrt.InvalidTypeError, match="result must be a derrt.PlanResult or None, got Problem"):
        derrt.viz.plot(problem, problem)
    with pytest.raises(derrt.InvalidTypeError, match="show_tree must be True or False, got 1"):
        derrt.viz.plot(result, problem, show_tree=1)
    assert len(derrt.viz.plot(result, problem).axes[0].collections) == 1             # the tree
    assert len(derrt.viz.plot(result, problem, show_tree=False).axes[0].collections) == 0
