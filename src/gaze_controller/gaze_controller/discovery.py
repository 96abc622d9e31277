"""Visual search that knows what it has not seen: a discovery map and the search action.

The paper closes with "a better visual search strategy is required that can work
together with the gaze allocation model". This module is that search, ROS-free; it is
selected by the trial condition ``search = map`` (``raster`` is the paper's systematic
search, :class:`gaze_controller.search.TableSearch`).

Discovery map (:class:`DiscoveryMap`). For every cell c of a grid over the table top,
``expected[c]`` is the expected number of objects in c that the visual memory does not
know (for a cell of 1 cm, the probability that one is there). It follows the task's
spawn rules (:class:`SpawnPrior`): ``initial_objects`` at the start, one new object
every ``period_s`` of sim time and one after every placement, each on a side drawn
with probability 1/2 and uniform over that side's spawn rectangle. With ``density[c]``
the share of one new object that falls in c (the rectangles' overlap with c, each
rectangle holding 1/2)::

    reset:      expected = initial_objects * density
    time dt:    expected += density * dt / period_s        (unseen cells grow)
    placement:  expected += density * per_placement
    a view:     expected[c] = 0 for every cell c the view sees (seen cells reset)

so a cell's value is ``density`` times the objects spawned since it was last seen (the
"time since that cell was last inside a view" of the issue; ``last_seen`` keeps that
time too). While the memory holds ``max_objects`` objects or more, the world skips its
spawns and the map does not grow. What the map leaves out: the 6 cm spacing between
objects and the other-side fallback when a side is full, objects hidden behind another
one or behind a held object (a view resets their cell all the same), and dropped
objects, which the memory already knows.

A view sees a cell when any object whose centre lies in the cell would be detected:
the cell's four corners, at the height of an object's centre, lie within the cone of
half-angle ``min(fov_h, fov_v) / 2 - margin`` around the optical axis (camera to
fixation). The messages give the eye's position and optical axis but not its roll,
and the iCub's eye does roll (tens of degrees away from the table centre); the cone is
the largest part of the image that is in view whatever the roll, so the map never
resets a cell the camera did not see (``tests/unit/test_discovery.py`` checks it on the
simulator's camera). The price: the image's corners count as unseen.

The search action (:class:`MapSearch`). A fixation f over candidate points on a grid
of the table is worth, to arm ms,

    S_ms(f) = D_ms(f) * W_ms                                                (search)

with D_ms(f) = sum of ``expected`` over the cells on ms's side that f would see (the
expected discoveries) and W_ms what a found object is worth to that arm
(:func:`found_object_worth`). S_ms is on the scale of eq. 2's gains
``max_p V^p_ms - max_o V^o_ms``: both are changes of the arm's value in the SMDP's own
unit, one option's reward. The strategies (:mod:`gaze_controller.strategies`) compare
the two per arm at every decision.

The value of a found object (the reading, see docs/design.md "The worth of a found
object"). In the paper's SMDP every option costs -1 and a side with nothing to do is
terminal with value 0, so read literally a discovered object lowers the arm's value
(0 -> max_o Q(s+, o), about -3.8). But the learnt SMDP's episode ends at a placement:
-max_o Q(s+, o) is the number of (discounted) options the arm's own policy pays for one
placement from s+, the state the discovery puts it in (its position and hand, with
objectsOnTable). The trial scores placements; an idle arm spends its time for nothing,
and a discovery lets it turn |max_o Q(s+, o)| options of otherwise idle time into one
placement. We price that placement at what it costs, in options:

    W_ms = -max_o Q_ms(s+_ms, o)   if arm ms has nothing to do (no admissible option)
    W_ms = 0                       otherwise: its next option does not depend on it

On the same scale, a look that raises an option's P_within by dP is worth
(Q - minQ) dP options of that arm's next placement. W is the full price of a
placement, an upper bound on what a discovery now rather than later gains: the object
may be found later anyway.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Iterable, Mapping, Optional, Tuple

import numpy as np

from gaze_controller.search import TableGeometry

SIDES = ("right", "left")          # right owns y < 0, left y > 0 (REP-103, design.md)


@dataclass(frozen=True)
class SpawnPrior:
    """Where and when objects the memory does not know appear (the world's spawn rules).

    ``x``, ``abs_y``: the spawn rectangle of each side (m), x in ``x`` and |y| in
    ``abs_y``, y < 0 for the right arm. ``period_s``: one new object every so many sim
    seconds; ``per_placement``: new objects after each placement; ``max_objects``:
    no spawn while so many objects are on the table.
    """

    x: Tuple[float, float] = (0.22, 0.30)
    abs_y: Tuple[float, float] = (0.04, 0.22)
    period_s: float = 60.0
    per_placement: float = 1.0
    max_objects: int = 8

    def __post_init__(self):
        if not (self.x[0] < self.x[1] and 0.0 <= self.abs_y[0] < self.abs_y[1]):
            raise ValueError(f"spawn rectangle x {self.x}, |y| {self.abs_y} is empty")
        if not (self.period_s > 0 and self.per_placement >= 0 and self.max_objects >= 0):
            raise ValueError("period_s must be > 0, per_placement >= 0, max_objects >= 0")


def found_object_worth(object_value: Optional[float], idle: bool) -> float:
    """W_ms: what a found object is worth to an arm, in the unit of eq. 2's gains.

    ``object_value`` is max_o Q_ms(s+, o), the arm's learnt value were an object to
    appear on its side (s+: its state with tableStatus objectsOnTable); ``idle``: the
    arm has no admissible option (nothing to do). The module doc gives the reading:
    W = -max_o Q(s+, o) for an idle arm, else 0; 0 also without a finite, negative
    ``object_value`` (a bridge that does not report it never searches on value).
    """
    if not idle or object_value is None:
        return 0.0
    v = float(object_value)
    return -v if math.isfinite(v) and v < 0.0 else 0.0


def _overlap(lo, hi, a, b):
    """Length of the overlap of intervals [lo, hi] (arrays) and [a, b]."""
    return np.clip(np.minimum(hi, b) - np.maximum(lo, a), 0.0, None)


class DiscoveryMap:
    """Expected objects the memory does not know, per table cell (see module doc).

    ``cell_m``: cell size; the grid covers ``table`` (its size rounded to whole cells).
    ``plane_z``: height at which a view must see a cell (an object's centre; default
    the table top). ``fov_deg``: (h, v) full FoV; ``margin_deg`` is taken off the cone.
    """

    def __init__(self, table: TableGeometry, prior: SpawnPrior = SpawnPrior(),
                 cell_m: float = 0.01, plane_z: Optional[float] = None,
                 fov_deg: Tuple[float, float] = (60.0, 40.0), margin_deg: float = 0.5):
        if not cell_m > 0:
            raise ValueError("cell_m must be > 0")
        self.table, self.prior, self.cell_m = table, prior, float(cell_m)
        (x0, x1), (y0, y1) = table.bounds
        self.nx = max(1, int(round((x1 - x0) / cell_m)))
        self.ny = max(1, int(round((y1 - y0) / cell_m)))
        self.origin = (float(x0), float(y0))
        xe = x0 + np.arange(self.nx + 1) * cell_m            # cell edges
        ye = y0 + np.arange(self.ny + 1) * cell_m
        cx, cy = (xe[:-1] + xe[1:]) / 2, (ye[:-1] + ye[1:]) / 2
        gx, gy = np.meshgrid(cx, cy, indexing="ij")
        self.centres = np.column_stack([gx.ravel(), gy.ravel()])          # (N, 2), index ix * ny + iy
        self.side = np.where(self.centres[:, 1] < 0.0, 0, 1)              # 0 right, 1 left
        self.plane_z = float(table.z if plane_z is None else plane_z)
        ex, ey = np.meshgrid(xe, ye, indexing="ij")
        self._corners = np.column_stack([ex.ravel(), ey.ravel(),
                                         np.full(ex.size, self.plane_z)])  # ((nx+1)(ny+1), 3)
        self.fov_deg = (float(fov_deg[0]), float(fov_deg[1]))
        self.half_angle = math.radians(min(self.fov_deg) / 2.0 - margin_deg)
        if not self.half_angle > 0:
            raise ValueError(f"FoV {fov_deg} deg leaves no cone after a {margin_deg} deg margin")
        # share of one new object per cell: each side's rectangle holds 1/2
        wx = _overlap(xe[:-1], xe[1:], *prior.x) / (prior.x[1] - prior.x[0])
        ay = prior.abs_y[1] - prior.abs_y[0]
        w_left = _overlap(ye[:-1], ye[1:], prior.abs_y[0], prior.abs_y[1]) / ay
        w_right = _overlap(ye[:-1], ye[1:], -prior.abs_y[1], -prior.abs_y[0]) / ay
        self.density = 0.5 * np.outer(wx, w_left + w_right).ravel()
        self.expected = np.zeros(len(self.centres))
        self.last_seen = np.full(len(self.centres), np.nan)
        self.t = None
        self.t0 = None

    @property
    def n_cells(self) -> int:
        return len(self.centres)

    # ---- the map's inputs ---------------------------------------------------------
    def reset(self, initial_objects: int, t: Optional[float] = None) -> None:
        """A new trial: ``initial_objects`` unknown objects spread by the prior; nothing seen."""
        self.expected = float(initial_objects) * self.density
        self.last_seen[:] = np.nan
        self.t = self.t0 = None if t is None else float(t)

    def _room(self, known_objects: int) -> float:
        return max(0.0, self.prior.max_objects - known_objects - float(self.expected.sum()))

    def advance(self, t: float, known_objects: int = 0) -> None:
        """Unseen cells grow by the periodic spawns up to sim time ``t`` (a time before
        the last one changes nothing; a non-finite one is a ValueError)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"sim time must be finite, got {t}")
        if self.t is None:
            self.t = self.t0 = t
            return
        dt = t - self.t
        if dt <= 0.0:
            return
        self.t = t
        self.expected += self.density * min(dt / self.prior.period_s, self._room(known_objects))

    def placement(self, known_objects: int = 0) -> None:
        """An object was placed: the world spawns ``per_placement`` new ones."""
        self.expected += self.density * min(self.prior.per_placement, self._room(known_objects))

    def visible(self, camera_xyz, fixation_xyz) -> np.ndarray:
        """(N,) bool: the cells a view from ``camera_xyz`` fixating ``fixation_xyz`` sees."""
        return self.visible_many(camera_xyz, np.reshape(fixation_xyz, (1, 3)))[0]

    def visible_many(self, camera_xyz, fixations_xyz) -> np.ndarray:
        """(F, N) bool: :meth:`visible` for F fixations from one camera position."""
        cam = np.asarray(camera_xyz, dtype=float).reshape(3)
        axes = np.asarray(fixations_xyz, dtype=float).reshape(-1, 3) - cam
        norm = np.linalg.norm(axes, axis=1)
        good = np.isfinite(norm) & (norm > 1e-9)
        axes = np.where(good[:, None], axes, 0.0) / np.where(good, norm, 1.0)[:, None]
        d = self._corners - cam                                   # (C, 3)
        along = axes @ d.T                                        # (F, C)
        ok = (along > 0.0) & (along * along >= math.cos(self.half_angle) ** 2 * (d * d).sum(1))
        ok &= good[:, None]
        ok = ok.reshape(-1, self.nx + 1, self.ny + 1)
        return (ok[:, :-1, :-1] & ok[:, 1:, :-1] & ok[:, :-1, 1:] & ok[:, 1:, 1:]).reshape(len(axes), -1)

    def observe(self, camera_xyz, fixation_xyz, t: float, known_objects: int = 0) -> np.ndarray:
        """A view at sim time ``t``: grow to ``t``, then reset the seen cells. Returns them."""
        self.advance(t, known_objects)
        seen = self.visible(camera_xyz, fixation_xyz)
        self.expected[seen] = 0.0
        self.last_seen[seen] = self.t
        return seen

    # ---- what it says -----------------------------------------------------------
    def expected_by_side(self, mask=None) -> Dict[str, float]:
        """Expected unknown objects per side, within ``mask`` (all cells if None)."""
        e = self.expected if mask is None else np.where(mask, self.expected, 0.0)
        return {s: float(e[self.side == i].sum()) for i, s in enumerate(SIDES)}

    def age(self, t: Optional[float] = None) -> np.ndarray:
        """(N,) sim s since each cell was last seen; cells never seen count the whole
        trial so far plus one second (older than any seen cell)."""
        t = self.t if t is None else float(t)
        if t is None:
            return np.ones(self.n_cells)
        never = (t - (self.t0 if self.t0 is not None else t)) + 1.0
        return np.where(np.isnan(self.last_seen), never, t - self.last_seen)

    def grid(self, values=None) -> np.ndarray:
        """(nx, ny) view of per-cell ``values`` (default ``expected``); [ix, iy] is x, y."""
        return np.asarray(self.expected if values is None else values).reshape(self.nx, self.ny)


class MapSearch:
    """The search action over a :class:`DiscoveryMap` (module doc).

    Candidate fixations lie on a grid of spacing ``spacing_m`` over the table, kept
    ``edge_m`` inside its edges; one the gaze refuses is dropped (``unreachable``: the
    iCub's eyes do not reach the table's near edge). The cells each candidate would see
    are computed once per trial from the first camera position (``set_camera``): the eye
    moves a few cm between fixations, which matters little for valuing a candidate; the
    map itself is updated with the true camera position of every view.
    """

    kind = "map"

    def __init__(self, dmap: DiscoveryMap, spacing_m: float = 0.02, edge_m: float = 0.02):
        if not spacing_m > 0:
            raise ValueError("spacing_m must be > 0")
        self.map = dmap
        (x0, x1), (y0, y1) = dmap.table.bounds
        xs = np.arange(x0 + edge_m, x1 - edge_m + 1e-9, spacing_m)
        ys = np.arange(y0 + edge_m, y1 - edge_m + 1e-9, spacing_m)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        self.candidates = np.column_stack([gx.ravel(), gy.ravel(),
                                           np.full(gx.size, dmap.table.z)])   # (F, 3)
        self.views = None              # (F, N) bool
        self._views_f = None
        self.camera_xyz = None

    @property
    def table(self) -> TableGeometry:
        return self.map.table

    def set_camera(self, camera_xyz) -> None:
        """Compute the candidates' views from this camera position."""
        cam = np.asarray(camera_xyz, dtype=float).reshape(3)
        self.camera_xyz = cam
        self.views = self.map.visible_many(cam, self.candidates)
        useful = self.views.any(axis=1)          # candidates that see at least one cell
        self.candidates, self.views = self.candidates[useful], self.views[useful]
        self._views_f = None

    def unreachable(self, fixation_xyz) -> bool:
        """The gaze refused this candidate (outside the oculomotor range): drop it, or the
        search would ask for it again at every decision. False if it is no candidate."""
        if self.views is None:
            return False
        d = np.linalg.norm(self.candidates - np.asarray(fixation_xyz, dtype=float).reshape(3), axis=1)
        keep = d > 1e-6
        if keep.all() or not keep.any():
            return False
        self.candidates, self.views = self.candidates[keep], self.views[keep]
        self._views_f = None
        return True

    def _need_views(self):
        if self.views is None:
            raise RuntimeError("MapSearch.set_camera must be called before searching")

    def discoveries(self) -> np.ndarray:
        """(F, 2): expected discoveries D_ms(f) per candidate, columns right, left."""
        self._need_views()
        cols = np.flatnonzero(self.map.expected > 0.0)      # the prior's cells only
        e = self.map.expected[cols]
        side = self.map.side[cols]
        by_side = np.column_stack([np.where(side == i, e, 0.0) for i in range(2)])
        return self.views[:, cols].astype(float) @ by_side

    def arm_gains(self, worth: Mapping[str, float]) -> Dict[str, Tuple[float, np.ndarray]]:
        """{arm: (max_f S_ms(f), its fixation)} for the arms named in ``worth`` (sides)."""
        d = self.discoveries()
        out = {}
        for arm, w in worth.items():
            s = d[:, SIDES.index(arm)] * float(w)
            f = int(np.argmax(s))
            out[arm] = (float(s[f]), self.candidates[f].copy())
        return out

    def most_discoveries(self) -> Tuple[float, np.ndarray]:
        """(max_f sum_ms D_ms(f), its fixation): where the most unknown objects are expected."""
        d = self.discoveries().sum(axis=1)
        f = int(np.argmax(d))
        return float(d[f]), self.candidates[f].copy()

    def stalest(self, sides: Optional[Iterable[str]] = None) -> np.ndarray:
        """The candidate that sees the most cells never seen on ``sides`` (all if None);
        with none left, the most cell-seconds unseen (ties: the most cell-seconds)."""
        self._need_views()
        if self._views_f is None:
            self._views_f = self.views.astype(np.float32)
        keep = np.ones(self.map.n_cells, dtype=bool) if sides is None else \
            np.isin(self.map.side, [SIDES.index(s) for s in sides])
        age = np.where(keep, self.map.age(), 0.0).astype(np.float32)
        score = self._views_f @ age
        never = self._views_f @ (keep & np.isnan(self.map.last_seen)).astype(np.float32)
        if never.max() > 0:
            score = np.where(never >= never.max() - 0.5, score, -1.0)
        return self.candidates[int(np.argmax(score))].copy()
