"""A body on a user's map files: pose queries where the footprint fits, and footprint_gru trained there."""

import numpy as np
import pytest
from PIL import Image

import derrt
from derrt.envs.map_files import MapQueries
from derrt.footprint_checker import FootprintChecker
from derrt.models import training

from .test_cli import derrt_cli, fails

SMALL = [[0.25, 0.15], [0.25, -0.15], [-0.25, -0.15], [-0.25, 0.15]]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A 6 m x 4 m map at 5 cm a cell: two rooms, a 0.2 m wall and a 0.9 m door."""
    grid = np.zeros((80, 120), dtype=bool)
    grid[[0, -1], :] = grid[:, [0, -1]] = True
    grid[:, 58:62] = True
    grid[31:49, 58:62] = False
    folder = tmp_path_factory.mktemp("site")
    Image.fromarray(np.where(grid[::-1], 0, 255).astype(np.uint8)).save(folder / "rooms.png")
    return folder


def test_pose_queries_fit_the_body_and_rebuild_from_their_record(site):
    queries = MapQueries(site, resolution=0.05, step_size=0.5, goal_radius=0.2, distance=(1.5, 5.0),
                         footprint=SMALL)
    fp = derrt.Footprint(SMALL)
    for seed in range(5):
        p = queries("train", seed).problem
        assert p.turns and p.footprint == fp and p.dim == 3
        assert FootprintChecker(p.world, fp).states_valid(np.array([p.start, p.goal])).all()
        assert 1.5 <= np.hypot(*(p.goal[:2] - p.start[:2])) <= 5.0
    again = MapQueries.from_dict(queries.to_dict())("train", 3).problem
    np.testing.assert_array_equal(again.start, queries("train", 3).problem.start)
    assert again.footprint == fp
    point = MapQueries(site, resolution=0.05, distance=(1.5, 5.0))("train", 3).problem   # no body: points
    assert point.dim == 2 and point.footprint is None
    with pytest.raises(derrt.InvalidInputError, match="disc"):
        MapQueries(site, resolution=0.05, distance=(1.5, 5.0), footprint=0.3)


def test_footprint_gru_trains_on_a_site_for_a_body(site, tmp_path):
    model, traces = training.train("footprint_gru", tmp_path / "m.npz", n_traces=2, max_samples=3000, n_jobs=1,
                                   progress=False, maps=site, resolution=0.05, distance=(1.5, 5.0),
                                   footprint=SMALL)
    assert traces.env == "maps" and len(traces) == 2
    assert traces.source["footprint"] == derrt.Footprint(SMALL).to_list()
    assert all(path.shape[1] == 3 for path in traces.paths)
    problem = traces.problem(0)
    assert problem.footprint == derrt.Footprint(SMALL)
    loaded = derrt.models.load(tmp_path / "m.npz")
    assert loaded.trained_on_["maps"] == traces.source["maps"] and loaded.steering_.k == 32
    result = derrt.plan(problem, model=loaded, max_samples=200, seed=0)
    assert result.path.shape[1] == 3
    with pytest.raises(derrt.InvalidInputError, match="footprint= trains a body's recipe"):
        training.train("occupancy_gru", maps=site, footprint=SMALL)
    with pytest.raises(derrt.InvalidInputError, match="default body"):
        training.train("footprint_gru", footprint=SMALL)


def test_the_cli_names_what_a_footprint_applies_to(site, tmp_path):
    fails(derrt_cli("train", "footprint_gru", "--footprint", str(SMALL)), "apply to --maps, as does --footprint")
    fails(derrt_cli("train", "occupancy_gru", "--maps", str(site), "--footprint", str(SMALL), "--out",
                    str(tmp_path / "m.npz")), "--footprint: occupancy_gru steers no body", "footprint_gru")
