"""The declared seam between the planner and a model (derrt.seam, derrt.observers).

Every shipped model offers exactly the capabilities its kind should; a model a user
writes with only the required methods plans; a capability a mode needs and the model
lacks is a clear error naming it; problems a model cannot steer in are refused before
planning (not 2-D; a grid world at another cell size than the raster the model watches).
"""

import numpy as np
import pytest
from shapely.geometry import box

import derrt
from derrt import seam
from derrt.envs import narrow_passage
from derrt.models import pretrained
from derrt.observers import Agents, Landmarks, Observer, ProposalObserver, RasterObserver, RowObserver
from derrt.steering import ModelSteer

from .helpers import MinimalModel

OPTIONAL = (seam.CandidateObserving, seam.RowScoring, seam.ChainStepping, seam.ProposalModel)
#: What each model kind offers beyond SequenceModel (every shipped one carries its settings).
OFFERS = {
    "HMMSteering": {seam.RowScoring},
    "AgentsHMMSteering": {seam.RowScoring},
    "GRUSteering": set(OPTIONAL),
    "AgentsGRUSteering": set(OPTIONAL),
    "PoseGRUSteering": set(),   # the SE(2) steer asks one expansion at a time
}


@pytest.fixture(scope="module")
def shipped():
    return {name: pretrained(name) for name in pretrained()}


def test_every_shipped_model_offers_what_its_kind_should(shipped):
    assert len(shipped) >= 8
    for name, model in shipped.items():
        assert seam.is_sequence_model(model), name
        for protocol in (seam.SequenceModel, seam.CarriesSteering, seam.KnowsTrainingStep):
            assert isinstance(model, protocol), (name, protocol)
        offered = {p for p in OPTIONAL if isinstance(model, p)}
        assert offered == OFFERS[type(model).__name__], name
        observer = model.observer
        rows = () if getattr(observer, "observes_poses", False) else (RowObserver,)   # a body's: one by one
        for protocol in (Observer, ProposalObserver, *rows):
            assert isinstance(observer, protocol), (name, protocol)
        assert observer.point_features is True
        assert isinstance(observer, RasterObserver) == (observer.name == "local_patch"), name


def test_a_minimal_user_model_plans_one_expansion_at_a_time():
    model = MinimalModel()
    assert seam.is_sequence_model(model) and not seam.is_sequence_model(MinimalModel)
    assert not any(isinstance(model, p) for p in OPTIONAL + (seam.CarriesSteering,))
    problem = narrow_passage("val", 0).problem
    result = derrt.plan(problem, model=model, max_samples=300, seed=0, step_size=6.0, classic_weight=0.0)
    assert result.stats.samples == 300 and len(result.tree) > 1
    assert len(model.calls) == 300 and max(model.calls) == 10     # the default k, one call per expansion
    steer = ModelSteer(model)
    assert steer.settings == seam.SteeringSettings()              # no carried settings: the defaults
    derrt.plan(problem, steer=steer, max_samples=100, seed=0)
    assert not steer._rows and not steer._chains                  # no rows: proposed one by one


class NoUnstep:
    """Landmarks without unstep(): an observer that cannot map a step back to a point."""

    def __init__(self):
        self._inner = Landmarks()
        self.name, self.feature_names, self.point_features = "landmarks", self._inner.feature_names, True

    def observe(self, *args):
        return self._inner.observe(*args)

    def steps(self, *args):
        return self._inner.steps(*args)

    def config(self):
        return {}


class WithProposal(MinimalModel):
    def proposal(self, state):
        return np.zeros((1, 2)), np.zeros((1, 2))


def test_proposal_mode_without_the_capability_names_what_is_missing():
    problem = narrow_passage("val", 0).problem
    with pytest.raises(derrt.InvalidInputError, match=r"MinimalModel has no proposal\(state\).*ProposalModel"):
        derrt.plan(problem, model=MinimalModel(), mode="proposal", max_samples=5)
    with pytest.raises(derrt.DerrtError, match=r"observer NoUnstep has no unstep\(\).*ProposalObserver") as info:
        ModelSteer(WithProposal(NoUnstep()), mode="proposal")
    assert "has no proposal" not in str(info.value)
    assert ModelSteer(WithProposal(), mode="proposal").mode == "proposal"
    with pytest.raises(derrt.InvalidInputError, match="HMMSteering has no proposal"):
        ModelSteer(pretrained("narrow_passage_hmm"), mode="proposal")


def test_a_model_observer_must_be_an_observer():
    with pytest.raises(derrt.InvalidTypeError, match="model.observer must be a derrt observer"):
        ModelSteer(MinimalModel(observer=object()))
    with pytest.raises(derrt.InvalidTypeError, match="lacks .*point_features"):
        derrt.models.HMMSteering(observer=type("Partial", (), {"name": "x", "feature_names": (),
                                                               "observe": len, "steps": len, "config": dict})())


def test_a_problem_that_is_not_2d_is_refused_before_planning():
    world = derrt.World([(0, 10), (0, 10), (0, 10)])
    problem = derrt.Problem(world, (1, 1, 1), (9, 9, 9))
    assert derrt.plan(problem, max_samples=10, seed=0).stats.samples == 10      # without a model it plans
    with pytest.raises(derrt.InvalidInputError, match="this problem has dimension 3"):
        derrt.plan(problem, model=pretrained("narrow_passage_hmm"), max_samples=10)
    steer = derrt.ModelSteer(pretrained("narrow_passage_hmm"))
    with pytest.raises(derrt.InvalidTypeError, match="bind\\(\\) needs a derrt.Problem, got None"):
        steer.bind(derrt.tree.SearchTree(np.zeros(2), capacity=4), 1.0, np.random.default_rng(0), None)


def _grid_problem(resolution: float) -> derrt.Problem:
    grid = np.zeros((40, 40), bool)
    grid[18:22, 5:35] = True
    world = derrt.World.from_occupancy(grid, resolution=resolution)
    return derrt.Problem(world, (2.5 * resolution, 2.5 * resolution), (37.5 * resolution, 37.5 * resolution),
                         goal_radius=resolution)


def test_a_map_at_another_cell_size_is_planned_in_the_models_cells_and_a_hand_bound_steer_is_refused():
    model = pretrained("occupancy_gru")
    metres, cells = _grid_problem(0.05), _grid_problem(1.0)
    a = derrt.plan(metres, model=model, max_samples=600, seed=2, checkpoints=(300, 600))
    b = derrt.plan(cells, model=model, max_samples=600, seed=2, checkpoints=(300, 600))
    np.testing.assert_allclose(a.tree.nodes, b.tree.nodes * 0.05, atol=1e-12)        # the same tree, in metres
    np.testing.assert_array_equal(a.tree.parents, b.tree.parents)
    np.testing.assert_allclose(a.path, b.path * 0.05, atol=1e-12)
    assert a.cost == pytest.approx(b.cost * 0.05) and a.goal_distance == pytest.approx(b.goal_distance * 0.05)
    assert [c.cost for c in a.stats.checkpoints] == pytest.approx([c.cost * 0.05 for c in b.stats.checkpoints])
    steer = ModelSteer(model)
    with pytest.raises(derrt.InvalidInputError,
                       match=r"watches the map at 1 unit per cell, this map has 0.05 units per cell: "
                             r"derrt.plan\(problem, model=...\) plans it in the model's cells by itself; a steer "
                             r"bound by hand "
                             r"\(or planned with checker=\) needs the map loaded with resolution=1 and "
                             r"origin=\(0, 0\), and the start and goal in cells too "
                             r"\(\(x - origin\) / 0.05, origin \(0.0, 0.0\)\) and the radii \(length / 0.05\)"):
        steer.bind(derrt.tree.SearchTree(metres.start, capacity=4), 4.0, np.random.default_rng(0), metres)
    assert derrt.plan(_grid_problem(1.0), model=model, max_samples=200, seed=0).stats.samples == 200
    # a polygon world has no cells of its own: the model rasterises it at its own size
    polygons = derrt.Problem(derrt.World([(0, 2), (0, 2)], [box(0.25, 0.9, 1.75, 1.1)]), (0.1, 0.1), (1.9, 1.9))
    assert derrt.plan(polygons, model=model, max_samples=50, seed=0).stats.samples == 50
    # a model that watches no raster plans on a grid world at any cell size
    plain = MinimalModel(observer=Agents())
    assert derrt.plan(_grid_problem(0.05), model=plain, max_samples=20, seed=0).stats.samples == 20


def test_a_goal_on_the_edge_of_a_map_in_metres_plans_and_stays_inside_it():
    # scaling to cells can round a point on the map's edge an ulp outside the cells' bounds
    grid = np.zeros((7, 7), bool)
    world = derrt.World.from_occupancy(grid, resolution=0.05, origin=(-10.0, -3.3))
    problem = derrt.Problem(world, world.low + 0.01, world.high, goal_radius=0.05)
    r = derrt.plan(problem, model=pretrained("occupancy_gru"), max_samples=200, seed=0)
    assert r.stats.samples == 200
    assert world.in_bounds(r.tree.nodes).all() and world.in_bounds(r.path).all()
