"""Random queries on a user's own map files: the environment behind ``derrt train --maps``.

A model specialised to a site learns from RRT* on that site's maps. :class:`MapQueries`
turns a folder of map files (anything :meth:`derrt.World.load` reads) into instances
``(split, seed) -> Scenario`` like the built-in generators: instance ``seed`` is on map
``seed % len(paths)`` (files in sorted order), with start and goal free cell centres
in one 4-connected free region, ``distance`` world units apart, drawn from the split's
own random stream. With a polygon ``footprint`` the queries are poses for that body: the
positions drawn as above, each with a uniform heading, redrawn until the footprint fits at
both (:class:`derrt.footprint_checker.FootprintChecker`). A trace file records the map paths
and settings (:meth:`MapQueries.to_dict`), so the same queries can be rebuilt to train on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import ndimage

from .. import _validate
from ..exceptions import InvalidInputError, InvalidTypeError
from ..problem import Problem
from ..world import World
from .scenario import Scenario
from .splits import split_rng

#: Tries at drawing a start and goal before a map is declared unable to hold a query.
TRIES = 1000
#: One load per map file (path, resolution, modification time) and process, with its
#: raster's free regions: workers plan many queries on a map.
_MAPS: dict[tuple[str, float | None, int], tuple[World, np.ndarray, float, tuple[np.ndarray, np.ndarray]]] = {}
#: A body's checker per map, resolution and footprint (map queries for a body fit it at both ends).
_CHECKERS: dict[tuple, object] = {}


def free_query(grid: np.ndarray, rng: np.random.Generator, distance: tuple[float, float], cell_size: float = 1.0,
               origin: Sequence[float] = (0.0, 0.0), regions: tuple[np.ndarray, np.ndarray] | None = None
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """Start and goal: free cell centres of ``grid`` (row 0 at the lower y, True = blocked)
    in one 4-connected free region, ``distance`` apart; None after :data:`TRIES` draws.
    ``regions``: :func:`free_regions` of ``grid``, if already known."""
    labels, free = regions or free_regions(grid)
    low = np.asarray(origin, dtype=float)
    for _ in range(TRIES):
        i, j = rng.integers(len(free), size=2)
        s = low + (free[i][::-1] + 0.5) * cell_size                  # (row, col) -> (x, y)
        g = low + (free[j][::-1] + 0.5) * cell_size
        if labels[tuple(free[i])] == labels[tuple(free[j])] and distance[0] <= np.hypot(*(g - s)) <= distance[1]:
            return s, g
    return None


def free_regions(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 4-connected free regions' labels of ``grid`` and its free cells (row, col)."""
    return ndimage.label(~grid)[0], np.argwhere(~grid)


class MapQueries:
    """Start-goal queries on map files, as a ``(split, seed) -> Scenario`` generator.

    ``maps``: a folder (every file in it with a suffix :meth:`derrt.World.load` knows)
    or a list of files. ``resolution`` is passed to the loader (world units per cell
    for images and MovingAI maps; a ROS YAML carries its own). ``step_size`` and
    ``goal_radius`` are the scenarios' (a model's training step), ``distance`` the
    start-goal range in world units; ``footprint`` (a polygon, as :meth:`derrt.Footprint.parse`
    reads it) makes the queries poses of that body (module docstring).
    """

    def __init__(self, maps: str | Path | Sequence[str | Path], *, resolution: float | None = None,
                 step_size: float = 4.0, goal_radius: float = 2.0,
                 distance: tuple[float, float] = (30.0, 100.0), footprint=None) -> None:
        from ..footprint import Footprint
        from ..maps import SUFFIXES

        self.footprint = None if footprint is None else Footprint.parse(footprint)
        if self.footprint is not None and self.footprint.is_disc:
            raise InvalidInputError(f"footprint {self.footprint!r} is a disc: map queries take a polygon body")

        if isinstance(maps, (str, Path)):
            given = Path(maps)
            if not given.exists():
                raise InvalidInputError(f"maps {str(maps)!r}: no such folder or file")
            paths = [given]
            if given.is_dir():
                paths = sorted(p for p in given.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES
                               and not _is_ros_image(p))
                if not paths:
                    raise InvalidInputError(f"no map files in {str(maps)!r} (looked for {', '.join(SUFFIXES)})")
        elif isinstance(maps, Sequence):
            paths = [Path(p) for p in maps]
            if not paths:
                raise InvalidInputError("maps must name at least one map file")
        else:
            raise InvalidTypeError(f"maps must be a folder, a file or a list of files, got {type(maps).__name__}")
        self.paths = tuple(str(p) for p in paths)
        self.resolution = _validate.real("resolution", resolution, minimum=0.0, strict=True, allow_none=True)
        self.step_size = _validate.real("step_size", step_size, minimum=0.0, strict=True)
        self.goal_radius = _validate.real("goal_radius", goal_radius, minimum=0.0, strict=True)
        lo, hi = (_validate.real("distance", d, minimum=0.0) for d in distance)
        if not lo < hi:
            raise InvalidInputError(f"distance must be a range (low, high) with low < high, got {distance!r}")
        self.distance = (lo, hi)
        for p in self.paths:                      # fail now, on a bad file or map, not in a worker later
            self._query(p, np.random.default_rng(0))

    def world(self, path: str) -> World:
        return self._map(path)[0]

    def _map(self, path: str) -> tuple[World, np.ndarray, float, tuple[np.ndarray, np.ndarray]]:
        """The map's world, its grid and cell size (a JSON world: rasterised at one unit) and
        :func:`free_regions`, loaded once per process."""
        try:
            key = (path, self.resolution, Path(path).stat().st_mtime_ns)
        except OSError:
            key = (path, self.resolution, -1)     # World.load names the missing file
        if key not in _MAPS:
            world = World.load(path, resolution=self.resolution)
            grid, cell = (world.grid, world.cell_size) if world.grid is not None else (world.occupancy(1.0), 1.0)
            _MAPS[key] = world, grid, cell, free_regions(grid)
        return _MAPS[key]

    def __len__(self) -> int:
        return len(self.paths)

    def __call__(self, split: str = "train", seed: int = 0) -> Scenario:
        path = self.paths[seed % len(self.paths)]
        start, goal = self._query(path, split_rng(split, seed))
        problem = Problem(self.world(path), start, goal, goal_radius=self.goal_radius, footprint=self.footprint)
        meta = {"split": split, "seed": seed, "map": path}
        return Scenario(f"maps/{Path(path).name}/{split}/{seed}", problem, step_size=self.step_size, metadata=meta)

    def _query(self, path: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        world, grid, cell, regions = self._map(path)
        for _ in range(1 if self.footprint is None else TRIES):
            query = free_query(grid, rng, self.distance, cell, world.low, regions)
            if query is None:
                raise InvalidInputError(f"no start and goal {self.distance[0]:g}-{self.distance[1]:g} units apart "
                                        f"in one free region of {path!r}: pass a smaller distance range")
            if self.footprint is None:
                return query
            poses = np.column_stack([np.array(query), rng.uniform(-np.pi, np.pi, 2)])
            if self._checker(path).states_valid(poses).all():
                return poses[0], poses[1]
        raise InvalidInputError(f"the footprint {self.footprint.to_list()} fits at no start and goal "
                                f"{self.distance[0]:g}-{self.distance[1]:g} units apart on {path!r} in {TRIES} "
                                "tries")

    def _checker(self, path: str):
        from ..footprint_checker import FootprintChecker

        key = (path, self.resolution, self.footprint)
        if key not in _CHECKERS:
            _CHECKERS[key] = FootprintChecker(self.world(path), self.footprint)
        return _CHECKERS[key]

    def to_dict(self) -> dict:
        out = {"maps": list(self.paths), "resolution": self.resolution, "step_size": self.step_size,
               "goal_radius": self.goal_radius, "distance": list(self.distance)}
        if self.footprint is not None:
            out.update(footprint=self.footprint.to_list(), footprint_margin=self.footprint.margin)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> MapQueries:
        footprint = data.get("footprint")
        if footprint is not None:
            from ..footprint import Footprint

            footprint = Footprint(footprint, margin=data.get("footprint_margin"))
        return cls(data["maps"], resolution=data.get("resolution"), step_size=data["step_size"],
                   goal_radius=data["goal_radius"], distance=tuple(data["distance"]), footprint=footprint)

    def __repr__(self) -> str:
        body = "" if self.footprint is None else f", footprint={self.footprint!r}"
        return f"MapQueries({len(self.paths)} maps, distance={self.distance}, step_size={self.step_size:g}{body})"


def _is_ros_image(path: Path) -> bool:
    """Whether an image is the picture a ROS YAML beside it names (the YAML is the map)."""
    if path.suffix.lower() not in (".png", ".pgm", ".ppm"):
        return False
    import yaml

    for yaml_path in [*path.parent.glob("*.yaml"), *path.parent.glob("*.yml")]:
        try:
            data = yaml.safe_load(yaml_path.read_text())
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            continue
        if isinstance(data, dict) and (yaml_path.parent / str(data.get("image", ""))).resolve() == path.resolve():
            return True
    return False
