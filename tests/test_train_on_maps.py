"""Training on a user's own maps: queries on map files, their traces, ``derrt train --maps``."""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

import derrt
from derrt.cli import main as cli
from derrt.envs.map_files import MapQueries
from derrt.exceptions import InvalidInputError, InvalidTypeError
from derrt.models import training
from derrt.traces import TraceSet, collect_traces
from tests.test_maps import write_image, write_movingai, write_ros


def rooms(n: int = 48) -> list[str]:
    """Two rooms joined by a door, as MovingAI rows (top row first)."""
    grid = np.zeros((n, n), bool)
    grid[[0, -1], :] = grid[:, [0, -1]] = True
    grid[:, n // 2] = True
    grid[n // 3:n // 3 + 4, n // 2] = False
    return ["".join("@" if b else "." for b in row) for row in grid]


@pytest.fixture
def site(tmp_path):
    d = tmp_path / "site"
    d.mkdir()
    write_movingai(d / "a.map", rooms())
    blocked = np.array([[c == "@" for c in row] for row in rooms(40)])
    write_image(d / "b.png", blocked)
    pixels = np.where(np.array([[c == "@" for c in row] for row in rooms(32)]), 0, 254)
    write_ros(d, pixels)                    # site.yaml + site.pgm: the YAML is the map, not the PGM
    (d / "notes.txt").write_text("not a map")
    return d


def test_queries_cover_every_map_once_each_in_turn_and_are_valid(site):
    q = MapQueries(site, distance=(10.0, 40.0))
    assert [p.rsplit("/", 1)[1] for p in q.paths] == ["a.map", "b.png", "site.yaml"]
    for seed in range(9):
        sc = q("train", seed)
        p = sc.problem
        assert sc.metadata["map"] == q.paths[seed % 3]
        assert sc.step_size == 4.0 and p.goal_radius == 2.0
        checker = derrt.collision.make_checker(p.world)
        assert checker.state_valid(p.start) and checker.state_valid(p.goal)
        assert 10.0 <= np.linalg.norm(p.goal - p.start) <= 40.0
        grid, cell, low = p.world.grid, p.world.cell_size, p.world.low
        labels, _ = ndimage.label(~grid)
        rows_cols = ((np.stack([p.start, p.goal]) - low) // cell).astype(int)[:, ::-1]   # (x, y) -> (row, col)
        assert labels[tuple(rows_cols[0])] == labels[tuple(rows_cols[1])] != 0
    a, b = q("train", 4), q("train", 4)
    assert a.problem.start.tolist() == b.problem.start.tolist()
    assert q("train", 4).problem.start.tolist() != q("val", 4).problem.start.tolist()


def test_resolution_scales_the_queries_world(site):
    q = MapQueries(site / "a.map", resolution=0.5, distance=(5.0, 20.0))
    p = q("train", 0).problem
    assert p.world.bounds.tolist() == [[0.0, 24.0], [0.0, 24.0]]
    assert 5.0 <= np.linalg.norm(p.goal - p.start) <= 20.0


def test_bad_folders_files_and_ranges(tmp_path, site, capsys):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidInputError, match="no map files in"):
        MapQueries(tmp_path / "empty")
    with pytest.raises(InvalidInputError, match="does not exist"):
        MapQueries([site / "a.map", tmp_path / "missing.map"])
    (tmp_path / "bad.map").write_text("type octile\nheight x\n")
    with pytest.raises(InvalidInputError, match="bad.map"):
        MapQueries(tmp_path / "bad.map")
    with pytest.raises(InvalidInputError, match="at least one map"):
        MapQueries([])
    with pytest.raises(InvalidTypeError, match="maps must be"):
        MapQueries(3)
    with pytest.raises(InvalidInputError, match="low < high"):
        MapQueries(site, distance=(20.0, 10.0))
    with pytest.raises(InvalidInputError, match="no start and goal 300-400 units apart.*a.map"):
        MapQueries(site / "a.map", distance=(300.0, 400.0))
    # a map in other units than one cell a unit: the real fix (--resolution) is named first
    assert cli(["train", "occupancy_gru", "--maps", str(site), "--out", str(tmp_path / "x.npz")]) == 2
    assert "pass --resolution 1" in capsys.readouterr().err
    assert cli(["train", "occupancy_gru", "--maps", str(site), "--resolution", "1", "--distance", "300", "400",
                "--out", str(tmp_path / "x.npz")]) == 2
    assert "no start and goal 300-400 units apart" in capsys.readouterr().err


def test_traces_on_maps_rebuild_their_problems_after_a_round_trip(site, tmp_path):
    q = MapQueries(site, distance=(10.0, 40.0))
    traces = collect_traces(q, 4, max_samples=1500, n_jobs=1, progress=False)
    assert traces.env == "maps" and traces.source == q.to_dict() and traces.step_size == 4.0
    traces.save(tmp_path / "t.npz")
    back = TraceSet.load(tmp_path / "t.npz")
    assert back.source == traces.source and back.seeds == traces.seeds
    for i in range(len(traces)):
        p, want = back.problem(i), q("train", traces.seeds[i]).problem
        assert p.goal.tolist() == want.goal.tolist() and p.start.tolist() == traces.paths[i][0].tolist()
        checker = derrt.collision.make_checker(p.world)
        assert checker.motions_valid(traces.paths[i][:-1], traces.paths[i][1:]).all()


@pytest.fixture
def quick_recipe(monkeypatch):
    """occupancy_gru's recipe with a tiny, fast model (the plumbing is under test, not the fit)."""
    from derrt.models.gru import GRUSteering
    from derrt.observers import LocalPatch

    quick = dataclasses.replace(training.RECIPES["occupancy_gru"],
                                build=lambda: GRUSteering(LocalPatch(11, goal=True), hidden=8, layers=1, embed=8,
                                                          epochs=2, seed=0))
    monkeypatch.setitem(training.RECIPES, "occupancy_gru", quick)


def test_train_on_maps_from_python_and_the_cli(site, tmp_path, quick_recipe, capsys):
    # resolution=1: the ROS map's 0.5-unit cells read as one unit each, the cells the model works in
    model, traces = training.train("occupancy_gru", tmp_path / "m.npz", maps=site, n_traces=3, max_samples=1500,
                                   n_jobs=1, progress=False, distance=(10.0, 40.0), resolution=1.0)
    assert traces.env == "maps" and len(traces) == 3
    loaded = derrt.models.load(tmp_path / "m.npz")
    assert loaded.steering_ == training.recipe_steering("occupancy_gru", model)
    assert loaded.recipe_ == model.recipe_ == "occupancy_gru"
    assert loaded.trained_on_ == model.trained_on_ == {
        "recipe": "occupancy_gru", "traces": "maps", "split": "train", "n_traces": 3, "max_samples": 1500,
        "maps": [str(site / n) for n in ("a.map", "b.png", "site.yaml")], "from_traces": None}
    r = derrt.plan(traces.problem(0), model=loaded, max_samples=300, seed=0)
    assert r.stats.samples == 300
    assert cli(["train", "occupancy_gru", "--maps", str(site), "--out", str(tmp_path / "c.npz"), "--traces", "3",
                "--samples", "1500", "--jobs", "1", "--distance", "10", "40", "--resolution", "1",
                "--save-traces", str(tmp_path / "t.npz")]) == 0
    assert "on 3 map files" in capsys.readouterr().out
    # the saved traces train again without collecting
    again, _ = training.train("occupancy_gru", tmp_path / "d.npz", traces_in=tmp_path / "t.npz", progress=False)
    assert again.step_size_ == 4.0


def test_maps_at_another_cell_size_than_the_model_watches_are_refused_with_the_fix(site, tmp_path, capsys):
    # site.yaml says 0.5 units per cell; occupancy_gru's patches are one unit per cell
    says = (r"site.yaml has 0.5 units per cell.*resolution=1 \(CLI: --resolution 1\).*and distances "
            r"\(--distance\) in cells: the map's units / 0.5")
    with pytest.raises(InvalidInputError, match=says):
        training.train("occupancy_gru", tmp_path / "m.npz", maps=site, n_traces=3, max_samples=1500, n_jobs=1,
                       progress=False, distance=(5.0, 12.0))
    assert not (tmp_path / "m.npz").exists()
    assert cli(["train", "occupancy_gru", "--maps", str(site), "--out", str(tmp_path / "c.npz"),
                "--distance", "5", "12"]) == 2
    assert "--resolution 1" in capsys.readouterr().err


def test_train_on_maps_errors(site, tmp_path, capsys):
    with pytest.raises(InvalidInputError, match="narrow_passage_gru cannot train on map files.*occupancy_gru"):
        training.train("narrow_passage_gru", tmp_path / "m.npz", maps=site)
    assert cli(["train", "occupancy_gru", "--maps", str(site)]) == 2
    assert "occupancy_gru on your own maps needs --out FILE" in capsys.readouterr().err
    with pytest.raises(InvalidInputError, match="pass maps too"):
        training.train("occupancy_gru", tmp_path / "m.npz", resolution=0.5)
    with pytest.raises(InvalidInputError, match="pass maps too"):
        training.train("occupancy_gru", tmp_path / "m.npz", distance=(1.0, 2.0))
    assert cli(["train", "occupancy_gru", "--maps", str(tmp_path / "nowhere"), "--out", "x.npz"]) == 2
    assert f"--maps {tmp_path / 'nowhere'}: no such folder or file" in capsys.readouterr().err
    with pytest.raises(InvalidTypeError, match="progress must be True or False, got 'yes'"):
        training.train("occupancy_gru", tmp_path / "m.npz", maps=site, progress="yes")
    other = TraceSet("bug_trap", "train", [np.zeros((2, 2))], [0], 4.0)
    other.save(tmp_path / "bt.npz")
    with pytest.raises(InvalidInputError, match="holds bug_trap/train traces; occupancy_gru trains on "
                                                "occupancy/train or maps/train"):
        training.train("occupancy_gru", tmp_path / "m.npz", traces_in=tmp_path / "bt.npz")


def test_the_readme_commands_plan_with_the_shipped_model_on_a_movingai_and_a_ros_map(site, tmp_path):
    # README: derrt plan --world MAP --start X Y --goal X Y [--model occupancy_gru], on a ROS map too
    assert derrt.models.pretrained("occupancy_gru").steering_.k == training.RECIPES["occupancy_gru"].steering["k"]
    assert cli(["plan", "--world", str(site / "a.map"), "--start", "5.5", "5.5", "--goal", "40.5", "40.5",
                "--model", "occupancy_gru", "--samples", "400", "--out", str(tmp_path / "a.png")]) == 0
    assert (tmp_path / "a.png").stat().st_size > 0
    assert cli(["plan", "--world", str(site / "site.yaml"), "--resolution", "1", "--origin", "0", "0",
                "--start", "3.5", "3.5", "--goal", "28.5", "27.5", "--model", "occupancy_gru",
                "--samples", "400"]) == 0
    # the same ROS map in its own units (0.5 per cell, origin (-2, 3)): planned in the model's cells
    assert cli(["plan", "--world", str(site / "site.yaml"), "--start", "-0.25", "4.75", "--goal", "12.25", "16.75",
                "--model", "occupancy_gru", "--samples", "400", "--time-limit", "5"]) == 0
    assert cli(["plan", "--world", str(site / "a.map"), "--start", "5.5", "5.5", "--goal", "40.5", "40.5",
                "--step-size", "4", "--time-limit", "1.5", "--out", str(tmp_path / "cue.png")]) == 0


def test_train_writes_nothing_unless_told_where_and_the_cli_saves_in_the_current_folder(
        site, tmp_path, quick_recipe, capsys, monkeypatch):
    shipped = training.shipped_path("occupancy_gru")
    before = shipped.stat().st_mtime_ns, shipped.read_bytes()
    traces = collect_traces(MapQueries(site, distance=(10.0, 40.0)), 2, max_samples=1500, n_jobs=1, progress=False)
    traces.save(tmp_path / "t.npz")
    model, _ = training.train("occupancy_gru", traces_in=tmp_path / "t.npz", progress=False)
    assert model.steering_ == training.recipe_steering("occupancy_gru", model)
    monkeypatch.chdir(tmp_path)
    assert cli(["train", "occupancy_gru", "--from-traces", "t.npz"]) == 0
    assert "wrote occupancy_gru.npz" in capsys.readouterr().out
    assert isinstance(derrt.models.load(tmp_path / "occupancy_gru.npz"), type(model))
    assert (shipped.stat().st_mtime_ns, shipped.read_bytes()) == before      # the package is untouched
    assert shipped.parent.name == "pretrained" and shipped.name == "occupancy_gru.npz"


def test_recipes_say_how_their_traces_are_collected():
    own = ("roundabout_gru", "roundabout_hmm", "footprint_gru")   # episodes; the cue's solutions in SE(2)
    assert all(training.RECIPES[n].collect is not None for n in own)
    assert all(r.collect is None for n, r in training.RECIPES.items() if n not in own)


@pytest.mark.slow
def test_the_cli_trace_bar_counts_each_trace_as_it_arrives(site, tmp_path):
    """The real ``derrt train --maps``: its bar on stderr shows 0/3, 1/3, 2/3 and 3/3 in turn
    (TQDM_MININTERVAL=0, read by tqdm's constructor, draws every update however quick)."""
    run = subprocess.run([sys.executable, "-m", "derrt.cli", "train", "occupancy_gru", "--maps", str(site),
                          "--out", str(tmp_path / "m.npz"), "--resolution", "1", "--distance", "10", "40",
                          "--traces", "3", "--samples", "1500", "--jobs", "1"],
                         capture_output=True, text=True, timeout=300, env=os.environ | {"TQDM_MININTERVAL": "0"})
    assert run.returncode == 0, run.stderr
    counts = [int(m[1]) for m in re.finditer(r"traces maps/train:[^\r\n]*?\| (\d)/3 ", run.stderr)]
    assert [c for i, c in enumerate(counts) if i == 0 or c != counts[i - 1]] == [0, 1, 2, 3], run.stderr
