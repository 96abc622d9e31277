"""Data association: which entity a detection of the colour segmenter is.

A real camera gives no ids, and the visual memory trusts the ids it is given (an object
seen again under a new id would leave a ghost belief). The rule:

    Containers are where the world's geometry puts them: a container region (colour.py,
    step 5) is the container it lies on, under that container's fixed id (1, 2: the
    order of SIDES); containers are never associated and never new.

    An object detection z joins the object e that makes it most likely, among those
    within the gate, if that is likelier than z being an object not seen before;
    otherwise it starts a new entity, unless it is a view cut by the image border of
    under START_CUT_PIXELS (a third of an object: its completion may err by
    centimetres; it only joins) or a sliver of one (under MIN_CUT_PIXELS: it neither
    joins nor starts). The border is where new objects are first seen, so a larger
    cut view starts one. Entity e predicts z as
    N(mu_e + b, S_e), S_e = Sigma_e + R: mu_e its track's mean, Sigma_e its track's
    spread (at most MAX_TRACK_SIGMA per axis), b and R the observation model's error
    mean and covariance at the view (k^2 Sigma_cell; without a model R = sigma_r^2 I,
    b = 0) plus MIN_SIGMA^2 I, and BORDER_CUT_SIGMA^2 I more for a cut view,
    PARTIAL_SIGMA^2 I for one hidden in part. Its cost is the negative log-likelihood,
    d^2 / 2 + log det S_e / 2 (+ const), with the Mahalanobis distance
    d^2 = (z - mu_e - b)^T S_e^-1 (z - mu_e - b). The gate: d^2 <= GATE_CHI2 = 9.21,
    the 99 % quantile of chi^2 with 2 degrees of freedom. "Not seen before" costs what
    joining costs at the gate's edge: GATE_CHI2 / 2 + log det S / 2 of the detection's
    likeliest track.

One frame's detections are assigned jointly (the assignment of least total cost,
scipy's linear_sum_assignment, with a "not seen before" column per detection): two
detections never join one entity, as two objects never share a place, and no detection
is forced onto a far track so that more pairs join (in colour_bench that swapped the
identities of two objects, a cut view taking the track of a whole one). The entities the
hands hold are no candidates: those the robot grasped (``grasped``: the ids it asked
for, from the outcomes), not the world's ids; a placed one's track is retired
(``released``), a dropped one's spreads by DROPPED_SPREAD_M. A new entity takes the next
id above every id the associator has seen (objects start above the containers').

The tracks also guide the segmenter (colour.py, step 3): a component of touching
objects is split by the silhouettes of the tracked objects it holds, where their last
joined views put their centres (perception.core: the view's centroid cast onto the
object's mid-height, corrected for where a silhouette's centroid lies; the tracks of
the hands and tracks spread over 2 cm seed nothing), the nearer hiding the farther, when
two tracks or more lie in it and explain 95 % of its pixels; otherwise by k-means. So a
split's parts are the tracked objects' views and join their own tracks: k-means cut a
whole object and a border-cut one behind it into two halves, the half that started an
entity took the whole one's identity two looks later (colour_bench seed 4000, the last
identity switch of seeds 4000-4005 and 4100-4105; docs/results/perception.md).

The track of an entity is the associator's own: the last estimate joined (a cut view
joins a track but never moves it), with R as its spread, growing by the memory's
diffusion rate (DIFFUSION_VAR_PER_S) up to MAX_TRACK_SIGMA. The memory's beliefs (when
they come) say which entities exist: a track the memory no longer holds is forgotten
(unless joined after the beliefs' stamp), an entity it has no track of takes the
belief's mean and spread. Not the belief's spread for its own tracks: the belief spreads
as the memory forgets (1 cm per 1.5 s), but an object on the table does not move while
unseen; at that spread a new object 7-9 cm from an unseen one's belief joined it
(colour_bench: 9.5 identity switches per 300 s trial; capped at 1 cm, as objects stand
4 cm apart at least: one switch in 12 trials of seeds 4000-4005 and 4100-4105, after a
bad split of two touching objects, which the tracks' split above removed;
docs/results/perception.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GATE_CHI2 = 9.210340371976182         # chi^2_2 quantile 0.99 = -2 ln(0.01)
MIN_CUT_PIXELS = 150                  # px: a cut view smaller than this is a sliver, its completion a guess
START_CUT_PIXELS = 600                # px: a cut view smaller than this (a third of a whole object) starts nothing
SIGMA_R = 0.01                        # m: a detection's own spread without a model
DIFFUSION_VAR_PER_S = 0.01 ** 2 / 1.5  # m^2/s: the memory's diffusion, 1 cm per 1.5 s
BORDER_CUT_SIGMA = 0.01               # m: a view cut by the image border (its completion errs by up to centimetres)
MIN_SIGMA = 0.005                     # m: two views of an object differ by millimetres at least
PARTIAL_SIGMA = 0.01                  # m: a view hidden in part, completed from the outline
MAX_TRACK_SIGMA = 0.01                # m: an unseen track's spread at most (objects are 4 cm apart at least)
DROPPED_SPREAD_M = 0.05               # m: where a dropped object may lie about where its track was


@dataclass
class Track:
    entity_id: int
    kind: int
    mean: np.ndarray          # (2,)
    cov: np.ndarray           # (2, 2)
    t: float | None = None    # when that was its belief (s); None: a belief, it does not grow here


def belief_moments(particles_xy, weights):
    """Weighted mean (2,) and covariance (2, 2) of a particle belief."""
    p = np.asarray(particles_xy, float).reshape(-1, 2)
    w = np.asarray(weights, float).ravel()
    w = w / w.sum() if w.sum() > 0 else np.full(len(p), 1.0 / len(p))
    mu = w @ p
    d = p - mu
    return mu, (d * w[:, None]).T @ d


class Associator:
    """The entities known to perception and the association of each frame's detections."""

    def __init__(self, gate_chi2: float = GATE_CHI2, sigma_r: float = SIGMA_R,
                 diffusion_var_per_s: float = DIFFUSION_VAR_PER_S, n_containers: int = 0, start_from_cut: bool = True):
        self.gate_chi2, self.sigma_r = float(gate_chi2), float(sigma_r)
        self.diffusion_var_per_s = float(diffusion_var_per_s)
        self.start_from_cut = bool(start_from_cut)
        self.n_containers = int(n_containers)
        self.reset()

    def reset(self, n_containers: int | None = None) -> None:
        """A new trial: no tracks, nothing held; ids 1..n_containers are the containers'."""
        if n_containers is not None:
            self.n_containers = int(n_containers)
        self.tracks: dict[int, Track] = {}
        self.held: set[int] = set()           # the entities the hands hold (the ids the robot grasped)
        self.next_id = self.n_containers + 1

    def container_id(self, index: int) -> int:
        """The fixed id of the world's container ``index`` (its geometry's order: SIDES)."""
        return int(index) + 1

    def grasped(self, entity_id: int) -> None:
        """A hand holds ``entity_id`` (the belief the robot asked to grasp): no candidate."""
        if entity_id:
            self.held.add(int(entity_id))

    def released(self, entity_id: int, placed: bool) -> None:
        """The hand let ``entity_id`` go: placed in a container it has left the table (its
        track is retired), dropped it lies somewhere on the table (a candidate again, its
        track spread as the hand may have carried it anywhere)."""
        self.held.discard(int(entity_id))
        track = self.tracks.pop(int(entity_id), None)
        if track is not None and not placed:
            self.tracks[track.entity_id] = Track(track.entity_id, track.kind, track.mean,
                                                 track.cov + DROPPED_SPREAD_M ** 2 * np.eye(2), track.t)

    def set_beliefs(self, tracks, stamp: float | None = None) -> None:
        """The memory's beliefs (Tracks) of time ``stamp``: the entities that exist. An
        entity the memory no longer holds (placed, removed) is forgotten, unless its track
        was joined after ``stamp`` (the beliefs predate that frame); one the associator
        has no track of takes the belief's mean and spread; one it has keeps its own track
        (the last estimate joined: an object on the table does not move while unseen, the
        belief spreads as the memory forgets it)."""
        own = self.tracks
        self.tracks = {t.entity_id: own.get(t.entity_id, t) for t in tracks}
        for e, track in own.items():
            if e not in self.tracks and stamp is not None and track.t is not None and track.t > stamp:
                self.tracks[e] = track
        if self.tracks:
            self.next_id = max(self.next_id, max(self.tracks) + 1)

    def measurement(self, det_xy, kind, model, camera_xyz, fixation_xyz, k):
        """(b, R) of a detection: the observation model's error mean and covariance there."""
        if model is None or camera_xyz is None or fixation_xyz is None:
            return np.zeros(2), self.sigma_r ** 2 * np.eye(2)
        m = model.for_kind(kind) if hasattr(model, "for_kind") else model
        mean, cov = m.error_mean_cov(np.asarray(camera_xyz, float), np.asarray(fixation_xyz, float),
                                     np.asarray(det_xy, float).reshape(1, 2), k)
        return np.asarray(mean).reshape(2), np.asarray(cov).reshape(2, 2)

    def detection_moments(self, det, model, camera_xyz, fixation_xyz, k):
        """(b, R) of a detection, R at least ``MIN_SIGMA`` per axis, widened for a view cut
        by the border or hidden in part."""
        b, r = self.measurement(det.estimate_xy, det.kind, model, camera_xyz, fixation_xyz, k)
        r = r + MIN_SIGMA ** 2 * np.eye(2)
        if getattr(det, "cut_by_border", False):
            r = r + BORDER_CUT_SIGMA ** 2 * np.eye(2)
        elif getattr(det, "occluded", False) or getattr(det, "behind_entity", False):
            r = r + PARTIAL_SIGMA ** 2 * np.eye(2)
        return b, r

    def track_cov(self, track, t):
        """A track's covariance at time ``t``: its own, grown by the diffusion since its time,
        at most ``MAX_TRACK_SIGMA`` (an object on the table does not wander: the belief's
        spread models the memory forgetting it, not it moving)."""
        cov = track.cov
        if track.t is not None and t is not None:
            cov = cov + max(0.0, t - track.t) * self.diffusion_var_per_s * np.eye(2)
        top = float(np.linalg.eigvalsh(cov)[-1])
        return cov * (MAX_TRACK_SIGMA ** 2 / top) if top > MAX_TRACK_SIGMA ** 2 else cov

    def costs(self, detections, held=(), model=None, camera_xyz=None, fixation_xyz=None, k=1.0, t=None):
        """(D, T) negative log-likelihoods (inf outside the gate or the kind) and the track ids."""
        held, now = {int(e) for e in held} | self.held, t
        ids = [i for i in sorted(self.tracks) if i not in held]
        cost = np.full((len(detections), len(ids)), np.inf)
        self.half_logdet = np.full((len(detections), len(ids)), np.inf)
        for a, det in enumerate(detections):
            b, r = self.detection_moments(det, model, camera_xyz, fixation_xyz, k)
            for j, e in enumerate(ids):
                track = self.tracks[e]
                if track.kind != det.kind:
                    continue
                s = self.track_cov(track, now) + r
                innov = np.asarray(det.estimate_xy, float) - track.mean - b
                try:
                    d2 = float(innov @ np.linalg.solve(s, innov))
                except np.linalg.LinAlgError:
                    continue
                if d2 <= self.gate_chi2:
                    self.half_logdet[a, j] = 0.5 * float(np.log(np.linalg.det(s)))
                    cost[a, j] = 0.5 * d2 + self.half_logdet[a, j]
        return cost, ids

    def associate(self, detections, held=(), model=None, camera_xyz=None, fixation_xyz=None, k=1.0,
                  t=None) -> list:
        """The entity id of each detection (the rule above) in a frame of time ``t``, -1 for
        one left out (a cut view no track explains); the tracks take the estimates."""
        cost, ids = self.costs(detections, held, model, camera_xyz, fixation_xyz, k, t)
        out = [0] * len(detections)
        if len(detections) and len(ids):
            # scipy only here: importing it costs every simulator start a second, and the
            # labels segmenter gaze_sim runs never associates
            from scipy.optimize import linear_sum_assignment
            big = 1e9
            # a column per detection: it is no entity seen before, at the cost of the gate's
            # edge (the rule: joining a track is worth what its likelihood is above that)
            n_det = len(detections)
            edge = 0.5 * self.gate_chi2 + np.min(np.where(np.isfinite(self.half_logdet), self.half_logdet, 0.0),
                                                 axis=1)
            new = np.full((n_det, n_det), big)
            new[np.arange(n_det), np.arange(n_det)] = edge
            full = np.hstack([np.where(np.isfinite(cost), cost, big), new])
            rows, cols = linear_sum_assignment(full)
            for a, j in zip(rows, cols):
                if j < len(ids) and np.isfinite(cost[a, j]):
                    out[a] = ids[j]
        for a, det in enumerate(detections):
            cut = getattr(det, "cut_by_border", False)
            if cut and getattr(det, "pixel_count", MIN_CUT_PIXELS) < MIN_CUT_PIXELS:
                out[a] = -1                    # a sliver at the border: neither joins nor starts
                continue
            if out[a] == 0 and cut and (not self.start_from_cut
                                        or getattr(det, "pixel_count", START_CUT_PIXELS) < START_CUT_PIXELS):
                out[a] = -1                    # a cut view starts no entity: left out
                continue
            if out[a] == 0:
                out[a] = self.next_id
                self.next_id += 1
            elif cut:
                continue                       # a cut view joins a track but does not move it
            b, r = self.detection_moments(det, model, camera_xyz, fixation_xyz, k)
            self.tracks[out[a]] = Track(out[a], det.kind, np.asarray(det.estimate_xy, float) - b, r, t)
        return out
