"""Visual memory VM = {(e_i, bel(e_i))} (paper Sec. 2.2 and "Visual Analysis").

Every entity (object or container) is added the first time it is seen; its belief
over its table-plane location (robot frame, metres) is a particle filter G_i of
``n_particles`` weighted particles. All entities share one (E, P, 2) particle array
and one (E, P) log-weight array, so an observation of many entities is one
vectorised update (no Python loop per entity or particle).

Decisions where the paper is silent (docs/readings-and-departures.md):

* Update: during a fixation every detection passed in (fixated or peripheral) is used
  (paper: "every entity inside the field of view is updated"). A known entity's
  weights are multiplied by the observation model's likelihood
  N(estimate; g + mean_cell(g), k^2 Sigma_cell(g)), in log space with max
  subtraction, so weights never underflow to zero.
* First detection: particles = estimate - error, error ~ N(mean, k^2 Sigma) of the
  cell at the estimate (the inverse of the observation model), uniform weights.
* Re-initialisation: if the observation is outside the gate of every particle
  (min Mahalanobis^2 > -2 ln(reinit_gate_p), default p = 1e-6, i.e. no particle
  closer than ~5.3 sigma), the entity is taken to have moved and its belief is
  re-initialised from this observation, as for a first detection (reported in
  ``ObserveReport.reinitialised``). Reweighting would otherwise put all the weight
  on the least-wrong particle: a confident belief in the wrong place.
* Resampling: systematic, when ESS < resample_ess_fraction * P, followed by Liu-West
  kernel regularisation x' = a x + (1 - a) mean + h L eps (a = sqrt(1 - h^2), L the
  Cholesky of the weighted covariance, h Silverman's bandwidth (1/P)^(1/6) for 2-D by
  default). It keeps the cloud's mean and covariance but restores distinct
  particles; without it, a still object fixated many times (no diffusion within
  1.5 s) collapses onto a few duplicates and the filter becomes overconfident.
* Border-cut detections (entity cut by the image border): the centroid of the
  visible part is displaced toward the image centre, by up to about one object radius
  (``bench/partial_views_bench.py``: objects 28 mm mean error cut vs 4.5 mm full). They
  are used with an extra isotropic variance border_cut_sigma_m^2 (default (2 cm)^2)
  added to k^2 Sigma: a new entity is still added (so the gaze arbiter can fixate it),
  a known one gets a weak update. Skipping them instead (border_cut_sigma_m=None) starves
  a small field of view, where a container is never seen whole (25 x 20 deg: nothing
  placed in 300 s). They do not refresh last_seen (they do not stop diffusion).
* Detections occluded by a held object (``occluded``): a hand bringing its object over
  a container hides part of it and moves the visible part's centroid by about a
  centimetre (same bench: 9.9 mm left after the model's mean, 1.6 full), a bias that
  repeats at every look from the same place, so even weak updates would make the belief
  converge on it. The camera completes partial views from the known outline (2.2 mm
  left), so by default (``occluded_views="full"``) such a view counts as a full view,
  like a view behind a table entity: skipping them let a held object parked between
  the eye and its container starve that arm for minutes (the container's belief
  drifted on the border-cut views alone). ``"weak"`` treats them as border-cut views,
  ``"skip"`` does not reweight a known entity on them (``ObserveReport.skipped``; a new
  one is added with the border-cut variance).
  Views behind a nearer entity on the table (``behind_entity``, completed by the
  camera: 1.5 mm left for objects, 3.8 for containers) count as full views.
* Diffusion (prediction step; the paper: "an entity not seen for more than 1.5 s gets
  zero-mean Gaussian noise of 1.0 cm"): the trial's diffusion law
  (gaze_common.diffusion.DiffusionLaw, trial conditions diffusion_law, diffusion_after_s,
  diffusion_interval_s, diffusion_sigma_m). An entity not seen for more than
  diffusion_after_s (1.5 s) gets zero-mean Gaussian noise of diffusion_sigma_m (1 cm)
  std added to every particle; under the law ``periodic`` (the default) again once per
  elapsed interval of diffusion_interval_s (default 1.5 s): at 1.5+ s, 3.0+ s, ... after
  last_seen; under ``single`` once only, at 1.5+ s. Each event's noise is drawn from a
  generator keyed by the memory's seed, the entity and the event's time, so the beliefs
  at time t are the same whenever and however often ``diffuse`` is called (the periodic
  publication's timer and the decision points can interleave in any order).
  ``observe(t, ...)`` runs ``diffuse(t)`` first (predict, then correct).
* Kinds: each detection is weighted / initialised with the model of its entity's kind
  (``model.for_kind``: the containers' own calibration when the model has one).
* Validation: a detection with a non-finite estimate or one farther than
  max_range_m (10 m) from the robot (the table is within 1 m; squaring 1e200 would
  overflow the likelihoods), an unknown kind, id 0 or a non-integer / out-of-range
  id, a kind that contradicts the known kind of that id, or a second detection of
  the same id in one call is rejected with a reason and touches no belief
  (``ObserveReport.rejected``: list of (entity_id, reason)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from gaze_common.diffusion import DiffusionLaw
from gaze_common.observation_model import per_kind
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT

from .resampling import effective_sample_size, systematic_resample

MAX_ENTITY_ID = 2 ** 32 - 1
#: how a known entity's view occluded by a held object counts (module doc)
OCCLUDED_VIEWS = ("full", "weak", "skip")


@dataclass(frozen=True)
class Detections:
    """Detections of one camera frame as arrays (the fast path for the node).

    entity_ids (D,), kinds (D,), estimates_xy (D, 2) table-plane estimates in the
    robot frame, cut_by_border (D,) bool, occluded (D,) bool or None (none occluded).
    """
    entity_ids: np.ndarray
    kinds: np.ndarray
    estimates_xy: np.ndarray
    cut_by_border: np.ndarray
    occluded: np.ndarray | None = None

    @classmethod
    def empty(cls) -> "Detections":
        return cls(np.zeros(0), np.zeros(0), np.zeros((0, 2)), np.zeros(0, bool))


@dataclass(frozen=True)
class EntitySummary:
    """Belief moments of one entity: weighted mean (2,), covariance (2, 2), ESS."""
    id: int
    kind: int
    mean: np.ndarray
    cov: np.ndarray
    ess: float
    n_particles: int
    last_seen: float


@dataclass(frozen=True)
class Entity:
    """One entity e_i with its belief: particles (P, 2), normalised weights (P,)."""
    id: int
    kind: int
    particles: np.ndarray
    weights: np.ndarray
    last_seen: float


@dataclass
class ObserveReport:
    """What one ``observe`` call did, per entity id."""
    t: float
    added: list = field(default_factory=list)
    updated: list = field(default_factory=list)
    reinitialised: list = field(default_factory=list)
    resampled: list = field(default_factory=list)
    skipped: list = field(default_factory=list)      # (entity_id, reason)
    rejected: list = field(default_factory=list)     # (entity_id, reason)


def _parse_detections(detections):
    """-> ids (D,) float, kinds (D,) float, estimates (D,2), cut (D,) bool, occluded (D,)
    bool, malformed (D,). Tuples are (id, kind, xy, cut_by_border[, occluded])."""
    if isinstance(detections, Detections) or isinstance(detections, Mapping):
        get = (detections.__getitem__ if isinstance(detections, Mapping)
               else lambda k: getattr(detections, k))
        ids = np.asarray(get("entity_ids"), dtype=float).reshape(-1)
        d = ids.shape[0]
        kinds = np.asarray(get("kinds"), dtype=float).reshape(d)
        est = np.asarray(get("estimates_xy"), dtype=float).reshape(d, 2)
        cut = np.asarray(get("cut_by_border"), dtype=bool).reshape(d)
        occ = (detections.get("occluded") if isinstance(detections, Mapping)
               else detections.occluded)
        occ = np.zeros(d, bool) if occ is None else np.asarray(occ, dtype=bool).reshape(d)
        return ids, kinds, est, cut, occ, np.zeros(d, bool)
    d = len(detections)
    ids = np.full(d, np.nan)
    kinds = np.full(d, np.nan)
    est = np.full((d, 2), np.nan)
    cut = np.zeros(d, bool)
    occ = np.zeros(d, bool)
    malformed = np.zeros(d, bool)
    for i, det in enumerate(detections):
        try:
            eid, kind, xy, c, *o = det
            if len(o) > 1:
                raise ValueError("too many fields")
            ids[i] = float(eid)
            kinds[i] = float(kind)
            est[i] = np.asarray(xy, dtype=float).reshape(2)
            cut[i] = bool(c)
            occ[i] = bool(o[0]) if o else False
        except (TypeError, ValueError):
            malformed[i] = True
    return ids, kinds, est, cut, occ, malformed


def _rows_of(value, rows):
    """``value[rows]`` for a per-detection array, ``value`` itself for a scalar."""
    return value[rows] if isinstance(value, np.ndarray) and value.ndim else value


def _id_repr(value: float):
    return int(value) if np.isfinite(value) and value == int(value) else float(value)


class VisualMemory:
    """Visual memory of objects and containers, one particle filter per entity.

    Parameters: model (gaze_common ObservationModel, or anything with its
    ``log_likelihood_parts`` and ``sample_error``), n_particles P, resample when
    ESS < resample_ess_fraction * P, diffusion_after_s / diffusion_sigma_m /
    diffusion_interval_s / diffusion_law (paper: 1.5 s, 1 cm; the law periodic or single,
    gaze_common.diffusion), noise_factor k (covariance k^2 Sigma),
    seed of the memory's own generator, border_cut_sigma_m, occluded_views, reinit_gate_p,
    regularisation_bandwidth h (None: Silverman's (1/P)^(1/6); 0: off). See the
    module docstring for why each rule.
    """

    def __init__(self, model, n_particles: int = 500, resample_ess_fraction: float = 0.5,
                 diffusion_after_s: float = 1.5, diffusion_sigma_m: float = 0.01,
                 noise_factor: float = 1.0, seed: int | None = None,
                 diffusion_interval_s: float | None = None,
                 border_cut_sigma_m: float | None = 0.02, occluded_views: str = "full",
                 reinit_gate_p: float = 1e-6,
                 regularisation_bandwidth: float | None = None, max_range_m: float = 10.0,
                 diffusion_law: str = "periodic"):
        if n_particles < 2:
            raise ValueError("n_particles must be >= 2")
        if not 0.0 <= resample_ess_fraction <= 1.0:
            raise ValueError("resample_ess_fraction must be in [0, 1]")
        if diffusion_after_s < 0 or diffusion_sigma_m < 0 or noise_factor <= 0:
            raise ValueError("diffusion_after_s, diffusion_sigma_m >= 0 and noise_factor > 0")
        if not 0.0 < reinit_gate_p < 1.0:
            raise ValueError("reinit_gate_p must be in (0, 1)")
        self.model = model
        self.n_particles = int(n_particles)
        self.resample_ess_fraction = float(resample_ess_fraction)
        interval = diffusion_interval_s if diffusion_interval_s is not None else diffusion_after_s
        if interval <= 0:
            raise ValueError("diffusion_interval_s must be > 0")
        #: the trial's diffusion law (gaze_common.diffusion): what diffuse applies
        self.diffusion = DiffusionLaw(float(diffusion_after_s), float(interval), float(diffusion_sigma_m),
                                      diffusion_law)
        self.diffusion_after_s = self.diffusion.after_s
        self.diffusion_interval_s = self.diffusion.interval_s
        self.diffusion_sigma_m = self.diffusion.sigma_m
        self.noise_factor = float(noise_factor)
        self.border_cut_sigma_m = None if border_cut_sigma_m is None else float(border_cut_sigma_m)
        if occluded_views not in OCCLUDED_VIEWS:
            raise ValueError(f"occluded_views must be one of {OCCLUDED_VIEWS}, got {occluded_views!r}")
        self.occluded_views = occluded_views
        self.reinit_gate_maha2 = -2.0 * math.log(reinit_gate_p)   # chi2_2 survival exp(-x/2)
        if not max_range_m > 0:
            raise ValueError("max_range_m must be > 0")
        self.max_range_m = float(max_range_m)
        h = (1.0 / n_particles) ** (1.0 / 6.0) if regularisation_bandwidth is None \
            else float(regularisation_bandwidth)
        if not 0.0 <= h < 1.0:
            raise ValueError("regularisation_bandwidth must be in [0, 1)")
        self.regularisation_bandwidth = h
        self.rng = np.random.default_rng(seed)
        entropy = np.random.SeedSequence(seed).entropy      # seed None: fresh entropy, kept
        self._noise_key = [int(e) for e in np.atleast_1d(entropy)]
        self.last_report: ObserveReport | None = None
        self.clear()

    # ------------------------------------------------------------------ state
    def clear(self) -> None:
        """Forget every entity (new trial)."""
        p = self.n_particles
        self._ids = np.zeros(0, np.int64)
        self._kinds = np.zeros(0, np.int64)
        self._particles = np.zeros((0, p, 2))
        self._logw = np.zeros((0, p))
        self._last_seen = np.zeros(0)
        self._diffused = np.zeros(0, np.int64)      # noise intervals applied since last_seen
        self._row: dict[int, int] = {}

    def __len__(self) -> int:
        return int(self._ids.shape[0])

    def __contains__(self, entity_id) -> bool:
        return int(entity_id) in self._row

    def ids(self) -> list[int]:
        """Entity ids in order of first detection."""
        return self._ids.tolist()

    def _index(self, entity_id) -> int:
        try:
            return self._row[int(entity_id)]
        except KeyError:
            raise KeyError(f"entity {entity_id} is not in visual memory") from None

    def particles(self, entity_id) -> np.ndarray:
        """(P, 2) copy of the entity's particles."""
        return self._particles[self._index(entity_id)].copy()

    def weights(self, entity_id) -> np.ndarray:
        """(P,) normalised weights of the entity's particles."""
        return np.exp(self._logw[self._index(entity_id)])

    def entity(self, entity_id) -> Entity:
        r = self._index(entity_id)
        return Entity(int(self._ids[r]), int(self._kinds[r]), self._particles[r].copy(),
                      np.exp(self._logw[r]), float(self._last_seen[r]))

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of all beliefs as arrays, for vectorised eqs. 1-4 in the arbiter.

        ids (E,), kinds (E,), particles (E, P, 2), weights (E, P), last_seen (E,).
        """
        return {"ids": self._ids.copy(), "kinds": self._kinds.copy(),
                "particles": self._particles.copy(), "weights": np.exp(self._logw),
                "last_seen": self._last_seen.copy()}

    def summaries(self) -> list[EntitySummary]:
        """Weighted mean, covariance and ESS of every belief (vectorised over entities)."""
        if len(self) == 0:
            return []
        w = np.exp(self._logw)
        mean, cov = self._moments(self._particles, w)
        ess = np.minimum(effective_sample_size(w), self.n_particles)   # round-off
        return [EntitySummary(int(i), int(k), mean[r], cov[r], float(ess[r]),
                              self.n_particles, float(s))
                for r, (i, k, s) in enumerate(zip(self._ids, self._kinds, self._last_seen))]

    def summary(self, entity_id) -> EntitySummary:
        r = self._index(entity_id)
        w = np.exp(self._logw[r:r + 1])
        mean, cov = self._moments(self._particles[r:r + 1], w)
        return EntitySummary(int(self._ids[r]), int(self._kinds[r]), mean[0], cov[0],
                             min(float(effective_sample_size(w[0])), self.n_particles),
                             self.n_particles,
                             float(self._last_seen[r]))

    @staticmethod
    def _moments(x, w):
        """Weighted mean (R, 2) and covariance (R, 2, 2) of particles (R, P, 2)."""
        mean = np.matmul(w[:, None, :], x)[:, 0, :]
        d = x - mean[:, None, :]
        cov = np.matmul(np.swapaxes(d * w[..., None], 1, 2), d)
        return mean, cov

    def replace_all(self, t: float, entity_ids, kinds, xy, spread_m: float) -> None:
        """Forget every belief and hold exactly these entities, each a tight cloud of
        isotropic spread ``spread_m`` around its position ``xy`` (E, 2), seen at ``t``.

        For the oracle bound (gaze_common.vocabulary.ORACLE): the task's upper bound,
        with ground-truth beliefs; never part of a gaze strategy."""
        ids = np.asarray(entity_ids, dtype=np.int64).reshape(-1)
        xy = np.asarray(xy, dtype=float).reshape(len(ids), 2)
        self.clear()
        p = self.n_particles
        self._ids = ids.copy()
        self._kinds = np.asarray(kinds, dtype=np.int64).reshape(len(ids)).copy()
        self._particles = xy[:, None, :] + float(spread_m) * self.rng.standard_normal((len(ids), p, 2))
        self._logw = np.full((len(ids), p), -math.log(p))
        self._last_seen = np.full(len(ids), float(t))
        self._diffused = np.zeros(len(ids), np.int64)
        self._row = {int(i): j for j, i in enumerate(ids)}

    def remove(self, entity_id) -> bool:
        """Drop an entity (an arm reported a placement). False if it was unknown."""
        r = self._row.get(int(entity_id))
        if r is None:
            return False
        keep = np.arange(len(self)) != r
        self._ids, self._kinds = self._ids[keep], self._kinds[keep]
        self._particles, self._logw = self._particles[keep], self._logw[keep]
        self._last_seen, self._diffused = self._last_seen[keep], self._diffused[keep]
        self._row = {int(i): j for j, i in enumerate(self._ids)}
        return True

    # ------------------------------------------------------------------ diffusion
    def diffuse(self, t: float) -> list[int]:
        """Prediction step: noise for entities unseen for more than diffusion_after_s.

        The events are the law's (gaze_common.diffusion.DiffusionLaw.events): periodic,
        event j (j = 1, 2, ...) falls at last_seen + diffusion_after_s +
        (j - 1) * diffusion_interval_s; single, event 1 only. Every event due by t and not
        yet applied adds zero-mean Gaussian noise of std diffusion_sigma_m to each
        particle, drawn from its own keyed generator (:meth:`_event_noise`), so the result
        is independent of the call pattern. Returns the diffused ids.
        """
        if len(self) == 0 or self.diffusion.sigma_m == 0.0:
            return []
        due = self.diffusion.events(self._last_seen, float(t))
        rows = np.flatnonzero(due > self._diffused)
        for r in rows.tolist():
            for j in range(int(self._diffused[r]) + 1, int(due[r]) + 1):
                self._particles[r] += self._event_noise(r, j)
            self._diffused[r] = due[r]
        return self._ids[rows].tolist()

    def _event_noise(self, row: int, j: int) -> np.ndarray:
        """(P, 2) noise of diffusion event j of the entity in ``row``, from a generator keyed
        by (memory seed, entity id, event time in microseconds)."""
        t_event = self.diffusion.event_time(self._last_seen[row], j)
        key = [*self._noise_key, int(self._ids[row]), int(round(t_event * 1e6))]
        return self.diffusion.sigma_m * np.random.default_rng(key).standard_normal((self.n_particles, 2))

    # ------------------------------------------------------------------ observation
    def observe(self, t: float, camera_xyz, fixation_xyz, detections) -> ObserveReport:
        """Fold one camera frame's detections into the memory (paper Sec. 2.2).

        detections: a Detections, a mapping with the same keys, or a sequence of
        (entity_id, kind, estimate_xy, cut_by_border[, occluded]). camera_xyz / fixation_xyz
        (3,) are the oculomotor state of this frame. Runs diffuse(t) first.
        Returns (and keeps as last_report) an ObserveReport.
        """
        t = float(t)
        cam = np.asarray(camera_xyz, dtype=float).reshape(3)
        fix = np.asarray(fixation_xyz, dtype=float).reshape(3)
        if not (math.isfinite(t) and np.isfinite(cam).all() and np.isfinite(fix).all()):
            raise ValueError("t, camera_xyz and fixation_xyz must be finite")
        report = ObserveReport(t)
        self.last_report = report
        ids_f, kinds_f, est, cut, occ, malformed = _parse_detections(detections)
        self.diffuse(t)
        if ids_f.size == 0:
            return report

        valid, rows = self._validate(ids_f, kinds_f, est, malformed, report)
        ids = np.where(valid, ids_f, 0).astype(np.int64)
        kinds = np.where(valid, kinds_f, 0).astype(np.int64)
        partial = cut | (occ if self.occluded_views != "full" else False)
        extra_var = np.zeros(ids.shape)
        if self.border_cut_sigma_m is not None:
            extra_var[partial] = self.border_cut_sigma_m ** 2
        known = valid & (rows >= 0)
        skip = np.zeros_like(known)
        if self.border_cut_sigma_m is None:
            skip |= cut
        if self.occluded_views == "skip" or (self.occluded_views == "weak" and self.border_cut_sigma_m is None):
            skip |= occ & ~cut
        for i in np.flatnonzero(known & skip):
            report.skipped.append((int(ids[i]), "cut by the image border" if cut[i] else "occluded"))
        known &= ~skip
        new = valid & (rows < 0)

        reinit_det = np.zeros(0, np.intp)
        if known.any():
            reinit_det = self._update_known(np.flatnonzero(known), rows, ids, est, partial,
                                            extra_var, cam, fix, t, report)
        if new.any() or reinit_det.size:
            self._initialise(np.flatnonzero(new), reinit_det, rows, ids, kinds, est,
                             extra_var, cam, fix, t, report)
        return report

    def _validate(self, ids_f, kinds_f, est, malformed, report):
        """Vectorised checks; reasons are built only for the rejected detections."""
        finite_id = np.isfinite(ids_f)
        bad_id = ~finite_id | (ids_f != np.round(np.where(finite_id, ids_f, 0))) \
            | (ids_f < 0) | (ids_f > MAX_ENTITY_ID)
        id_zero = ids_f == 0
        bad_kind = (kinds_f != KIND_OBJECT) & (kinds_f != KIND_CONTAINER)
        bad_est = ~np.isfinite(est).all(axis=1)
        with np.errstate(invalid="ignore"):
            far = ~bad_est & (np.abs(np.where(np.isfinite(est), est, 0.0)).max(axis=1, initial=0.0)
                              > self.max_range_m)
        invalid = malformed | bad_id | id_zero | bad_kind | bad_est | far
        safe_ids = np.where(invalid, 0, ids_f).astype(np.int64)
        rows = np.array([self._row.get(i, -1) for i in safe_ids.tolist()], dtype=np.intp)
        rows[invalid] = -1
        known = rows >= 0
        contradicts = np.zeros_like(invalid)
        if known.any():
            contradicts[known] = self._kinds[rows[known]] != kinds_f[known]
        invalid |= contradicts
        duplicate = np.zeros_like(invalid)
        ok = np.flatnonzero(~invalid)
        if ok.size > 1:
            order = ok[np.argsort(safe_ids[ok], kind="stable")]
            same = safe_ids[order[1:]] == safe_ids[order[:-1]]
            duplicate[order[1:][same]] = True       # keep the first of equal ids
        invalid |= duplicate
        for i in np.flatnonzero(invalid):
            if malformed[i]:
                reason = "malformed detection: expected (entity_id, kind, (x, y), cut_by_border[, occluded])"
            elif id_zero[i]:
                reason = "id 0 means none"
            elif bad_id[i]:
                reason = f"id must be an integer in 1..{MAX_ENTITY_ID}"
            elif bad_kind[i]:
                reason = f"unknown kind {_id_repr(kinds_f[i])!r}: expected 0 (object) or 1 (container)"
            elif bad_est[i]:
                reason = "non-finite estimate"
            elif far[i]:
                reason = (f"estimate ({est[i, 0]:.3g}, {est[i, 1]:.3g}) is more than "
                          f"{self.max_range_m:g} m from the robot")
            elif contradicts[i]:
                reason = (f"kind {int(kinds_f[i])} contradicts known kind "
                          f"{int(self._kinds[rows[i]])} of this id")
            else:
                reason = "duplicate id in one observation"
            report.rejected.append((_id_repr(ids_f[i]), reason))
        rows[invalid] = -1
        return ~invalid, rows

    def _update_known(self, det, rows, ids, est, partial, extra_var, cam, fix, t, report):
        """Reweight (in log space), gate, resample. Returns detections to re-initialise."""
        r = rows[det]
        ev = extra_var[det]
        ev = ev[:, None] if ev.any() else 0.0
        obs = est[det][:, None, :]
        maha2, log_norm = per_kind(
            self.model, self._kinds[r],
            lambda m, i: m.log_likelihood_parts(obs[i], self._particles[r[i]], cam, fix,
                                                self.noise_factor, _rows_of(ev, i)), 2)
        moved = maha2.min(axis=1) > self.reinit_gate_maha2
        logw = maha2
        logw *= -0.5
        logw += log_norm
        logw += self._logw[r]
        logw -= logw.max(axis=1, keepdims=True)     # max subtraction: no underflow
        w = np.exp(logw)
        total = w.sum(axis=1, keepdims=True)
        w /= total
        logw -= np.log(total)
        stay = ~moved
        r_stay = r[stay]
        self._logw[r_stay] = logw[stay]
        seen = r[stay & ~partial[det]]
        self._last_seen[seen] = t
        self._diffused[seen] = 0
        report.updated.extend(ids[det[stay]].tolist())

        ess = 1.0 / np.sum(w * w, axis=1)
        res = stay & (ess < self.resample_ess_fraction * self.n_particles)
        if res.any():
            self._resample(r[res], w[res])
            report.resampled.extend(ids[det[res]].tolist())
        return det[moved]

    def _resample(self, r, w):
        """Systematic resampling of rows r, then Liu-West regularisation (module doc)."""
        x = self._particles[r]
        p = self.n_particles
        idx = systematic_resample(w, self.rng)
        idx += (np.arange(r.size) * p)[:, None]
        xr = x.reshape(-1, 2).take(idx.ravel(), axis=0).reshape(x.shape)
        h = self.regularisation_bandwidth
        if h > 0.0:
            mean, cov = self._moments(x, w)
            a = math.sqrt(1.0 - h * h)
            l11 = np.sqrt(np.maximum(cov[:, 0, 0], 1e-18))
            l21 = cov[:, 1, 0] / l11
            l22 = np.sqrt(np.maximum(cov[:, 1, 1] - l21 * l21, 1e-18))
            z = self.rng.standard_normal(xr.shape)
            xr = a * xr + (1.0 - a) * mean[:, None, :]
            xr[..., 0] += h * l11[:, None] * z[..., 0]
            xr[..., 1] += h * (l21[:, None] * z[..., 0] + l22[:, None] * z[..., 1])
        self._particles[r] = xr
        self._logw[r] = -math.log(self.n_particles)

    def _initialise(self, new_det, reinit_det, rows, ids, kinds, est, extra_var, cam, fix,
                    t, report):
        """Particles = estimate - error, error ~ N(mean, k^2 Sigma [+ cut var]) at estimate."""
        det = np.concatenate([new_det, reinit_det])
        p = self.n_particles
        loc = np.broadcast_to(est[det][:, None, :], (det.size, p, 2))
        ev = extra_var[det]
        ev = ev[:, None] if ev.any() else 0.0
        err = per_kind(self.model, kinds[det],
                       lambda m, i: m.sample_error(loc[i], cam, fix, self.rng, self.noise_factor,
                                                   _rows_of(ev, i)))
        particles = loc - err
        logw = np.full((det.size, p), -math.log(p))
        n_new = new_det.size
        if reinit_det.size:
            r = rows[reinit_det]
            self._particles[r] = particles[n_new:]
            self._logw[r] = logw[n_new:]
            self._last_seen[r] = t
            self._diffused[r] = 0
            report.reinitialised.extend(ids[reinit_det].tolist())
        if n_new:
            start = len(self)
            self._ids = np.concatenate([self._ids, ids[new_det]])
            self._kinds = np.concatenate([self._kinds, kinds[new_det]])
            self._particles = np.concatenate([self._particles, particles[:n_new]])
            self._logw = np.concatenate([self._logw, logw[:n_new]])
            self._last_seen = np.concatenate([self._last_seen, np.full(n_new, t)])
            self._diffused = np.concatenate([self._diffused, np.zeros(n_new, np.int64)])
            for j, i in enumerate(ids[new_det].tolist()):
                self._row[i] = start + j
            report.added.extend(ids[new_det].tolist())
