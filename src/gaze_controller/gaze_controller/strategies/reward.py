"""The paper's reward-based strategy, eqs. 2-4 (RUG in the follow-up's naming), ROS-free."""
from __future__ import annotations

from typing import Dict, Optional

import numpy as np

from gaze_common import option_value as eq1
from gaze_common.vocabulary import N_OPTIONS
from gaze_controller.strategies.api import _TIE, ArmStatus, GazeDecision, GazeStrategy
from gaze_controller.strategies.kernel import ImaginedObservations, _Scene, _Scratch


class RewardBasedStrategy(GazeStrategy, ImaginedObservations):
    """The paper's reward-based arbiter, eqs. 2-4.

    For every arm ms and fixation point p (every entity in memory)::

        V^p_ms = (1/|Omega|) sum_omega max_o [ sum_g w(g | omega) cost_omega(g, o) ]   (3)
        ms_f   = argmax_ms [ max_p V^p_ms - max_o V^o_ms ]                               (2)
        p_f    = argmax_p V^p_{ms_f}                                                     (4)

    Eq. 3 per option o whose target entity e is visible from p (its belief mean is in
    the FoV when fixating mean(G_p); the fixated entity always is): imagined
    observations omega_j of e are sampled from the observation model, each for a
    particle g_j drawn by weight (= uniformly from the resampled particle set the
    paper assumes) and the imagined fixation p; w(g | omega) is the prior weight
    times the model's likelihood, renormalised; cost_omega(g, o) is Q(s, o) if g is
    within the threshold of the POSTERIOR weighted mean (the hand target after the
    observation), else min_o' Q(s, o'). As in eq. 1 that sum equals
    ``minQ + (Q(s,o) - minQ) * P_within(omega)``. Looking raises value because the
    posterior concentrates, so more mass falls within the threshold of the new mean.
    Options whose target is not visible from p, or is known exactly (target id 0),
    keep their current eq.-1 value. Several visible entities are imagined jointly
    (the j-th imagined observation of each is one joint outcome omega_j).

    Computation: one imagined update per (p, targeted entity) pair, shared by every
    option and arm that targets the entity, vectorised over all pairs at once:
    omegas (K, M, 2) x particles (K, N, 2) -> log-likelihoods (K, M, N) as one
    batched matmul of quadratic features, posterior weights, posterior means
    (K, M, 2), within-threshold masses (K, M) per distinct threshold. With a model
    exposing ``error_mean_cov`` (design API, row-wise batched) the Gaussians of all
    pairs come from one call; otherwise ``sample`` and ``log_likelihood_many`` /
    ``log_likelihood`` are called per pair (slower, same result in distribution).

    Ties: ms_f goes to the arm listed first in ``context.arms`` (the node passes
    right, then left); p_f to the most uncertain of the tied entities (largest
    trace of the belief covariance). Arms with no admissible option are not
    candidates for ms_f; if no arm is, the most uncertain entity is fixated with
    ``arm = ''``.
    """

    name = "reward"
    label = "reward-based"
    style = ("tab:blue", "o")
    search_competes = True

    def __init__(self, *args, batched_moments: Optional[bool] = None, exp_float32: bool = False, **kw):
        super().__init__(*args, **kw)
        self.batched_moments = batched_moments   # None: try the row-wise batch once
        #: CHANGED ARITHMETIC, off by default (no trial parameter sets it): eq. 3's posterior
        #: weights by a float32 exp() (kernel._exp), several times faster than float64's under
        #: the pinned numerics; decisions then differ from the default's in the last digits
        self.exp_float32 = bool(exp_float32)
        self._work = _Scratch()

    # ---- eq. 1 for the current beliefs (gaze_common.option_value, the executives' own) --
    @staticmethod
    def _arm_option_values(arm: ArmStatus, index: Dict[int, int], p_cur) -> tuple:
        q, adm = eq1.admissible(arm.q_row, arm.admissible)
        v = np.full(N_OPTIONS, -np.inf)
        if not adm.any():
            return q, adm, -np.inf, v, {}
        q_min = eq1.min_q(q, adm)
        targets = {}
        for o in np.flatnonzero(adm):
            e = int(arm.option_targets[o])
            if e != 0 and e in index:
                targets[int(o)] = index[e]
                v[o] = eq1.value(q[o], q_min, p_cur(index[e], float(arm.threshold)))
            else:
                v[o] = q[o]
        return q, adm, q_min, v, targets

    def _choose(self, context):
        sc = _Scene(context, self._table_z(context))
        arms = list(context.arms)
        infos = [self._arm_option_values(a, sc.index, lambda i, thr, k=k: self._p_now(context, sc, k, i, thr))
                 for k, a in enumerate(arms)]
        current = [float(a.current_value) if a.current_value is not None
                   else (float(v.max()) if adm.any() else -np.inf)
                   for a, (_, adm, _, v, _) in zip(arms, infos)]
        # targeted entities and the (fixation, target) pairs where the target is seen
        sc.targ = sorted({i for info in infos for i in info[4].values()})
        tpos = {i: t for t, i in enumerate(sc.targ)}
        vis = sc.visibility(context, sc.targ)
        sc.pairs = np.argwhere(vis)                 # (K, 2): fixation p, target slot t
        pair_of = -np.ones(vis.shape, dtype=np.int64)
        pair_of[sc.pairs[:, 0], sc.pairs[:, 1]] = np.arange(len(sc.pairs))

        values, gains = {}, {}
        n_p, m = len(sc.ids), max(1, int(context.n_imagined))
        for k, (a, (q, adm, q_min, v_cur, targets), cur) in enumerate(zip(arms, infos, current)):
            if not adm.any():
                values[a.name] = np.full(n_p, -np.inf)
                gains[a.name] = -np.inf
                continue
            vo = np.empty((n_p, m, N_OPTIONS))
            vo[...] = v_cur
            p_within = self._p_within_pairs(context, sc, k) if len(sc.pairs) else None   # (K, M)
            for o, i in targets.items():
                k_idx = pair_of[:, tpos[i]]
                seen = k_idx >= 0
                if seen.any():
                    vo[seen, :, o] = eq1.value(q[o], q_min, p_within[k_idx[seen], :])
            vp = vo.max(axis=2).mean(axis=1)
            values[a.name] = vp
            gains[a.name] = float(vp.max() - cur)
        return self._select(sc, arms, values, gains, current)

    def _select(self, sc, arms, values, gains, current) -> GazeDecision:
        """Eqs. 2 and 4: ms_f = argmax_ms [max_p V^p_ms - max_o V^o_ms], p_f = argmax_p V^p_{ms_f}."""
        return self._pick(sc, arms, values, gains, current, score=gains)

    def _pick(self, sc, arms, values, gains, current, score) -> GazeDecision:
        """ms_f by ``score`` (ties to the first arm), p_f by its V^p (see :func:`_most_uncertain`)."""
        names = [a.name for a in arms]
        cand = [n for n in names if np.isfinite(score[n])]
        if not cand:
            p = sc.most_uncertain(range(len(sc.ids)))
            return GazeDecision(self.name, sc.fixations[p], entity_id=sc.ids[p], gains=gains,
                                entity_ids=sc.ids, values=values, current_values=dict(zip(names, current)))
        top = max(score[n] for n in cand)
        ms_f = next(n for n in cand if score[n] >= top - _TIE)
        vp = values[ms_f]
        # Ties (typically: nothing to gain, every V^p equal) go to the most uncertain
        # entity, not the lowest id: staring at one tight belief while the others
        # diffuse throws away the looks that later decisions will need.
        p_f = sc.most_uncertain(np.flatnonzero(vp >= vp.max() - _TIE))
        return GazeDecision(self.name, sc.fixations[p_f], entity_id=sc.ids[p_f], arm=ms_f,
                            gains=gains, entity_ids=sc.ids, values=values,
                            current_values=dict(zip(names, current)))

    # ---- the two computations a variant may replace -------------------------------------
    def _p_now(self, context, sc, k, i, thr) -> float:
        """Eq. 1's P_within for entity i as the arm k decides: its belief now."""
        key = ("now", i, thr)
        if key not in sc.cache:
            sc.cache[key] = float(sc.w[i][sc.d2(i) <= thr * thr].sum())
        return sc.cache[key]

    def _p_within_pairs(self, context, sc, k) -> np.ndarray:
        """(K, M) P_within of every pair's target after the imagined observations, at arm
        k's threshold; one imagined update per pair shared by every arm and option."""
        if "pairs" not in sc.cache:
            thresholds = sorted({float(a.threshold) for a in context.arms})
            kinds = np.array([int(sc.beliefs[i].kind) for i in sc.targ])
            sc.cache["thresholds"] = thresholds
            sc.cache["pairs"] = self._imagine(context, sc.pairs, sc.targ, sc.g, sc.w, sc.means,
                                              sc.fixations, thresholds, kinds)   # (K, n_thr, M)
        ti = sc.cache["thresholds"].index(float(context.arms[k].threshold))
        return sc.cache["pairs"][:, ti, :]
