"""Search memory: what a mapless robot has mapped, where it has looked, and
the route that knowledge suggests (the history of thesis Section 4.2.1, kept
explicitly instead of in an LSTM).

Section 4.2.1 argues that a mapless robot which must keep landmarks in view
can stall in front of ground it dares not cross (Fig 4.4), and that only its
history can tell it which way round to go. A :class:`SearchMemory` is such a
history, built from nothing the robot lacks: its own pose estimate and the
landmarks its own FastSLAM has mapped so far (Eq 3.30's map ``m``). It keeps a
grid over the arena in which each cell is

- *blocked*: within ``clearance`` obstacle radii of a mapped landmark (a
  route crosses such cells only where there is no other way, see
  :meth:`SearchMemory.cost_to_go`);
- *known safe*: at least ``min_landmarks`` mapped landmarks lie within
  ``keep_range`` of it, so a robot there keeps localising;
- *blind*: it has been within sensing range of the robot, yet it is not
  known safe: what was seen there holds too few landmarks;
- *unknown*: never within sensing range.

Moving a metre through a known-safe cell costs 1, through an unknown cell
``unknown_cost`` and through a blind one ``blind_cost``: the free-space
assumption of planning in unknown terrain (Stentz 1994, D*; Koenig and
Likhachev 2002), made wary of the open ground the robot has looked at and
found empty. :meth:`SearchMemory.cost_to_go` is the cheapest such cost to the
goal from every cell (Dijkstra over the 8-connected grid); following it the
robot goes along the landmarks it knows, towards the part of the world it has
not seen yet, and when a wall it meets turns out to close the way, the cost
of that side rises and the route swings to the other. That is a search,
which no memoryless policy can do.

:meth:`SearchMemory.waypoint` is the point ``lookahead`` metres down that
route from the robot, or the goal once it is that close. Feeding it to agent
C in place of the goal (:class:`locsafe_core.envs.search_waypoint.SearchWaypoint`) gives
the network a goal it can reach without searching.

Units are metres; all arrays are numpy; one memory serves one episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

#: Cost per metre of a blocked cell: far above that of any route over free
#: cells on a grid of this size (at most a few times 1e4), so a route crosses
#: blocked cells only where there is no other way.
_BLOCKED = 1e9
_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))


@dataclass(frozen=True)
class SearchMemoryConfig:
    """The grid and the costs of a :class:`SearchMemory` (metres; costs per metre)."""

    resolution: float = 0.5
    sensing_range: float = 5.0
    keep_range: float = 4.5  # a known-safe cell has mapped landmarks this close
    min_landmarks: int = 1
    clearance: float = 1.3  # in obstacle radii, round each mapped landmark
    obstacle_radius: float = 1.0
    unknown_cost: float = 2.0
    blind_cost: float = 8.0
    free_radius: float = 0.75  # cells this close to the robot are never blocked: it is there

    def __post_init__(self) -> None:
        for name in ("resolution", "sensing_range", "keep_range", "clearance", "obstacle_radius"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not 1.0 <= self.unknown_cost <= self.blind_cost:
            raise ValueError(f"need 1 <= unknown_cost <= blind_cost, got unknown_cost="
                             f"{self.unknown_cost!r}, blind_cost={self.blind_cost!r}")
        if self.min_landmarks < 1:
            raise ValueError(f"min_landmarks must be at least 1, got {self.min_landmarks!r}")
        if self.free_radius < 0:
            raise ValueError(f"free_radius must be >= 0, got {self.free_radius!r}")


class SearchMemory:
    """One episode's memory over the arena ``bounds = (x0, x1, y0, y1)``.

    Call :meth:`update` after every filter step with the estimated pose and
    the mapped landmarks; then :meth:`cost_to_go` and :meth:`waypoint` read
    the route from it.
    """

    def __init__(self, bounds: tuple[float, float, float, float],
                 config: SearchMemoryConfig = SearchMemoryConfig()):
        x0, x1, y0, y1 = (float(b) for b in bounds)
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"bounds must be (x0, x1, y0, y1) with x1 > x0 and y1 > y0, got {bounds!r}")
        self.config = config
        self.origin = np.array([x0, y0])
        r = config.resolution
        xs, ys = np.arange(x0 + r / 2, x1, r), np.arange(y0 + r / 2, y1, r)
        self.shape = (len(ys), len(xs))
        self.centres = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)  # (H*W, 2), row-major
        self._edges = self._grid_edges()
        a, b, _ = self._edges
        # the CSR structure is fixed; each update only rewrites its weights
        self._graph = csr_matrix((np.arange(1, a.size + 1, dtype=float), (a, b)), shape=(self.n_cells,) * 2)
        self._order = self._graph.data.astype(int) - 1
        self._offsets = self._stencil(max(config.keep_range, config.clearance * config.obstacle_radius))
        self.observed = np.zeros(self.n_cells, dtype=bool)
        self.landmarks = np.empty((0, 2))
        self.pose = None
        self._field: tuple[tuple[float, float], np.ndarray, np.ndarray] | None = None

    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1]

    def _grid_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Both directions of every 8-neighbour pair: (from, to, length)."""
        h, w = self.shape
        index = np.arange(self.n_cells).reshape(h, w)
        a, b, length = [], [], []
        for dr, dc in _NEIGHBOURS:
            cols = slice(max(0, -dc), w - max(0, dc))
            shifted = slice(max(0, -dc) + dc, w - max(0, dc) + dc)
            u, v = index[:h - dr, cols].ravel(), index[dr:, shifted].ravel()
            a += [u, v]
            b += [v, u]
            length += [np.full(2 * u.size, np.hypot(dr, dc) * self.config.resolution)]
        return np.concatenate(a), np.concatenate(b), np.concatenate(length)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """Index of the cell holding each point ``(..., 2)``, clipped to the grid."""
        rc = np.floor((np.asarray(xy, dtype=float) - self.origin) / self.config.resolution).astype(int)
        col = np.clip(rc[..., 0], 0, self.shape[1] - 1)
        row = np.clip(rc[..., 1], 0, self.shape[0] - 1)
        return row * self.shape[1] + col

    def update(self, pose: np.ndarray, landmarks: np.ndarray) -> None:
        """Remember that the robot, at estimated ``pose`` ``(3,)`` (or ``(2,)``),
        looked round it, and that its map now holds ``landmarks`` ``(L, 2)``
        (rows of NaN, for landmarks not yet seen, are skipped)."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape[-1] not in (2, 3) or not np.all(np.isfinite(pose)):
            raise ValueError(f"pose must be 2 or 3 finite numbers, got {pose!r}")
        landmarks = np.asarray(landmarks, dtype=float).reshape(-1, 2)
        self.landmarks = landmarks[np.all(np.isfinite(landmarks), axis=1)]
        self.pose = pose[:2].copy()
        self.observed |= np.linalg.norm(self.centres - self.pose, axis=1) <= self.config.sensing_range
        self._field = None

    def _stencil(self, radius: float) -> np.ndarray:
        """Grid offsets ``(K, 2)`` (row, col) of every cell that can lie within
        ``radius`` of a point in the centre cell."""
        r = self.config.resolution
        n = int(np.ceil(radius / r)) + 1
        dr, dc = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
        keep = np.hypot(np.maximum(np.abs(dr) - 1, 0), np.maximum(np.abs(dc) - 1, 0)) * r <= radius
        return np.stack([dr[keep], dc[keep]], axis=1)

    def _near(self) -> tuple[np.ndarray, np.ndarray]:
        """Every cell within ``keep_range`` (or the clearance, if larger) of a
        mapped landmark, once per landmark, and its distance to that landmark (the stencil of cells round
        each landmark, not a cells x landmarks matrix)."""
        h, w = self.shape
        own = np.floor((self.landmarks - self.origin) / self.config.resolution).astype(int)
        row = own[:, 1, None] + self._offsets[:, 0]  # (L, K)
        col = own[:, 0, None] + self._offsets[:, 1]
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        cells = (row * w + col)[inside]
        lm = np.broadcast_to(np.arange(len(self.landmarks))[:, None], row.shape)[inside]
        dist = np.linalg.norm(self.centres[cells] - self.landmarks[lm], axis=1)
        c = self.config
        close = dist <= max(c.keep_range, c.clearance * c.obstacle_radius)
        return cells[close], dist[close]

    def cell_costs(self) -> np.ndarray:
        """Cost per metre of each cell ``(H*W,)``; blocked cells cost ``_BLOCKED``."""
        c = self.config
        blocked = np.zeros(self.n_cells, dtype=bool)
        if len(self.landmarks):
            cells, dist = self._near()
            in_range = np.bincount(cells[dist <= c.keep_range], minlength=self.n_cells)
            blocked[cells[dist < c.clearance * c.obstacle_radius]] = True
        else:
            in_range = np.zeros(self.n_cells, dtype=int)
        if self.pose is not None:
            blocked &= np.linalg.norm(self.centres - self.pose, axis=1) > c.free_radius
        safe = in_range >= c.min_landmarks
        cost = np.where(safe, 1.0, np.where(self.observed, c.blind_cost, c.unknown_cost))
        return np.where(blocked, _BLOCKED, cost)

    def cost_to_go(self, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cheapest cost from every cell to ``goal`` ``(2,)``, ``(H*W,)``, and
        each cell's next cell towards the goal (``-1`` at the goal and where
        unreachable).

        Blocked cells are a steep cost, not a wall: a route that must cross
        less than about a metre of them (a mapped landmark estimated within
        clearance of the goal, a pocket the robot has driven into) is kept,
        at a cost far above any free route; a cell whose cheapest route
        crosses more than that (costs ``_BLOCKED`` or more) reads as
        unreachable, ``inf``."""
        goal = np.asarray(goal, dtype=float)[:2]
        key = (float(goal[0]), float(goal[1]))
        if self._field is None or self._field[0] != key:
            cost = self.cell_costs()
            a, b, length = self._edges
            self._graph.data = (length * 0.5 * (cost[a] + cost[b]))[self._order]
            # from the goal outwards: the predecessor of a cell is its next step to the goal
            dist, nxt = dijkstra(self._graph, directed=True, indices=int(self.cell_of(goal)),
                                 return_predecessors=True)
            dist = np.where(dist >= _BLOCKED, np.inf, dist)
            self._field = (key, dist, np.where(np.isfinite(dist), nxt, -1))
        return self._field[1], self._field[2]

    def route(self, start: np.ndarray, goal: np.ndarray, max_length: float = np.inf) -> np.ndarray:
        """Cell centres ``(K, 2)`` from ``start``'s cell towards ``goal``, at most
        ``max_length`` metres of it; empty when the goal cannot be reached."""
        dist, nxt = self.cost_to_go(goal)
        cell = int(self.cell_of(np.asarray(start, dtype=float)[:2]))
        if not np.isfinite(dist[cell]):
            return np.empty((0, 2))
        cells, length = [cell], 0.0
        while nxt[cells[-1]] >= 0 and length < max_length:
            cells.append(int(nxt[cells[-1]]))
            length += float(np.linalg.norm(self.centres[cells[-1]] - self.centres[cells[-2]]))
        return self.centres[cells]

    def waypoint(self, goal: np.ndarray, lookahead: float) -> np.ndarray:
        """The point ``lookahead`` metres down the route from the robot's last
        pose, or ``goal`` itself once the route's end is that close or when
        there is no route (the robot then heads for the goal as before)."""
        if self.pose is None:
            raise RuntimeError("call update() before waypoint()")
        goal = np.asarray(goal, dtype=float)[:2]
        route = self.route(self.pose, goal, lookahead)
        if len(route) == 0 or self.cell_of(route[-1]) == self.cell_of(goal):
            return goal.copy()
        return route[-1].copy()
