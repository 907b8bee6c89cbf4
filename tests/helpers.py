"""Shared test helpers: random worlds and checks that do not use derrt's own geometry."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.affinity import rotate
from shapely.geometry import LineString, Point, box

import derrt
from derrt.observers import Landmarks


def random_world(seed: int, n_obstacles: int | None = None) -> derrt.World:
    """A world of up to 8 boxes (some rotated) and discs in a random rectangle."""
    rng = np.random.default_rng(seed)
    w, h = rng.uniform(20, 60, 2)
    n = rng.integers(0, 9) if n_obstacles is None else n_obstacles
    obstacles = []
    for _ in range(n):
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        if rng.random() < 0.3:
            obstacles.append(Point(cx, cy).buffer(rng.uniform(1, 6), quad_segs=6))
        else:
            sx, sy = rng.uniform(1, 12, 2)
            obstacles.append(rotate(box(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2),
                                    rng.uniform(0, 90)))
    return derrt.World([(0.0, w), (0.0, h)], obstacles)


def random_problem(seed: int, robot_radius: float = 0.0) -> derrt.Problem:
    rng = np.random.default_rng(seed + 10_000)
    world = random_world(seed)
    start = rng.uniform(world.low, world.high)
    goal = rng.uniform(world.low, world.high)
    return derrt.Problem(world, start, goal, goal_radius=float(rng.uniform(0.5, 3)),
                         robot_radius=robot_radius)


def segments_clear_exact(problem: derrt.Problem, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Reference motion check by GEOS (shapely): distance from each segment to the obstacles > r."""
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    deg = np.all(a == b, axis=1)
    if deg.any():
        lines[deg] = shapely.points(a[deg])
    union = problem.world.obstacle_union
    if union.is_empty:
        return np.ones(len(a), dtype=bool)
    return shapely.distance(lines, union) > problem.robot_radius


def path_clear_sampled(problem: derrt.Problem, path: np.ndarray, spacing: float | None = None) -> bool:
    """Fine-resolution check: points every ``spacing`` (default 1/5000 of the world's
    diagonal) along the path keep clear by > r."""
    spacing = spacing or problem.world.diagonal / 5000
    union = problem.world.obstacle_union
    pts = [path[:1]]
    for p, q in zip(path[:-1], path[1:]):
        n = max(int(np.ceil(np.linalg.norm(q - p) / spacing)), 1)
        pts.append(p + (q - p) * (np.arange(1, n + 1) / n)[:, None])
    pts = np.concatenate(pts)
    if not problem.world.in_bounds(pts).all():
        return False
    if union.is_empty:
        return True
    d = shapely.distance(shapely.points(pts), union)
    return bool(np.all(d > problem.robot_radius - 1e-12))


def assert_tree_consistent(problem: derrt.Problem, tree: derrt.TreeSnapshot) -> None:
    """Costs are root-path lengths, the parent graph is a tree, every edge is collision-free."""
    n = len(tree)
    assert tree.parents[0] == -1 and tree.costs[0] == 0.0
    assert np.allclose(tree.nodes[0], problem.start)
    if n == 1:
        return
    child = np.arange(1, n)
    par = tree.parents[1:]
    assert np.all((par >= 0) & (par < n))
    edge = np.linalg.norm(tree.nodes[child] - tree.nodes[par], axis=1)
    np.testing.assert_allclose(tree.costs[child], tree.costs[par] + edge, rtol=1e-9, atol=1e-9)
    # every node reaches the root, visiting each node once: no cycles
    children = [[] for _ in range(n)]
    for c, p in zip(child.tolist(), par.tolist()):
        children[p].append(c)
    seen = np.zeros(n, dtype=bool)
    stack = [0]
    while stack:
        i = stack.pop()
        assert not seen[i], "cycle in the tree"
        seen[i] = True
        stack.extend(children[i])
    assert seen.all(), "some nodes do not reach the root"
    assert segments_clear_exact(problem, tree.nodes[par], tree.nodes[child]).all()


def assert_valid_solution(problem: derrt.Problem, result: derrt.PlanResult) -> None:
    path = result.path
    assert path.ndim == 2 and path.shape[1] == 2 and len(path) >= 1
    np.testing.assert_allclose(path[0], problem.start)
    assert np.linalg.norm(path[-1] - problem.goal) <= problem.goal_radius + 1e-12
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert abs(result.cost - length) <= 1e-9 * max(1.0, length)
    if len(path) > 1:
        assert segments_clear_exact(problem, path[:-1], path[1:]).all()
    assert path_clear_sampled(problem, path)


def line(a, b) -> LineString:
    return LineString([a, b])


def state_from_root(model, problem, tree, i: int, step_size: float):
    """Node ``i``'s model state recomputed from scratch along its root path (a reference
    for the states a steer caches)."""
    chain = [i]
    while chain[-1] > 0:
        chain.append(int(tree.parents[chain[-1]]))
    s = model.initial_state(problem)
    for a, b in zip(chain[::-1][:-1], chain[::-1][1:]):
        f = model.observer.observe(problem, tree.nodes[a], tree.nodes[b][None], step_size)[0]
        s = model.advance(s, tree.nodes[a], tree.nodes[b], f)
    return s


class MinimalModel:
    """A user's model with only what SequenceModel requires (no settings, rows or proposal):
    it prefers steps along +x and counts the steps taken."""

    def __init__(self, observer=None):
        self.observer = observer if observer is not None else Landmarks()
        self.calls = []

    def initial_state(self, problem, step_size=None):
        return np.zeros(1)

    def score(self, state, x_from, candidates, mu, features):
        self.calls.append(len(candidates))
        return 2.0 * (candidates[:, 0] - x_from[0]), np.repeat(state[None] + 1.0, len(candidates), 0)

    def advance(self, state, x_from, x_to, features):
        return state + 1.0


def placed_body(footprint: derrt.Footprint, pose) -> shapely.Geometry:
    """The footprint's polygon at ``pose`` (x, y, heading), placed by shapely's own affine
    transforms (not derrt's)."""
    from shapely.affinity import translate

    x, y, heading = (float(v) for v in pose)
    turned = rotate(shapely.Polygon(footprint.points), heading, origin=(0.0, 0.0), use_radians=True)
    return translate(turned, x, y)


def sweep_clear(problem: derrt.Problem, path: np.ndarray, spacing: float | None = None) -> bool:
    """Whether the footprint swept along ``path`` (poses; each motion translating along the
    segment and turning the shorter way, at constant rates) meets no obstacle, judged by
    dense sampling of placed polygons: no point of the body moves more than ``spacing``
    (default a tenth of its margin) between two samples."""
    fp = problem.footprint
    spacing = fp.margin / 10.0 if spacing is None else spacing
    union = problem.world.obstacle_union
    for a, b in zip(path[:-1], path[1:]):
        turn = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
        travel = float(np.hypot(*(b[:2] - a[:2])) + fp.radius * abs(turn))
        n = max(int(np.ceil(travel / spacing)), 1)
        for t in np.linspace(0.0, 1.0, n + 1):
            p = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * turn)
            if not problem.world.in_bounds(np.array([p[:2]]))[0]:
                return False
            if not union.is_empty and placed_body(fp, p).intersects(union):
                return False
    return True
