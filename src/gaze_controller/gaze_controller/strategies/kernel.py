"""The imagined-observation kernel of eqs. 2-4, ROS-free: the arrays of one decision's
beliefs (:class:`_Scene`) and eq. 3's imagined updates (:class:`ImaginedObservations`),
vectorised over every (fixation, target) pair at once (see
:class:`~gaze_controller.strategies.reward.RewardBasedStrategy` for the computation).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from gaze_common.observation_model import kind_groups, per_kind
from gaze_controller.strategies.api import GazeContext, _sorted_beliefs, _weights

_LOG0 = -1e30        # log weight of a padding particle (finite, so matmuls stay NaN-free)
N_CELL = 45          # relative cells of an oculomotor state (ObservationModel.error_mean_cov_cells)


class _Scratch:
    """Reusable work arrays for the (K, M, N) passes of the imagined updates.

    A decision makes a few arrays of K x M x N floats (about 3 MB each at 100 pairs x
    20 observations x 200 particles); fresh ones cost a page fault per 4 kB page every
    decision (measured: about a third of ``unc``'s decision time), reused ones none.
    Arrays it hands out are overwritten by the next request of the same name, so none
    may outlive the call that asked for it. One per strategy (decisions are serial)."""

    def __init__(self):
        self._flat = {}

    def get(self, name: str, shape, dtype=float) -> np.ndarray:
        size = math.prod(shape)
        buf = self._flat.get((name, dtype))
        if buf is None or buf.size < size:
            buf = self._flat[(name, dtype)] = np.empty(max(size, 1), dtype)
        return buf[:size].reshape(shape)


def _scratch(work: Optional[_Scratch], name: str, shape, dtype=float) -> np.ndarray:
    return np.empty(shape, dtype) if work is None else work.get(name, shape, dtype)


#: below this, exp() is exactly 0.0 (the smallest subnormal is exp(-744.44); checked in the tests)
_EXP_ZERO = -746.0


def _exp(x, out, mask, float32=False) -> np.ndarray:
    """np.exp(x) into ``out``, element for element the same numbers, faster: exp() is 0.0
    below _EXP_ZERO, where libm's underflow path costs several times a normal exp(), and
    a posterior's far particles (several percent of eq. 3's log-likelihoods) are there.

    ``float32`` (the strategies' ``exp_float32`` option, off by default): CHANGED
    ARITHMETIC, exp() in float32 (numpy's vectorised loop; relative error ~1e-7, zero
    below about -103, overflow above 88.7, where the caller redoes the row in float64)."""
    if float32:
        with np.errstate(over="ignore", under="ignore"):
            return np.exp(x, out=out, dtype=np.float32, casting="unsafe")
    np.less(x, _EXP_ZERO, out=mask)
    np.logical_not(mask, out=mask)             # NaN stays NaN
    out.fill(0.0)
    with np.errstate(over="ignore", under="ignore"):
        return np.exp(x, out=out, where=mask)


def _moment_features(x) -> np.ndarray:
    """(..., N, 5) particle features (x, y, xx, xy, yy) whose weighted sums are the moments."""
    x0, x1 = x[..., :1], x[..., 1:]
    return np.concatenate([x, x0 * x0, x0 * x1, x1 * x1], axis=-1)


def _augmented(x) -> np.ndarray:
    """(..., N, 3) particles with their squared norm, for the within-threshold matmul."""
    return np.concatenate([x, (x * x).sum(-1, keepdims=True)], axis=-1)


def _all_weights(beliefs, g):
    """Every belief's normalised weights (:func:`~gaze_controller.strategies.api._weights`,
    the same numbers): one pass over all of them when they are alike (weights given,
    as many particles each, a positive finite sum each; an (E, N) array, row e belief e's),
    else belief by belief (a list)."""
    n = {len(x) for x in g}
    if len(n) == 1 and all(b.weights is not None for b in beliefs):
        w = np.array([b.weights for b in beliefs], dtype=float)
        if w.shape == (len(beliefs), n.pop()):
            total = w.sum(axis=1)
            if np.isfinite(total).all() and (total > 0.0).all():
                return w / total[:, None]            # (E, N): row e is belief e's
    return [_weights(b) for b in beliefs]


class _Scene:
    """The beliefs of one decision as arrays, shared by the steps of a strategy."""

    def __init__(self, context: GazeContext, table_z: float):
        self.beliefs = _sorted_beliefs(context.beliefs)
        self.ids = tuple(int(b.entity_id) for b in self.beliefs)
        self.index = {e: i for i, e in enumerate(self.ids)}
        self.g = [np.asarray(b.particles, dtype=float).reshape(-1, 2) for b in self.beliefs]
        self.w = _all_weights(self.beliefs, self.g)
        #: (E, N, 2) every belief's particles when they have as many each (and weights), else None
        self.stack = np.array(self.g) if isinstance(self.w, np.ndarray) else None
        if self.stack is not None:
            # one stacked matmul: each (1, N) @ (N, 2) is the same BLAS call as w @ g
            self.means = np.matmul(self.w[:, None, :], self.stack)[:, 0, :]
        else:
            self.means = np.array([w @ g for w, g in zip(self.w, self.g)]).reshape(-1, 2)
        self.fixations = np.column_stack([self.means, np.full(len(self.ids), table_z)])
        self.cache = {}
        self.targ, self.pairs = [], np.zeros((0, 2), dtype=np.int64)

    def d2(self, i) -> np.ndarray:
        """(N,) squared distances of entity i's particles from its mean (kept: eq. 1's
        P_within and the spread both need them)."""
        if self.stack is not None:         # every entity's at once (the same numbers)
            if "d2" not in self.cache:
                self.cache["d2"] = ((self.stack - self.means[:, None, :]) ** 2).sum(2)
            return self.cache["d2"][i]
        key = ("d2", i)
        if key not in self.cache:
            self.cache[key] = ((self.g[i] - self.means[i]) ** 2).sum(1)
        return self.cache[key]

    def spread(self, i) -> float:
        """Trace of entity i's belief covariance (m^2)."""
        return float(self.w[i] @ self.d2(i))

    def most_uncertain(self, candidates) -> int:
        """The entity of largest spread among ``candidates`` (the first of equal ones)."""
        candidates = list(candidates)
        return int(candidates[int(np.argmax([self.spread(i) for i in candidates]))])

    def visibility(self, context: GazeContext, entities) -> np.ndarray:
        """(n_p, len(entities)) bool: entity j's belief mean is in view when fixating p
        (the fixated entity always is)."""
        entities = list(entities)
        vis = np.zeros((len(self.ids), len(entities)), dtype=bool)
        if entities:
            many = getattr(context.in_view, "many", None)
            if context.in_view is None:
                vis[:] = True
            elif many is not None:
                vis[:] = np.asarray(many(self.fixations, self.means[entities]), dtype=bool)
            else:
                for p in range(len(self.ids)):
                    vis[p] = np.asarray(context.in_view(self.fixations[p], self.means[entities]), dtype=bool)
            for t, i in enumerate(entities):
                vis[i, t] = True
        return vis



class ImaginedObservations:
    """Eq. 3's imagined observations and the posterior moments they give, for a strategy
    class that provides ``_rng(context)`` (:class:`~gaze_controller.strategies.api.GazeStrategy`),
    a :class:`_Scratch` as ``_work``, ``batched_moments`` (None, True or False) and
    ``exp_float32`` (bool), as
    :class:`~gaze_controller.strategies.reward.RewardBasedStrategy` does."""

    #: the changed-arithmetic option of :func:`_exp` (off: every number as before)
    exp_float32 = False

    # ---- imagined observations (eq. 3) ----------------------------------------------
    def _imagine(self, context, pairs, targ, g_all, w_all, means, fixations,
                 thresholds, kinds=None, pre_noise=None, post_noise=None, want="mass",
                 memo: Optional[dict] = None) -> np.ndarray:
        """(K, n_thresholds, M) within-threshold posterior mass per pair and omega.

        ``kinds`` (one per target slot): each pair imagines with the model of its
        target's kind (``model.for_kind``: containers have their own calibration).
        ``pre_noise`` / ``post_noise`` (one (N, 2) array or None per target slot): the
        diffusion the belief undergoes before the imagined look and between the look
        and the decision (the timing-aware variant); the posterior mean is that of the
        pre-diffused particles, the within-threshold test is on the post-diffused ones.
        ``want="logdet"``: (K, M) log-determinants of the posterior covariances instead.
        ``memo``: a dict kept between calls on the same pairs, particles and pre-noise
        (the timing-aware variant's arms): later calls reuse the first call's imagined
        observations and posterior weights (common random numbers across the arms), so
        only the within-threshold test on their own post-noise is theirs.
        """
        rng = self._rng(context)
        model = context.model
        k = float(context.k)
        m = max(1, int(context.n_imagined))
        n_max = max(len(g_all[i]) for i in targ)
        n_t = len(targ)
        # targets padded to n_max particles, centred on their mean (small numbers
        # keep the quadratic-feature matmul exact to ~1e-12)
        post = np.zeros((n_t, n_max, 2)) if post_noise is not None else None
        if memo is not None and "posterior" in memo and want == "mass":
            # a later arm: the first call's particles and posterior, this arm's post-noise
            for t, i in enumerate(targ):
                if post is not None and post_noise[t] is not None:
                    post[t, :len(g_all[i])] = post_noise[t]
            xc, tt = memo["xc"], pairs[:, 1]
            w, s, pm = memo["posterior"]
            xw = xc if post is None else xc + post
            return self._within_mass(w, s, pm, _augmented(xw)[tt], thresholds, self._work)
        if pre_noise is None and post is None and all(len(g_all[i]) == n_max for i in targ):
            xc = np.array([g_all[i] for i in targ]) - means[np.asarray(targ)][:, None, :]
            wt = np.array([w_all[i] for i in targ])
        else:
            xc = np.zeros((n_t, n_max, 2))
            wt = np.zeros((n_t, n_max))
            for t, i in enumerate(targ):
                n = len(g_all[i])
                xc[t, :n] = g_all[i] - means[i]
                if pre_noise is not None and pre_noise[t] is not None:
                    xc[t, :n] += pre_noise[t]
                if post is not None and post_noise[t] is not None:
                    post[t, :n] = post_noise[t]
                wt[t, :n] = w_all[i]
                if n < n_max:
                    xc[t, n:] = xc[t, :1]
        logw = np.where(wt > 0, np.log(np.where(wt > 0, wt, 1.0)), _LOG0)
        kk = len(pairs)
        pp, tt = pairs[:, 0], pairs[:, 1]
        x = xc[tt]                                   # (K, N, 2) centred particles
        centre = means[np.asarray(targ)[tt]]         # (K, 2)
        fix = fixations[pp]                          # (K, 3)
        xw = xc if post is None else xc + post       # the particles of the within test
        if context.camera_for_fixation is None:
            cam = np.empty((kk, 3))                  # (a broadcast view costs more to make)
            cam[:] = np.asarray(context.camera_xyz, dtype=float)
        else:
            cam = np.array([context.camera_for_fixation(f) for f in fix], dtype=float)

        # particles g_j by weight, one inverse-CDF search per target entity: the pairs
        # ordered by target, each target's draws of all its pairs in one search
        u = rng.random((kk, m))
        cdf = np.cumsum(wt, axis=1)                  # (n_t, N), row by row
        scaled = u * cdf[tt, -1][:, None]
        by_target = np.argsort(tt, kind="stable")
        ends = np.cumsum(np.bincount(tt, minlength=n_t)).tolist()
        j_sorted = np.empty((kk, m), dtype=np.int64)
        start = 0
        for t, end in enumerate(ends):
            if end > start:
                j_sorted[start:end] = cdf[t].searchsorted(scaled[by_target[start:end]], side="right")
            start = end
        j = np.empty((kk, m), dtype=np.int64)
        j[by_target] = j_sorted
        np.minimum(j, n_max - 1, out=j)

        pair_kind = (np.zeros(kk, np.int64) if kinds is None
                     else np.asarray(kinds, dtype=np.int64)[tt])
        if hasattr(model, "error_mean_cov"):
            work = self._work
            lw = logw[tt]                                  # (K, N) prior log weights
            kidx = np.arange(kk)[:, None]                  # pair of each (K, M) draw
            loc = x + centre[:, None, :]
            coef = work.get("coef", (kk, 6, n_max))
            if self._by_cell(model):
                # the Gaussians and their inverses once per (pair, cell), then each particle's
                rel, table = model.error_mean_cov_cells(cam, fix, loc, k, kinds=pair_kind)
                cells = rel + (N_CELL * np.arange(kk))[:, None]          # (K, N) into (K x 45)
                mux, muy, a, b, c = table.transpose(1, 0, 2).reshape(5, -1)
                det = a * c - b * b
                pa, pb, pc = c / det, -b / det, a / det
                per_cell = np.stack([mux, muy, -0.5 * pa, -pb, -0.5 * pc, pa, pb, pc, 0.5 * np.log(det)])
                got = per_cell.take(cells, axis=1, mode="clip")            # (9, K, N)
                hx, hy = x[..., 0] + got[0], x[..., 1] + got[1]           # predicted observations
                pa, pb, pc, half_logdet = got[5], got[6], got[7], got[8]
                coef[:, 0:3] = got[2:5].transpose(1, 0, 2)
                cj_flat = cells[kidx, j]                                   # (K, M) cells of g_j
                aj, bj, cj = a[cj_flat], b[cj_flat], c[cj_flat]
            else:
                mu, cov = per_kind(model, pair_kind,
                                   lambda mk, i: self._moments(mk, cam[i], fix[i], loc[i], k), 2)
                h = x + mu                                     # predicted observations
                a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
                det = a * c - b * b
                pa, pb, pc = c / det, -b / det, a / det
                hx, hy = h[..., 0], h[..., 1]
                half_logdet = 0.5 * np.log(det)
                coef[:, 0], coef[:, 1], coef[:, 2] = -0.5 * pa, -pb, -0.5 * pc
                aj, bj, cj = a[kidx, j], b[kidx, j], c[kidx, j]
            phx, phy = pa * hx + pb * hy, pb * hx + pc * hy
            # log N(omega; h, S) = feat(omega) . coef: quadratic features of omega
            coef[:, 3], coef[:, 4] = phx, phy
            coef[:, 5] = -0.5 * (hx * phx + hy * phy) - half_logdet + lw
            hjx, hjy = hx[kidx, j], hy[kidx, j]
            z = rng.standard_normal((kk, m, 2))
            l11 = np.sqrt(aj)
            l21 = bj / l11
            l22 = np.sqrt(np.maximum(cj - l21 * l21, 0.0))
            ox = hjx + l11 * z[..., 0]
            oy = hjy + l21 * z[..., 0] + l22 * z[..., 1]
            feat = work.get("feat", (kk, m, 6))                 # (K, M, 6)
            feat[..., 0], feat[..., 1], feat[..., 2], feat[..., 3], feat[..., 4] = ox * ox, ox * oy, oy * oy, ox, oy
            feat[..., 5] = 1.0
            # Shift each row by the log-likelihood of the particle omega came from
            # (without its weight, with the largest weight instead) rather than by the
            # row max: that particle is within a few Mahalanobis units of the best, so
            # exp() cannot overflow, and the shift costs (K, M, 6) instead of two
            # passes over (K, M, N). Rows that still underflow are redone exactly.
            coef_j = coef[kidx[:, :, None], np.arange(6)[None, :, None], j[:, None, :]]     # (K, 6, M)
            ref = np.einsum("kmf,kfm->km", feat, coef_j) \
                - lw[kidx, j] + lw.max(axis=1)[:, None]
            ll = np.matmul(feat, coef, out=work.get("ll", (kk, m, n_max)))    # (K, M, N)
            ll -= ref[..., None]
            if want == "logdet":
                return self._posterior_logdet(ll, x, shifted=True, work=work, feats=_moment_features(xc)[tt],
                                              exp32=self.exp_float32)
            shifted = True
        else:
            ll = np.empty((kk, m, n_max))
            for r in range(kk):
                mk = kind_groups(model, pair_kind[r:r + 1])[0][0]
                g_abs = x[r] + centre[r]
                omega = np.asarray(mk.sample(g_abs[j[r]], cam[r], fix[r], rng, k),
                                   dtype=float)
                if hasattr(mk, "log_likelihood_many"):
                    ll[r] = mk.log_likelihood_many(omega, g_abs, cam[r], fix[r], k)
                else:
                    ll[r] = np.stack([mk.log_likelihood(o, g_abs, cam[r], fix[r], k)
                                      for o in omega])
            ll += logw[tt][:, None, :]
            shifted = False
            if want == "logdet":
                return self._posterior_logdet(ll, x, work=self._work, exp32=self.exp_float32)
        if memo is None:
            return self._posterior_mass(ll, x, thresholds, shifted=shifted, work=self._work, exp32=self.exp_float32,
                                        xa=_augmented(xw)[tt])
        # weights of their own: the next arm's call reads them after this one's test
        w, s, pm = self._posterior_mean(ll, x, shifted=shifted, work=self._work, key="w shared",
                                        exp32=self.exp_float32)
        memo["posterior"], memo["xc"] = (w, s, pm), xc
        return self._within_mass(w, s, pm, _augmented(xw)[tt], thresholds, self._work)

    def _by_cell(self, model) -> bool:
        """Whether the model gives its moments per relative cell (``error_mean_cov_cells``:
        the numbers of ``error_mean_cov``, in fewer operations)."""
        if self.batched_moments is False or not hasattr(model, "error_mean_cov_cells"):
            return False
        self.batched_moments = True
        return True

    def _moments(self, model, cam, fix, loc, k):
        """Error mean (K, N, 2) and covariance (K, N, 2, 2) for every pair's particles."""
        kk, n = loc.shape[:2]
        if self.batched_moments is not False:
            try:
                # one oculomotor state per pair, broadcast over its particles: the
                # model's gaze angles are computed K times, not K x N
                mu, cov = model.error_mean_cov(cam[:, None, :], fix[:, None, :], loc, k)
                mu, cov = np.asarray(mu, dtype=float), np.asarray(cov, dtype=float)
                if mu.shape != (kk, n, 2) or cov.shape != (kk, n, 2, 2):
                    # a model that does not broadcast: K x N rows of its own
                    mu, cov = model.error_mean_cov(
                        np.repeat(cam, n, axis=0), np.repeat(fix, n, axis=0),
                        loc.reshape(kk * n, 2), k)
                    mu = np.asarray(mu, dtype=float).reshape(kk, n, 2)
                    cov = np.asarray(cov, dtype=float).reshape(kk, n, 2, 2)
                self.batched_moments = True
                return mu, cov
            except (ValueError, TypeError, IndexError):
                if self.batched_moments:
                    raise
                self.batched_moments = False
        mus, covs = zip(*(model.error_mean_cov(cam[r], fix[r], loc[r], k)
                          for r in range(kk)))
        return np.asarray(mus, dtype=float), np.asarray(covs, dtype=float)

    @staticmethod
    def _posterior_weights(ll, shifted=False, work=None, key="w", exp32=False):
        """Unnormalised posterior weights (K, M, N) from log-likelihoods and their sums (K, M).

        ``shifted``: rows already shifted so that their max is moderate (see
        ``_imagine``); otherwise the row max is subtracted first. ``work``: a
        :class:`_Scratch` for the weights (else a new array), under ``key``. ``exp32``: the
        ``exp_float32`` option (:func:`_exp`; changed arithmetic, off by default).
        """
        if not shifted:
            ll -= ll.max(axis=2, keepdims=True)
        w = _exp(ll, _scratch(work, key, ll.shape), _scratch(work, "exp mask", ll.shape, bool), exp32)
        s = w.sum(axis=2)
        bad = ~(np.isfinite(s) & (s > 0))
        if bad.any():        # extreme models only: redo those rows with the row max
            rows = ll[bad]
            w[bad] = np.exp(rows - rows.max(axis=1, keepdims=True))
            s[bad] = w[bad].sum(axis=1)
        return w, s

    @classmethod
    def _posterior_logdet(cls, ll, x, shifted=False, work=None, feats=None, exp32=False) -> np.ndarray:
        """(K, M) log det of each posterior's weighted covariance (floored at (0.1 mm)^4).

        ``feats``: :func:`_moment_features` of ``x`` if the caller has them."""
        w, s = cls._posterior_weights(ll, shifted, work, exp32=exp32)
        # first and second moments in one matmul over (x, y, xx, xy, yy): no (K, M, N)
        # pass for normalising w and none for a 4-D einsum
        if feats is None:
            feats = _moment_features(x)                                      # (K, N, 5)
        mom = (w @ feats) / s[..., None]                                     # (K, M, 5)
        mx, my = mom[..., 0], mom[..., 1]
        cxx, cxy, cyy = mom[..., 2] - mx * mx, mom[..., 3] - mx * my, mom[..., 4] - my * my
        det = cxx * cyy - cxy * cxy
        return np.log(np.maximum(det, 1e-16))

    @classmethod
    def _posterior_mass(cls, ll, x, thresholds, shifted=False, work=None, xa=None, exp32=False) -> np.ndarray:
        """Posterior weights from log-likelihoods (K, M, N) -> P_within (K, n_thr, M).

        ``xa``: :func:`_augmented` of the particles the within-threshold test is made on
        (K, N, 3; the diffused ones for the timing-aware variant); by default ``x``'s.
        """
        w, s, pm = cls._posterior_mean(ll, x, shifted, work, exp32=exp32)
        if xa is None:
            xa = _augmented(x)                                       # (K, N, 3)
        return cls._within_mass(w, s, pm, xa, thresholds, work)

    @classmethod
    def _posterior_mean(cls, ll, x, shifted=False, work=None, key="w", exp32=False):
        """Posterior weights (K, M, N), their sums (K, M) and the posterior means (K, M, 2)."""
        w, s = cls._posterior_weights(ll, shifted, work, key, exp32)
        return w, s, (w @ x) / s[..., None]

    @staticmethod
    def _within_mass(w, s, pm, xa, thresholds, work=None) -> np.ndarray:
        """P_within (K, n_thr, M): the posterior mass within each threshold of the posterior
        mean, tested on the particles whose :func:`_augmented` form is ``xa`` (K, N, 3)."""
        # ||pm - g||^2 <= t^2  <=>  2 pm.g - |g|^2 >= |pm|^2 - t^2: one matmul
        aug = np.concatenate([2.0 * pm, -np.ones(pm.shape[:2] + (1,))], axis=2)
        lhs = np.matmul(aug, np.swapaxes(xa, 1, 2), out=_scratch(work, "lhs", w.shape))  # (K, M, N)
        pm2 = (pm * pm).sum(2)[..., None]
        within = _scratch(work, "within", w.shape, bool)
        out = np.empty((w.shape[0], len(thresholds), w.shape[1]))
        for i, thr in enumerate(thresholds):
            out[:, i, :] = np.einsum("kmn,kmn->km", w, np.greater_equal(lhs, pm2 - thr * thr, out=within)) / s
        return out
