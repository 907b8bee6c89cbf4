"""``derrt plan --footprint``: a body planned in SE(2) from the command line, its errors named."""

from __future__ import annotations

import json

import pytest
from shapely.geometry import box

import derrt

from .test_cli import derrt_cli, fails

RECT = "[[0.3,0.2],[0.3,-0.2],[-0.3,-0.2],[-0.3,0.2]]"


@pytest.fixture(scope="module")
def door_file(tmp_path_factory):
    world = derrt.World([(0, 6), (0, 4)], [box(2.9, 0, 3.1, 1.65), box(2.9, 2.35, 3.1, 4)])
    path = tmp_path_factory.mktemp("door") / "door.json"
    path.write_text(json.dumps(derrt.Problem(world, (1, 1), (5, 3)).to_dict()))
    return str(path)


def test_a_footprint_plans_through_a_door_and_draws_the_body(door_file, tmp_path):
    out = tmp_path / "door.png"
    run = derrt_cli("plan", "--world", door_file, "--footprint", RECT, "--start", "1", "1", "1.57",
                    "--goal", "5", "3", "0", "--goal-radius", "0.2", "--step-size", "1", "--samples", "1500",
                    "--out", str(out))
    assert run.returncode == 0, run.stderr
    assert "status=EXACT" in run.stdout and out.stat().st_size > 10_000


GOAL = ["--goal", "5", "3", "0"]


@pytest.mark.parametrize("args, phrases", [
    (["--start", "3", "1", "1.57", *GOAL], ["does not fit at the start pose (3, 1, 1.57)", "--start X Y YAW"]),
    (["--start", "1", "1", *GOAL], ["--start", "pose (x, y, heading)"]),
    (["--start", "1", "1", "0", "2", *GOAL], ["--start takes X Y", "got 4 numbers"]),
    (["--start", "1", "1", "0", *GOAL, "--heading-tolerance", "0"], ["--heading-tolerance", "> 0"]),
])
def test_footprint_errors_name_the_flag(door_file, args, phrases):
    fails(derrt_cli("plan", "--world", door_file, "--footprint", RECT, "--samples", "10", *args), *phrases)


def test_a_bad_footprint_is_named(door_file):
    fails(derrt_cli("plan", "--world", door_file, "--footprint", "[[0,0],[1,1]]", "--start", "1", "1", "0",
                    "--goal", "5", "3", "0"), "--footprint", "at least 3")


def test_a_disc_replaces_a_worlds_body_and_its_heading_tolerance(tmp_path):
    world = derrt.World([(0, 6), (0, 4)], [box(2.9, 0, 3.1, 1.65), box(2.9, 2.35, 3.1, 4)])
    body = derrt.Problem(world, (1, 1, 0), (5, 3, 0), heading_tolerance=0.3, footprint=json.loads(RECT))
    path = tmp_path / "body.json"
    path.write_text(json.dumps(body.to_dict()))
    run = derrt_cli("plan", "--world", str(path), "--footprint", "0.2", "--start", "1", "1", "--goal", "5", "3",
                    "--samples", "300")
    assert run.returncode in (0, 3) and "Traceback" not in run.stderr, run.stderr
    assert "status=" in run.stdout


def test_a_footprint_plans_on_a_map_file_in_metres():
    """A ROS map (the shipped office, 5 cm a cell) with a body and poses: the map is read as maps
    are, the body planned in SE(2)."""
    from pathlib import Path

    office = str(Path(derrt.__file__).parent / "sample_maps" / "office.yaml")
    run = derrt_cli("plan", "--world", office, "--footprint", RECT, "--start", "7.525", "6.325", "-1.615",
                    "--goal", "1.725", "6.475", "0.702", "--goal-radius", "0.2", "--samples", "3000")
    assert run.returncode == 0, run.stderr
    assert "status=EXACT" in run.stdout and "steer=cue" in run.stdout and "simplified_cost=" in run.stdout
