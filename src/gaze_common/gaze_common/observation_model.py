"""Observation model of the monocular table-plane estimate (paper Sec. 2, "Visual
Analysis", Fig. 2; docs/model.md, "The observation model").

The right eye estimates an entity's location by intersecting the pixel ray with the
table plane; that estimate is noisy and biased, most of all away from the fixation
point. The paper learns the error offline as 405 bivariate Gaussians, "each
representing a particular relationship between the position of the camera, the
location of the fixation point and the object". This module makes that relationship
explicit:

* oculomotor cell (9) = 3 azimuth x 3 elevation bins of the gaze direction
  camera_xyz -> fixation_xyz (azimuth positive to the left, elevation negative when
  looking down);
* relative cell (45) = 9 lateral x 5 depth bins of (location - fixation) on the table
  plane, in the gaze-aligned frame: depth axis u = horizontal projection of the
  camera -> fixation direction, lateral axis l = u rotated +90 deg (positive to the
  left, REP-103). The middle lateral bin is "in line with" the fixation point, the
  outer ones "left of" / "right of" it (Fig. 2 B-D).

cell = oculomotor * 45 + relative, oculomotor = az_bin * 3 + el_bin,
relative = lat_bin * 5 + depth_bin. All outer bins are open-ended (values beyond the
last edge fall in the last bin).

Error frame: each cell's Gaussian is stored for the error ``estimate - true`` in the
gaze-aligned (depth, lateral) frame, because the ray-intersection error lies mostly
along the viewing direction; storing it gaze-aligned keeps a cell's shape valid over
the whole azimuth range of its oculomotor bin. Queries rotate it into the robot frame.

Noise factor k (paper Sec. 3, Fig. 3 B): multiplies both standard deviations of every
Gaussian, i.e. the covariance by k**2. The mean (bias) is not scaled.

Note on sparse cells (how ``fit`` never leaves a cell degenerate): a cell with at
least ``min_samples`` samples keeps its sample mean and unbiased covariance ("data").
A cell with fewer is shrunk toward a parent estimate with ``prior_strength``
pseudo-samples (the normal-inverse-Wishart posterior point estimate):
mean = (n m + n0 m_p) / (n + n0),
cov = (S + n0 Sigma_p + n n0 / (n + n0) (m - m_p)(m - m_p)^T) / (n + n0),
with S the cell's scatter matrix ("shrunk" when n > 0, "parent" when n = 0). The
parent is the first of these with at least ``min_samples`` samples: the pooled
relative-position neighbours (lateral +-1, depth +-1, excluding the cell) in the same
oculomotor cell, because the error varies smoothly with the offset from the fixation
point; else the pooled oculomotor cell; else the global pool. Finally every
covariance's eigenvalues are clamped from below at ``cov_floor_m**2`` (default
(1 mm)^2) so that no cell is singular, even in a noiseless simulator.

Per-kind models: the error depends on the entity's shape as well as on the
relationship above (a 10 cm open box 3 cm high is not a 4 cm cylinder 6 cm high), so a
model can carry one sub-model per kind, ``for_kind(kind)`` (the paper leaves it
open: it calibrates with objects). The objects' model is the model itself; the
containers' is ``kind_models["container"]``, fitted from container samples and stored in
the same file. Applying the objects' cell means to containers put container beliefs
5-7 mm off (bench/repeated_looks_bench.py: median 5.9 mm after 10 looks), so almost
every moveToContainer failed at a 0.5 cm threshold. A model without a container sub-model
serves both kinds (synthetic models in tests). ``kind_groups`` splits vectorised calls
by kind.

Depth planes: the error depends on the plane the camera casts its ray onto (the
table top, as the paper has it, or the entity's mid-height, a reading beside it;
vocabulary.DEPTH_PLANES), so each plane has its own calibrated model, in its own file
(``default_path(plane)``), which records its plane (``depth_plane``). ``load(...,
depth_plane=...)`` refuses a file of another plane. The simulator, the visual memory
and the gaze arbiter load both (gaze_common.params.load_observation_models) and take a
trial's by its ``TrialConditions.depth_plane``: always the model of the camera that
made the estimate.

All maths on 2x2 matrices is closed form (inverse, determinant, Cholesky, eigen
clamp) and vectorised over samples; there is no Python loop per sample.
"""
from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, DEPTH_PLANES, KIND_CONTAINER

FORMAT_VERSION = 1
N_AZIMUTH = 3
N_ELEVATION = 3
N_LATERAL = 9
N_DEPTH = 5
N_OCULOMOTOR = N_AZIMUTH * N_ELEVATION          # 9
N_RELATIVE = N_LATERAL * N_DEPTH                # 45
N_CELLS = N_OCULOMOTOR * N_RELATIVE             # 405

#: chi-square quantile, 2 degrees of freedom, p = 0.95: -2 ln(0.05).
CHI2_2_95 = -2.0 * math.log(0.05)               # 5.991

#: Lateral edges (m): in line within +-2 cm (half an object's 4 cm diameter), then
#: 4, 4 and 5 cm wide bins left and right, open beyond +-15 cm.
DEFAULT_LATERAL_EDGES = (-0.15, -0.10, -0.06, -0.02, 0.02, 0.06, 0.10, 0.15)
#: Depth edges (m): at the fixation depth within +-3 cm, near/far to +-8 cm, open
#: beyond. Depth errors grow with distance along the ray, hence fewer, wider bins.
DEFAULT_DEPTH_EDGES = (-0.08, -0.03, 0.03, 0.08)
DEFAULT_MIN_SAMPLES = 10
DEFAULT_PRIOR_STRENGTH = 5.0
DEFAULT_COV_FLOOR_M = 1e-3

_LOG_2PI = math.log(2.0 * math.pi)
_FILLS = ("data", "shrunk", "parent")
_PARENTS = ("none", "neighbours", "oculomotor", "global")
_SAMPLE_KEYS = ("camera_xyz", "fixation_xyz", "true_xy", "estimate_xy")
#: the key of each kind's sub-model in ``ObservationModel.kind_models`` / the model file
KIND_KEYS = {KIND_CONTAINER: "container"}


# ----------------------------------------------------------------------------
# Geometry
# ----------------------------------------------------------------------------
def gaze_axes(camera_xyz, fixation_xyz):
    """Unit depth axis u (..., 2) on the table plane, azimuth and elevation (...).

    u is the horizontal projection of camera -> fixation; the lateral axis is
    l = (-u_y, u_x) (positive to the left). A vertical gaze has no horizontal
    direction: u falls back to the robot's x axis so the frame is always defined.
    """
    cam = np.asarray(camera_xyz, dtype=float)
    fix = np.asarray(fixation_xyz, dtype=float)
    d = fix - cam
    horiz = np.hypot(d[..., 0], d[..., 1])
    ok = horiz > 1e-9
    safe = np.where(ok, horiz, 1.0)
    ux = np.where(ok, d[..., 0] / safe, 1.0)
    uy = np.where(ok, d[..., 1] / safe, 0.0)
    azimuth = np.arctan2(uy, ux)
    elevation = np.arctan2(d[..., 2], horiz)
    return np.stack([ux, uy], axis=-1), azimuth, elevation


def _to_gaze(vx, vy, ux, uy):
    """Robot-frame (x, y) components -> gaze-frame (depth, lateral)."""
    return vx * ux + vy * uy, vy * ux - vx * uy


def _to_robot(vd, vl, ux, uy):
    """Gaze-frame (depth, lateral) components -> robot-frame (x, y)."""
    return vd * ux - vl * uy, vd * uy + vl * ux


def _bin(values, edges, dtype=np.int16):
    """Bin index = number of edges <= value (open-ended outer bins).

    Same as np.searchsorted(edges, values, side="right"), but a few comparisons
    accumulated in a small integer type are about 4x faster for the <= 8 edges used
    here, which matters in the particle update.
    """
    values = np.asarray(values)
    out = np.zeros(values.shape, dtype)
    for e in edges:
        out += values >= e
    return out


def _bin_many(values, edges):
    """:func:`_bin` (intp) by a binary search: faster on the thousands of locations of
    eq. 3's imagined observations (NaN falls in bin 0 as there)."""
    values = np.asarray(values)
    out = np.searchsorted(edges, values, side="right")
    if np.isnan(values.sum()):         # a NaN (or inf - inf) somewhere
        out[np.isnan(values)] = 0
    return out


def _clamp_eigen(a, b, c, floor_var):
    """Clamp the eigenvalues of [[a, b], [b, c]] at floor_var (closed form).

    Returns the clamped (a, b, c) and a bool mask of the matrices that changed.
    Uses the spectral projector P2 = (S - l1 I) / (l2 - l1) of the small eigenvalue.
    """
    a, b, c = (np.array(v, dtype=float) for v in (a, b, c))
    half_tr = 0.5 * (a + c)
    rad = np.sqrt((0.5 * (a - c)) ** 2 + b * b)
    l1, l2 = half_tr + rad, half_tr - rad
    both = l1 < floor_var
    one = (~both) & (l2 < floor_var)
    denom = np.where(one, l2 - l1, -1.0)
    gain = np.where(one, (floor_var - l2) / denom, 0.0)
    a_new = np.where(both, floor_var, a + gain * (a - l1))
    b_new = np.where(both, 0.0, b + gain * b)
    c_new = np.where(both, floor_var, c + gain * (c - l1))
    return a_new, b_new, c_new, both | one


def _overflow_to_inf(maha2):
    """A Mahalanobis^2 whose terms overflowed (residuals beyond ~1e150 m give inf,
    inf - inf, -inf) is +inf: such an observation has likelihood 0, never NaN or +inf."""
    bad = ~np.isfinite(maha2)
    if not bad.any():
        return maha2
    if np.ndim(maha2) == 0:
        return np.float64(np.inf)
    maha2[bad] = np.inf
    return maha2


def _maha_from_inverse(q, rd, rl, k):
    """Mahalanobis^2 and log normaliser from precomputed rows q (see _inv_table).

    (k^2 S)^-1 = S^-1 / k^2 and det(k^2 S) = k^4 det S. rd, rl are modified in place.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        rd -= q[0]
        rl -= q[1]
        maha2 = rd * rd
        maha2 *= q[2]
        cross = rd * rl
        cross *= q[3]
        maha2 += cross
        np.multiply(rl, rl, out=cross)
        cross *= q[4]
        maha2 += cross
        maha2 = _overflow_to_inf(maha2)
    k = float(k)
    if k == 1.0:
        return maha2, q[5]
    maha2 /= k * k
    return maha2, q[5] - 2.0 * math.log(k)


def _maha_from_cov(p, rd, rl, k, extra_var):
    """Mahalanobis^2 and log normaliser of k^2 S + extra_var I (closed-form 2x2)."""
    k2 = float(k) ** 2
    a = k2 * p[2] + extra_var
    b = k2 * p[3]
    c = k2 * p[4] + extra_var
    det = a * c - b * b
    with np.errstate(over="ignore", invalid="ignore"):
        rd = rd - p[0]
        rl = rl - p[1]
        maha2 = _overflow_to_inf((c * rd * rd - 2.0 * b * rd * rl + a * rl * rl) / det)
    return maha2, -_LOG_2PI - 0.5 * np.log(det)


def _cov_terms(cov):
    cov = np.asarray(cov, dtype=float)
    return cov[..., 0, 0], 0.5 * (cov[..., 0, 1] + cov[..., 1, 0]), cov[..., 1, 1]


def _as_samples(samples) -> tuple[np.ndarray, ...]:
    """Calibration samples (mapping or object with the four arrays) -> checked arrays."""
    if isinstance(samples, Mapping) or hasattr(samples, "files"):
        arrays = [np.asarray(samples[k], dtype=float) for k in _SAMPLE_KEYS]
    else:
        arrays = [np.asarray(getattr(samples, k), dtype=float) for k in _SAMPLE_KEYS]
    cam, fix, true, est = arrays
    n = true.shape[0] if true.ndim == 2 else -1
    shapes_ok = (cam.shape == (n, 3) and fix.shape == (n, 3)
                 and true.shape == (n, 2) and est.shape == (n, 2))
    if not shapes_ok:
        raise ValueError("samples need camera_xyz (N,3), fixation_xyz (N,3), "
                         f"true_xy (N,2), estimate_xy (N,2); got "
                         f"{[a.shape for a in arrays]}")
    if not all(np.isfinite(a).all() for a in arrays):
        raise ValueError("samples contain non-finite values: filter failed "
                         "detections before fitting")
    return cam, fix, true, est


# ----------------------------------------------------------------------------
# The 405-cell model
# ----------------------------------------------------------------------------
class ObservationModel:
    """405 bivariate Gaussians of the estimate error (paper Sec. 2, Fig. 2).

    Used twice (paper Sec. 2): to weight particles on a real observation
    (``log_likelihood``) and to sample imagined observations for the gaze arbiter
    (``sample`` / ``sample_many`` / ``log_likelihood_many``, eqs. 2-4).

    camera_xyz / fixation_xyz are (3,) for one oculomotor state, or (N, 3) paired
    row-wise with (N, 2) locations. Results are in the robot frame.
    """

    def __init__(self, edges: Mapping[str, Any], counts, means, covs, fills=None,
                 parents=None, floored=None, meta: Mapping[str, Any] | None = None):
        self.edges = {k: np.asarray(edges[k], dtype=float)
                      for k in ("azimuth", "elevation", "lateral", "depth")}
        want = {"azimuth": N_AZIMUTH, "elevation": N_ELEVATION,
                "lateral": N_LATERAL, "depth": N_DEPTH}
        for key, nbins in want.items():
            e = self.edges[key]
            if e.shape != (nbins - 1,) or not np.isfinite(e).all() or np.any(np.diff(e) < 0):
                raise ValueError(f"edges[{key!r}] must be {nbins - 1} sorted finite numbers")
        self.counts = np.asarray(counts, dtype=np.int64).reshape(N_CELLS)
        self.means = np.asarray(means, dtype=float).reshape(N_CELLS, 2)
        self.covs = np.asarray(covs, dtype=float).reshape(N_CELLS, 2, 2)
        a, b, c = _cov_terms(self.covs)
        if not (np.isfinite(self.means).all() and np.isfinite(self.covs).all()
                and np.all(a > 0) and np.all(a * c - b * b > 0)):
            raise ValueError("every cell needs a finite mean and a positive-definite covariance")
        self.fills = np.asarray(fills if fills is not None else ["data"] * N_CELLS, dtype=object)
        self.parents = np.asarray(parents if parents is not None else ["none"] * N_CELLS,
                                  dtype=object)
        self.floored = np.asarray(floored if floored is not None else np.zeros(N_CELLS, bool),
                                  dtype=bool)
        if not (set(self.fills) <= set(_FILLS) and set(self.parents) <= set(_PARENTS)
                and self.fills.shape == self.parents.shape == self.floored.shape == (N_CELLS,)):
            raise ValueError(f"fills must be in {_FILLS} and parents in {_PARENTS}, one per cell")
        self.meta = dict(meta or {})
        #: sub-models by kind key ("container"); the objects' model is self
        self.kind_models: dict[str, ObservationModel] = {}
        # Per-cell parameter rows, gathered with one take(cell, axis=1) per query so
        # every parameter comes out contiguous (faster than strided columns):
        # _cov_table [mean_d, mean_l, cov_dd, cov_dl, cov_ll] and _inv_table
        # [mean_d, mean_l, inv_dd, 2 inv_dl, inv_ll, log_norm] with the inverse and the
        # log normaliser precomputed, so a particle update needs no det/log per particle.
        det = a * c - b * b
        self._cov_table = np.ascontiguousarray(np.stack(
            [self.means[:, 0], self.means[:, 1], a, b, c]))
        self._inv_table = np.ascontiguousarray(np.stack(
            [self.means[:, 0], self.means[:, 1], c / det, -2.0 * b / det, a / det,
             -_LOG_2PI - 0.5 * np.log(det)]))

    # ---------------------------------------------------------------- kinds
    def for_kind(self, kind: int) -> "ObservationModel":
        """The model of entities of ``kind``: its sub-model if it has one, else self."""
        key = KIND_KEYS.get(int(kind))
        return self.kind_models.get(key, self) if key is not None else self

    def with_kind_model(self, kind: int, model: "ObservationModel") -> "ObservationModel":
        """Attach ``model`` as the sub-model of ``kind`` (not of objects); returns self."""
        key = KIND_KEYS.get(int(kind))
        if key is None:
            raise ValueError(f"kind {kind} has no sub-model key (objects use the model itself)")
        if model.kind_models:
            raise ValueError("a kind's sub-model cannot have sub-models of its own")
        if None not in (model.depth_plane, self.depth_plane) and model.depth_plane != self.depth_plane:
            raise ValueError(f"a {model.depth_plane} sub-model cannot serve a {self.depth_plane} model")
        self.kind_models[key] = model
        return self

    # ---------------------------------------------------------------- indexing
    def _locate(self, camera_xyz, fixation_xyz, locations_xy):
        """Cell (...), depth axis (ux, uy), and the locations' gaze-frame (depth, lateral)
        offsets from the fixation point."""
        u, az, el = gaze_axes(camera_xyz, fixation_xyz)
        ux, uy = u[..., 0], u[..., 1]
        ocu = (_bin(az, self.edges["azimuth"]) * N_ELEVATION
               + _bin(el, self.edges["elevation"]))
        loc = np.asarray(locations_xy, dtype=float)
        fix = np.asarray(fixation_xyz, dtype=float)
        if u.ndim == 1:
            # One oculomotor state (the particle update): one (2,2) @ (2,N) product
            # gives contiguous depth and lateral rows, much faster than strided columns.
            ux, uy = float(ux), float(uy)
            g = np.array([[ux, uy], [-uy, ux]]) @ loc.reshape(-1, 2).T
            fd, fl = _to_gaze(float(fix[0]), float(fix[1]), ux, uy)
            depth = g[0].reshape(loc.shape[:-1])
            lateral = g[1].reshape(loc.shape[:-1])
            depth -= fd
            lateral -= fl
        else:
            depth, lateral = _to_gaze(loc[..., 0] - fix[..., 0], loc[..., 1] - fix[..., 1],
                                      ux, uy)
        cell = _bin(lateral, self.edges["lateral"])
        cell *= N_DEPTH
        cell += _bin(depth, self.edges["depth"])
        cell += ocu * N_RELATIVE
        return cell, ux, uy, depth, lateral

    def cell_index(self, camera_xyz, fixation_xyz, locations_xy) -> np.ndarray:
        """(N,) cell of each location for this oculomotor state (see module doc)."""
        return self._locate(camera_xyz, fixation_xyz, locations_xy)[0].astype(np.intp)

    @staticmethod
    def split_index(cell):
        """cell -> (az_bin, el_bin, lat_bin, depth_bin), e.g. for tests and plots."""
        cell = np.asarray(cell)
        ocu, rel = np.divmod(cell, N_RELATIVE)
        az, el = np.divmod(ocu, N_ELEVATION)
        lat, dep = np.divmod(rel, N_DEPTH)
        return az, el, lat, dep

    # ---------------------------------------------------------------- moments
    def error_mean_cov(self, camera_xyz, fixation_xyz, locations_xy, k: float = 1.0):
        """Robot-frame error mean (N,2) and covariance k^2 Sigma (N,2,2) per location.

        The camera adds (k^2 - 1) Sigma of extra noise from this
        (docs/readings-and-departures.md); the visual memory uses k^2 Sigma.
        """
        cell, ux, uy, _, _ = self._locate(camera_xyz, fixation_xyz, locations_xy)
        p = self._cov_table.take(cell, axis=1)
        mx, my = _to_robot(p[0], p[1], ux, uy)
        a, b, c = p[2], p[3], p[4]
        k2 = float(k) ** 2
        sxx = k2 * (ux * ux * a - 2 * ux * uy * b + uy * uy * c)
        sxy = k2 * (ux * uy * (a - c) + (ux * ux - uy * uy) * b)
        syy = k2 * (uy * uy * a + 2 * ux * uy * b + ux * ux * c)
        cov = np.stack([np.stack([sxx, sxy], -1), np.stack([sxy, syy], -1)], -2)
        return np.stack([mx, my], -1), cov

    def error_mean_cov_cells(self, camera_xyz, fixation_xyz, locations_xy, k: float = 1.0, kinds=None):
        """:meth:`error_mean_cov` for R oculomotor states at once, by relative cell.

        ``camera_xyz``, ``fixation_xyz``: (R, 3), one state per row; ``locations_xy``:
        (R, N, 2); ``kinds`` (R,), optional: row r uses ``for_kind(kinds[r])``'s bins and
        Gaussians (the geometry is computed once for every row). Returns ``rel``
        (R, N), the relative cell (0..44) of each location, and ``table`` (R, 5, 45): per
        row and relative cell the robot-frame error mean and k^2 Sigma, ``[mean_x, mean_y,
        cov_xx, cov_xy, cov_yy]``. Element for element ``table[r, :, rel[r, n]]`` is what
        ``for_kind(kinds[r]).error_mean_cov(camera_xyz[r, None], fixation_xyz[r, None],
        locations_xy[r], k)`` gives for location n (the same operations on the same
        numbers, done once per cell instead of once per location): eq. 3's imagined
        observations need the Gaussian of every particle of every (fixation, target)
        pair, and a pair's particles fall in at most 45 cells.
        """
        cam = np.asarray(camera_xyz, dtype=float)
        fix = np.asarray(fixation_xyz, dtype=float)
        u, az, el = gaze_axes(cam, fix)
        ux, uy = u[:, 0:1], u[:, 1:2]                                   # (R, 1)
        loc = np.asarray(locations_xy, dtype=float)
        depth, lateral = _to_gaze(loc[..., 0] - fix[:, 0:1], loc[..., 1] - fix[:, 1:2], ux, uy)
        groups = [(self, None)]
        if kinds is not None:
            kinds = np.asarray(kinds).reshape(-1)
            by_model = {}
            for kind in sorted(set(kinds.tolist())):
                m = self.for_kind(int(kind))
                by_model.setdefault(id(m), (m, []))[1].append(kind)
            if len(by_model) > 1:
                groups = [(m, np.flatnonzero(kinds == ks[0]) if len(ks) == 1
                           else np.flatnonzero(np.logical_or.reduce([kinds == kd for kd in ks])))
                          for m, ks in by_model.values()]
            else:
                groups = list(by_model.values())[:1]
        if len(groups) == 1:
            rel, cells = groups[0][0]._cells(az, el, depth, lateral)
            params = groups[0][0]._cov_table
        else:                   # each kind's bins, and its table beside the others'
            cells = np.empty((len(az), N_RELATIVE), np.intp)
            same, params = _kinds_layout([m for m, _ in groups])
            if same:
                # the kinds share the relative bins (the shipped models do): every row's
                # relative cells in one pass, only the oculomotor cell (one per row) by kind
                rel = groups[0][0]._relative(depth, lateral)
                for g, (m, rows) in enumerate(groups):
                    cells[rows] = m._oculomotor(az[rows], el[rows]) + g * N_CELLS
            else:
                rel = np.empty(lateral.shape, np.intp)
                for g, (m, rows) in enumerate(groups):
                    rel[rows], cells[rows] = m._cells(az[rows], el[rows], depth[rows], lateral[rows])
                    cells[rows] += g * N_CELLS
        p = params.take(cells, axis=1)                                   # (5, R, 45)
        table = np.empty((len(cells), 5, N_RELATIVE))
        table[:, 0], table[:, 1] = _to_robot(p[0], p[1], ux, uy)
        a, b, c = p[2], p[3], p[4]
        k2 = float(k) ** 2
        table[:, 2] = k2 * (ux * ux * a - 2 * ux * uy * b + uy * uy * c)
        table[:, 3] = k2 * (ux * uy * (a - c) + (ux * ux - uy * uy) * b)
        table[:, 4] = k2 * (uy * uy * a + 2 * ux * uy * b + ux * ux * c)
        return rel, table

    def _cells(self, az, el, depth, lateral):
        """Relative cell (R, N) of each location and the row's 45 cells (R, 45), for
        :meth:`error_mean_cov_cells` (the bins of :meth:`_locate`)."""
        return self._relative(depth, lateral), self._oculomotor(az, el)

    def _relative(self, depth, lateral):
        """Relative cell (R, N) of each location (:meth:`_cells`)."""
        rel = _bin_many(lateral, self.edges["lateral"])
        rel *= N_DEPTH
        rel += _bin_many(depth, self.edges["depth"])
        return rel

    def _oculomotor(self, az, el):
        """The 45 cells (R, 45) of each row's oculomotor state (:meth:`_cells`)."""
        ocu = (_bin_many(az, self.edges["azimuth"]) * N_ELEVATION
               + _bin_many(el, self.edges["elevation"]))
        return ocu[:, None] * N_RELATIVE + _RELATIVE_CELLS

    # ---------------------------------------------------------------- likelihood
    def log_likelihood_parts(self, observation_xy, hypotheses_xy, camera_xyz, fixation_xyz,
                             k: float = 1.0, extra_var=0.0):
        """Mahalanobis^2 and log normaliser of N(obs; hyp + mean, k^2 Sigma + extra_var I).

        The cell is looked up at each hypothesis (a particle is a hypothesis of the
        true location, paper eq. 3's weight(g, omega)). observation_xy broadcasts
        against hypotheses_xy (..., 2); extra_var (isotropic, m^2) against (...).
        log_likelihood = log_norm - 0.5 * maha2. The visual memory uses maha2 to
        detect an observation that no particle explains (the entity was moved).
        """
        hyp = np.asarray(hypotheses_xy, dtype=float)
        obs = np.asarray(observation_xy, dtype=float)
        cell, ux, uy, depth, lateral = self._locate(camera_xyz, fixation_xyz, hyp)
        # Residual obs - hyp in the gaze frame, reusing the hypotheses' offsets.
        fix = np.asarray(fixation_xyz, dtype=float)
        obs_d, obs_l = _to_gaze(obs[..., 0] - fix[..., 0], obs[..., 1] - fix[..., 1], ux, uy)
        rd = obs_d - depth
        rl = obs_l - lateral
        if np.isscalar(extra_var) and extra_var == 0.0:
            return _maha_from_inverse(self._inv_table.take(cell, axis=1), rd, rl, k)
        return _maha_from_cov(self._cov_table.take(cell, axis=1), rd, rl, k, extra_var)


    def log_likelihood(self, observation_xy, hypotheses_xy, camera_xyz, fixation_xyz,
                       k: float = 1.0) -> np.ndarray:
        """(N,) log N(observation; hypothesis + mean_cell, k^2 Sigma_cell) (paper Sec. 2)."""
        maha2, log_norm = self.log_likelihood_parts(observation_xy, hypotheses_xy,
                                                    camera_xyz, fixation_xyz, k)
        return log_norm - 0.5 * maha2

    def likelihood(self, observation_xy, hypotheses_xy, camera_xyz, fixation_xyz,
                   k: float = 1.0) -> np.ndarray:
        """(N,) exp(log_likelihood): the particle weight factor."""
        return np.exp(self.log_likelihood(observation_xy, hypotheses_xy, camera_xyz,
                                          fixation_xyz, k))

    def log_likelihood_many(self, observations_xy, hypotheses_xy, camera_xyz, fixation_xyz,
                            k: float = 1.0) -> np.ndarray:
        """(M, N) log-likelihood of every observation under every hypothesis (eq. 3).

        For the gaze arbiter: weight(g, omega) for all imagined observations omega at
        once. The cells depend only on hypotheses and fixation, so they are computed
        once. Also batched over candidate fixations: observations (B,M,2),
        hypotheses (B,N,2), camera/fixation (B,3) -> (B,M,N).
        """
        obs = np.asarray(observations_xy, dtype=float)
        hyp = np.asarray(hypotheses_xy, dtype=float)
        cam = np.asarray(camera_xyz, dtype=float)[..., None, :]
        fix = np.asarray(fixation_xyz, dtype=float)[..., None, :]
        cell, ux, uy, depth, lateral = self._locate(cam, fix, hyp)   # (..., N), (..., 1)
        q = self._inv_table.take(cell, axis=1)[:, ..., None, :]   # (6, ..., 1, N)
        obs_d, obs_l = _to_gaze(obs[..., 0] - fix[..., 0], obs[..., 1] - fix[..., 1], ux, uy)
        rd = obs_d[..., :, None] - depth[..., None, :]          # (..., M, N)
        rl = obs_l[..., :, None] - lateral[..., None, :]
        maha2, log_norm = _maha_from_inverse(q, rd, rl, k)
        return log_norm - 0.5 * maha2

    # ---------------------------------------------------------------- sampling
    def sample_error(self, locations_xy, camera_xyz, fixation_xyz, rng: np.random.Generator,
                     k: float = 1.0, extra_var=0.0) -> np.ndarray:
        """Robot-frame errors (..., 2) ~ N(mean_cell, k^2 Sigma_cell + extra_var I).

        Closed-form Cholesky: L = [[sqrt(a), 0], [b/sqrt(a), sqrt(c - b^2/a)]].
        """
        loc = np.asarray(locations_xy, dtype=float)
        cell, ux, uy, _, _ = self._locate(camera_xyz, fixation_xyz, loc)
        p = self._cov_table.take(cell, axis=1)
        k2 = float(k) ** 2
        a = k2 * p[2] + extra_var
        b = k2 * p[3]
        c = k2 * p[4] + extra_var
        l11 = np.sqrt(a)
        l21 = b / l11
        l22 = np.sqrt(np.maximum(c - l21 * l21, 0.0))
        z = rng.standard_normal(loc.shape)
        ed = p[0] + l11 * z[..., 0]
        el = p[1] + l21 * z[..., 0] + l22 * z[..., 1]
        ex, ey = _to_robot(ed, el, ux, uy)
        return np.stack([ex, ey], -1)

    def sample(self, hypotheses_xy, camera_xyz, fixation_xyz, rng: np.random.Generator,
               k: float = 1.0) -> np.ndarray:
        """(N,2) imagined estimates omega = g + mean_cell + L z (paper Sec. 2, eq. 3)."""
        hyp = np.asarray(hypotheses_xy, dtype=float)
        return hyp + self.sample_error(hyp, camera_xyz, fixation_xyz, rng, k)

    def sample_many(self, hypotheses_xy, camera_xyz, fixation_xyz, rng: np.random.Generator,
                    k: float = 1.0, size: int | None = None) -> np.ndarray:
        """Imagined observations for many hypotheses at once (gaze arbiter, eqs. 2-4).

        hypotheses (M,2); camera/fixation (3,) or (M,3) row-wise, so the particles
        g_j of several candidate fixations mean(G_i) go in one call. With ``size``
        returns (size, M, 2) independent draws per hypothesis, else (M, 2).
        """
        hyp = np.asarray(hypotheses_xy, dtype=float)
        if size is None:
            return self.sample(hyp, camera_xyz, fixation_xyz, rng, k)
        cam = np.asarray(camera_xyz, dtype=float)
        fix = np.asarray(fixation_xyz, dtype=float)
        shape = (int(size),) + hyp.shape
        return self.sample(np.broadcast_to(hyp, shape),
                           np.broadcast_to(cam, (int(size),) + cam.shape) if cam.ndim > 1 else cam,
                           np.broadcast_to(fix, (int(size),) + fix.shape) if fix.ndim > 1 else fix,
                           rng, k)

    # ---------------------------------------------------------------- fitting
    @classmethod
    def fit(cls, samples, edges: Mapping[str, Any] | None = None,
            min_samples: int = DEFAULT_MIN_SAMPLES,
            prior_strength: float = DEFAULT_PRIOR_STRENGTH,
            cov_floor_m: float = DEFAULT_COV_FLOOR_M,
            created_by: str = "", seed: int | None = None) -> "ObservationModel":
        """Fit the 405 Gaussians to calibration samples (paper Sec. 2, Fig. 2 A).

        samples: mapping/object with camera_xyz (N,3), fixation_xyz (N,3), true_xy
        (N,2), estimate_xy (N,2), recorded by moving gaze and an object
        systematically. A sample goes to the cell of its TRUE location (the model is
        p(estimate | true, oculomotor state)). edges: optional "azimuth",
        "elevation" (rad, 2 each), "lateral" (8), "depth" (4) (m); missing lateral /
        depth take the defaults, missing azimuth / elevation take the tertiles of the
        samples' gaze directions so each oculomotor row holds a third of the data.
        Sparse cells: see the module note (shrinkage to neighbours / oculomotor /
        global, eigenvalue floor).
        """
        cam, fix, true, est = _as_samples(samples)
        n_total = true.shape[0]
        if min_samples < 3:
            raise ValueError("min_samples must be >= 3 for a 2-D covariance")
        if n_total < min_samples:
            raise ValueError(f"need at least min_samples={min_samples} samples, got {n_total}")
        edges = dict(edges or {})
        _, az, el = gaze_axes(cam, fix)
        edges.setdefault("azimuth", np.quantile(az, [1 / 3, 2 / 3]))
        edges.setdefault("elevation", np.quantile(el, [1 / 3, 2 / 3]))
        edges.setdefault("lateral", DEFAULT_LATERAL_EDGES)
        edges.setdefault("depth", DEFAULT_DEPTH_EDGES)
        unit = np.tile(np.eye(2), (N_CELLS, 1, 1))
        locator = cls(edges, np.zeros(N_CELLS), np.zeros((N_CELLS, 2)), unit)
        cell, ux, uy, _, _ = locator._locate(cam, fix, true)
        ed, el_ = _to_gaze(est[:, 0] - true[:, 0], est[:, 1] - true[:, 1], ux, uy)

        # Sufficient statistics per cell: n, sum e, sum e e^T -> (6, 405).
        stats = np.stack([np.bincount(cell, weights=w, minlength=N_CELLS)
                          for w in (np.ones_like(ed), ed, el_, ed * ed, ed * el_, el_ * el_)])
        grid = stats.reshape(6, N_OCULOMOTOR, N_LATERAL, N_DEPTH)
        padded = np.pad(grid, ((0, 0), (0, 0), (1, 1), (1, 1)))
        neigh = sum(padded[:, :, 1 + i:1 + i + N_LATERAL, 1 + j:1 + j + N_DEPTH]
                    for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0))
        neigh = neigh.reshape(6, N_CELLS)
        ocu = np.repeat(grid.sum(axis=(2, 3)), N_RELATIVE, axis=1)
        glob = np.repeat(stats.sum(axis=1, keepdims=True), N_CELLS, axis=1)

        def moments(s):
            n = np.maximum(s[0], 1.0)
            m = s[1:3] / n
            scat = s[3:6] - n * np.stack([m[0] * m[0], m[0] * m[1], m[1] * m[1]])
            return s[0], m, scat

        n_c, m_c, scat_c = moments(stats)
        use_neigh = neigh[0] >= min_samples
        use_ocu = ~use_neigh & (ocu[0] >= min_samples)
        par = np.where(use_neigh, neigh, np.where(use_ocu, ocu, glob))
        n_p, m_p, scat_p = moments(par)
        cov_p = scat_p / np.maximum(n_p - 1.0, 1.0)
        n0 = float(prior_strength)
        delta = m_c - m_p
        shrink_m = (n_c * m_c + n0 * m_p) / (n_c + n0)
        outer = np.stack([delta[0] * delta[0], delta[0] * delta[1], delta[1] * delta[1]])
        shrink_cov = (scat_c + n0 * cov_p + (n_c * n0 / (n_c + n0)) * outer) / (n_c + n0)
        is_data = n_c >= min_samples
        data_cov = scat_c / np.maximum(n_c - 1.0, 1.0)
        mean = np.where(is_data, m_c, shrink_m)
        cov3 = np.where(is_data, data_cov, shrink_cov)
        a, b, c, floored = _clamp_eigen(cov3[0], cov3[1], cov3[2], float(cov_floor_m) ** 2)
        covs = np.stack([np.stack([a, b], -1), np.stack([b, c], -1)], -2)
        fills = np.where(is_data, "data", np.where(n_c > 0, "shrunk", "parent"))
        parents = np.where(is_data, "none",
                           np.where(use_neigh, "neighbours",
                                    np.where(use_ocu, "oculomotor", "global")))
        meta = {"created_by": created_by, "seed": seed, "n_samples": int(n_total),
                "min_samples": int(min_samples), "prior_strength": n0,
                "cov_floor_m": float(cov_floor_m)}
        return cls(edges, n_c.astype(np.int64), mean.T, covs, fills, parents, floored, meta)

    # ---------------------------------------------------------------- validation
    def mahalanobis2(self, samples, k: float = 1.0) -> np.ndarray:
        """(N,) squared Mahalanobis distance of each sample's error in its cell."""
        cam, fix, true, est = _as_samples(samples)
        return self.log_likelihood_parts(est, true, cam, fix, k)[0]

    def coverage95(self, samples, k: float = 1.0) -> float:
        """Fraction of (held-out) samples inside their cell's 95% ellipse (~0.95 if calibrated)."""
        return float(np.mean(self.mahalanobis2(samples, k) <= CHI2_2_95))

    def mean_log_likelihood(self, samples, k: float = 1.0) -> float:
        """Mean log p(estimate | true, oculomotor state) over samples (nats)."""
        cam, fix, true, est = _as_samples(samples)
        return float(np.mean(self.log_likelihood(est, true, cam, fix, k)))

    # ---------------------------------------------------------------- depth plane
    @property
    def depth_plane(self) -> str | None:
        """The depth plane of the camera whose estimates this model was fitted on
        (``table`` | ``mid_height``, vocabulary.DEPTH_PLANES), None if it does not say
        (synthetic models). A model serves only estimates cast onto its own plane."""
        return self.meta.get("depth_plane")

    # ---------------------------------------------------------------- persistence
    @staticmethod
    def default_path(depth_plane: str = DEFAULT_DEPTH_PLANE) -> Path:
        """Path of the shipped model of ``depth_plane``:
        gaze_common/data/observation_model_<plane>.json (data/README.md).

        The files are produced by the calibration command on the real simulator; one
        may be absent in a fresh checkout (load() then raises FileNotFoundError).
        """
        _check_plane(depth_plane)
        return Path(str(resources.files("gaze_common").joinpath(
            "data", f"observation_model_{depth_plane}.json")))

    def to_dict(self) -> dict:
        cells = []
        for i in range(N_CELLS):
            cells.append({
                "index": i, "oculomotor": i // N_RELATIVE, "relative": i % N_RELATIVE,
                "count": int(self.counts[i]),
                "mean": [float(v) for v in self.means[i]],
                "cov": [[float(v) for v in row] for row in self.covs[i]],
                "fill": str(self.fills[i]), "parent": str(self.parents[i]),
                "floored": bool(self.floored[i]),
            })
        meta = dict(self.meta)
        plane = meta.pop("depth_plane", None)
        out = {
            "format_version": FORMAT_VERSION,
            **({"depth_plane": plane} if plane is not None else {}),
            "created_by": meta.pop("created_by", ""),
            "seed": meta.pop("seed", None),
            "n_samples": meta.pop("n_samples", int(self.counts.sum())),
            "error_frame": "gaze-aligned [depth, lateral]; error = estimate - true; metres",
            "cell_order": "cell = (az_bin*3 + el_bin)*45 + lat_bin*5 + depth_bin",
            "fit": meta,
            "edges": {k: [float(v) for v in e] for k, e in self.edges.items()},
            "cells": cells,
        }
        if self.kind_models:
            out["kind_models"] = {k: m.to_dict() for k, m in sorted(self.kind_models.items())}
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ObservationModel":
        version = data.get("format_version")
        if version != FORMAT_VERSION:
            raise ValueError(f"unsupported observation model format_version {version!r}")
        cells = sorted(data["cells"], key=lambda c: c["index"])
        if [c["index"] for c in cells] != list(range(N_CELLS)):
            raise ValueError(f"observation model must list cells 0..{N_CELLS - 1}")
        meta = dict(data.get("fit", {}))
        meta.update(created_by=data.get("created_by", ""), seed=data.get("seed"),
                    n_samples=data.get("n_samples"))
        if data.get("depth_plane") is not None:
            meta["depth_plane"] = _check_plane(data["depth_plane"])
        model = cls(data["edges"],
                    [c["count"] for c in cells], [c["mean"] for c in cells],
                    [c["cov"] for c in cells], [c.get("fill", "data") for c in cells],
                    [c.get("parent", "none") for c in cells],
                    [c.get("floored", False) for c in cells], meta)
        subs = data.get("kind_models") or {}
        known = set(KIND_KEYS.values())
        if not set(subs) <= known:
            raise ValueError(f"unknown kind_models {sorted(set(subs) - known)}; known: {sorted(known)}")
        for key, sub in subs.items():
            if sub.get("kind_models"):
                raise ValueError(f"kind_models[{key!r}] cannot have kind_models of its own")
            model.kind_models[key] = cls.from_dict(sub)
            if model.kind_models[key].depth_plane not in (None, model.depth_plane):
                raise ValueError(f"kind_models[{key!r}] records the depth plane "
                                 f"{model.kind_models[key].depth_plane!r}, the model {model.depth_plane!r}")
        return model

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return path

    @classmethod
    def load(cls, path=None, depth_plane: str | None = None) -> "ObservationModel":
        """Load a model file: ``path``, else the shipped model of ``depth_plane`` (default
        the table plane's, see default_path()). With ``depth_plane`` given, the file must
        record that plane (a model of another camera, or one that does not say, is
        refused with a ValueError: it would weight estimates it was not fitted on)."""
        if depth_plane is not None:
            _check_plane(depth_plane)
        path = Path(path) if path is not None else cls.default_path(depth_plane or DEFAULT_DEPTH_PLANE)
        if not path.is_file():
            raise FileNotFoundError(f"no observation model at {path}: run the calibration "
                                    "command to produce it")
        model = cls.from_dict(json.loads(path.read_text()))
        if depth_plane is not None and model.depth_plane != depth_plane:
            recorded = (f"records the depth plane {model.depth_plane!r}" if model.depth_plane
                        else "records no depth plane")
            raise ValueError(f"{path} {recorded}, not {depth_plane!r}")
        return model


def _check_plane(depth_plane):
    if depth_plane not in DEPTH_PLANES:
        raise ValueError(f"depth_plane must be one of {', '.join(DEPTH_PLANES)}, got {depth_plane!r}")
    return depth_plane


_RELATIVE_CELLS = np.arange(N_RELATIVE)
#: per tuple of kind models: whether they share the relative bins, and their parameter
#: tables side by side (built once: a model's edges and table never change after its
#: construction), for error_mean_cov_cells; bounded, a few models serve a process
_LAYOUTS: dict = {}


def _kinds_layout(models) -> tuple:
    """(same relative edges, (5, 405 x len(models)) tables) of :meth:`ObservationModel.error_mean_cov_cells`'s
    kind groups: when every model bins a location's offset from the fixation alike (lateral
    and depth edges equal), one relative-cell pass serves them all."""
    key = tuple(id(m) for m in models)
    got = _LAYOUTS.get(key)
    if got is None or any(a is not b for a, b in zip(got[0], models)):
        if len(_LAYOUTS) > 64:
            _LAYOUTS.clear()
        same = all(np.array_equal(models[0].edges[e], m.edges[e])
                   for m in models[1:] for e in ("lateral", "depth"))
        got = _LAYOUTS[key] = (tuple(models), same,
                               np.concatenate([m._cov_table for m in models], axis=1))
    return got[1], got[2]


def kind_groups(model, kinds) -> list:
    """[(model of a kind, row indices)] covering every row of ``kinds`` (N,), one entry
    per kind present; one entry (model, all rows) when every row uses one model, so the
    common case stays a single vectorised call. Models without ``for_kind`` serve all."""
    kinds = np.asarray(kinds).reshape(-1)
    rows = np.arange(kinds.size)
    if not hasattr(model, "for_kind") or kinds.size == 0:
        return [(model, rows)]
    groups = {}
    for k in np.unique(kinds):
        m = model.for_kind(int(k))
        groups.setdefault(id(m), [m, []])[1].append(rows[kinds == k])
    return [(m, np.sort(np.concatenate(r))) for m, r in groups.values()]


def per_kind(model, kinds, call, n_out: int = 1):
    """Run ``call(model_of_kind, rows)`` for each kind group of ``kinds`` and put each
    of its ``n_out`` outputs (arrays whose first axis is the rows) back in row order."""
    groups = kind_groups(model, kinds)
    if len(groups) == 1:
        m, rows = groups[0]
        return call(m, slice(None) if rows.size == np.asarray(kinds).size else rows)
    outs = None
    n = np.asarray(kinds).size
    for m, rows in groups:
        got = call(m, rows)
        got = (got,) if n_out == 1 else tuple(got)
        if outs is None:
            outs = [np.empty((n,) + np.shape(g)[1:], dtype=np.result_type(g)) for g in got]
        for o, g in zip(outs, got):
            o[rows] = g
    return outs[0] if n_out == 1 else tuple(outs)


# ----------------------------------------------------------------------------
# Baseline: one Gaussian for every configuration
# ----------------------------------------------------------------------------
class GlobalGaussian:
    """A single robot-frame Gaussian of the error, the baseline the 405 cells must beat.

    Same call signatures as ObservationModel (camera / fixation are ignored), so a
    bench can print obsmodel.loglik_gain = model.mean_log_likelihood(held_out) -
    baseline.mean_log_likelihood(held_out).
    """

    def __init__(self, mean, cov):
        self.mean = np.asarray(mean, dtype=float).reshape(2)
        self.cov = np.asarray(cov, dtype=float).reshape(2, 2)

    @classmethod
    def fit(cls, samples, cov_floor_m: float = DEFAULT_COV_FLOOR_M) -> "GlobalGaussian":
        _, _, true, est = _as_samples(samples)
        err = est - true
        mean = err.mean(axis=0)
        d = err - mean
        n = max(err.shape[0] - 1, 1)
        a, b, c, _ = _clamp_eigen((d[:, 0] ** 2).sum() / n, (d[:, 0] * d[:, 1]).sum() / n,
                                  (d[:, 1] ** 2).sum() / n, float(cov_floor_m) ** 2)
        return cls(mean, [[a, b], [b, c]])

    def log_likelihood_parts(self, observation_xy, hypotheses_xy, camera_xyz=None,
                             fixation_xyz=None, k: float = 1.0, extra_var=0.0):
        obs = np.asarray(observation_xy, dtype=float)
        hyp = np.asarray(hypotheses_xy, dtype=float)
        r = obs - hyp
        p = np.array([*self.mean, self.cov[0, 0], self.cov[0, 1], self.cov[1, 1]])
        p = p.reshape((5,) + (1,) * (r.ndim - 1))
        return _maha_from_cov(p, r[..., 0], r[..., 1], k, extra_var)

    def log_likelihood(self, observation_xy, hypotheses_xy, camera_xyz=None,
                       fixation_xyz=None, k: float = 1.0) -> np.ndarray:
        maha2, log_norm = self.log_likelihood_parts(observation_xy, hypotheses_xy, k=k)
        return log_norm - 0.5 * maha2

    def coverage95(self, samples, k: float = 1.0) -> float:
        _, _, true, est = _as_samples(samples)
        return float(np.mean(self.log_likelihood_parts(est, true, k=k)[0] <= CHI2_2_95))

    def mean_log_likelihood(self, samples, k: float = 1.0) -> float:
        _, _, true, est = _as_samples(samples)
        return float(np.mean(self.log_likelihood(est, true, k=k)))


def loglik_gain(model: ObservationModel, baseline: GlobalGaussian, samples) -> float:
    """Mean log-likelihood gain (nats per sample) of the 405 cells over one Gaussian."""
    return model.mean_log_likelihood(samples) - baseline.mean_log_likelihood(samples)
