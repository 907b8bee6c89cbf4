"""What a model steering a body in SE(2) sees of a step: what a driver sees, in the body's frame.

:class:`BodyView` observes a step ``x_from -> x_to`` between poses ``(x, y, heading)``:

- the step itself in ``x_from``'s frame (forward, left, turn), over the steering range: the
  SE(2) steering ball becomes ``|(forward, left)| + |turn| <= 1`` (the turn counted with
  SE(2)'s heading weight, :data:`derrt.spaces.HEADING_WEIGHT`);
- at ``x_to``: where the goal is in the body's frame (its direction as cosine and sine, the
  log of its distance in steering ranges) and how far the heading is from the goal's
  (sine and cosine);
- the geodesic cue at ``x_to``: the direction of the way to the goal
  (:mod:`derrt.distance_field`, the way of the body's reference point) in the body's frame,
  and whether the field has a way there;
- the clearance around the body at ``x_to``: the distance to the walls
  (:func:`derrt.clearance.clearance_map`) at :data:`PROBES` points spread evenly along the
  footprint's outline and at its reference point, in units of the body's radius, clipped to
  ``[-1, 3]``. The probes follow the problem's own footprint, so a model sees any body
  through the same number of features.

Every feature after the step depends on the end pose alone (``point_features``).
"""

from __future__ import annotations

import math

import numpy as np

from .clearance import clearance_map
from .exceptions import InvalidInputError
from .problem import Problem
from .spaces import HEADING_WEIGHT, wrap_angle

__all__ = ["PROBES", "BodyView"]

#: Points along the footprint's outline where the clearance is read (plus its reference point).
PROBES = 12
#: The clearance features' range, in body radii.
CLEARANCE_CLIP = (-1.0, 3.0)


class BodyView:
    """The observer of a body's steps in SE(2) (module docstring). Stateless between problems
    except for what it reads of the current one (its field, clearance map and probes)."""

    name = "body_view"
    #: What the SE(2) steer checks before planning with a model: it observes poses of a body.
    observes_poses = True
    point_features = True
    cue = True
    feature_names = (("forward", "left", "turn", "goal_cos", "goal_sin", "goal_log_distance",
                      "heading_error_sin", "heading_error_cos", "way_cos", "way_sin", "has_way")
                     + tuple(f"clearance_{i}" for i in range(PROBES)) + ("clearance_centre",))

    def __init__(self, lookahead: float = 1.0) -> None:
        self.lookahead = float(lookahead)
        self._problem: Problem | None = None

    def config(self) -> dict:
        return {"lookahead": self.lookahead}

    def distance_field(self, problem: Problem, step_size: float):
        from .distance_field import distance_field

        return distance_field(problem, self.lookahead * step_size)

    def _prepare(self, problem: Problem, step_size: float) -> None:
        if not (isinstance(problem, Problem) and problem.turns):
            raise InvalidInputError("the body_view observer watches a body in SE(2): a problem with a polygon "
                                    f"footprint; got {problem!r}")
        fp = problem.footprint
        outline = fp.polygon.exterior
        probes = [outline.interpolate(i / PROBES, normalized=True) for i in range(PROBES)]
        self._probes = np.array([[p.x, p.y] for p in probes] + [[0.0, 0.0]])   # (PROBES + 1, 2), body frame
        self._radius = fp.radius
        self._clearance = clearance_map(problem.world)
        self._field = self.distance_field(problem, step_size)
        self._problem, self._step = problem, step_size

    def observe(self, problem: Problem, x_from: np.ndarray, points: np.ndarray, step_size: float) -> np.ndarray:
        """Steps ``x_from -> points`` ((3,) or (m, 3), and (m, 3)) -> (m, len(feature_names))."""
        if problem is not self._problem or step_size != self._step:
            self._prepare(problem, step_size)
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty((len(p), len(self.feature_names)))
        out[:, :3] = self.steps(problem, x_from, p, step_size)
        self._at_end(p, step_size, out)
        return out

    def steps(self, problem: Problem, x_from: np.ndarray, points: np.ndarray, step_size: float) -> np.ndarray:
        """The step in ``x_from``'s frame over the steering range: (m, 3)."""
        a = np.broadcast_to(np.asarray(x_from, dtype=float), np.shape(points))
        d = np.asarray(points, dtype=float) - a
        c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
        inv = 1.0 / step_size
        return np.column_stack([(c * d[:, 0] + s * d[:, 1]) * inv, (c * d[:, 1] - s * d[:, 0]) * inv,
                                wrap_angle(d[:, 2]) * (HEADING_WEIGHT * inv)])

    def unstep(self, problem: Problem, x_from: np.ndarray, steps: np.ndarray, step_size: float) -> np.ndarray:
        """The poses that :meth:`steps` maps to ``steps`` from one pose ``x_from``."""
        x = np.asarray(x_from, dtype=float)
        c, s = math.cos(x[2]), math.sin(x[2])
        fwd, left = steps[:, 0] * step_size, steps[:, 1] * step_size
        turn = steps[:, 2] * step_size / HEADING_WEIGHT
        return np.column_stack([x[0] + c * fwd - s * left, x[1] + s * fwd + c * left, wrap_angle(x[2] + turn)])

    def _at_end(self, p: np.ndarray, step_size: float, out: np.ndarray) -> None:
        problem = self._problem
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        g = problem.goal
        vx, vy = g[0] - p[:, 0], g[1] - p[:, 1]
        gx, gy = c * vx + s * vy, c * vy - s * vx          # the goal in the body's frame
        dist = np.sqrt(gx * gx + gy * gy)
        here = dist > 0
        inv = 1.0 / np.where(here, dist, 1.0)
        out[:, 3] = np.where(here, gx * inv, 1.0)
        out[:, 4] = gy * inv
        out[:, 5] = np.log1p(dist * (1.0 / step_size))
        err = g[2] - p[:, 2]
        out[:, 6], out[:, 7] = np.sin(err), np.cos(err)
        way = self._field.way(p[:, :2])
        vx, vy = way[:, 0] - p[:, 0], way[:, 1] - p[:, 1]
        wx, wy = c * vx + s * vy, c * vy - s * vx
        length = np.sqrt(wx * wx + wy * wy)
        has = length > 0                                      # (NaN: no way there, False)
        inv = 1.0 / np.where(has, length, 1.0)
        out[:, 8] = np.where(has, wx * inv, 0.0)
        out[:, 9] = np.where(has, wy * inv, 0.0)
        out[:, 10] = has
        probes = self._probes
        px = p[:, None, 0] + c[:, None] * probes[:, 0] - s[:, None] * probes[:, 1]
        py = p[:, None, 1] + s[:, None] * probes[:, 0] + c[:, None] * probes[:, 1]
        clear = self._clearance.at(np.stack([px, py], axis=-1)) * (1.0 / self._radius)
        out[:, 11:] = np.minimum(np.maximum(clear, CLEARANCE_CLIP[0]), CLEARANCE_CLIP[1])
