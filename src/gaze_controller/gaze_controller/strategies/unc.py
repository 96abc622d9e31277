"""Unc of the authors' follow-up (ACM TAP 2013): the look that most reduces the positional
uncertainty in view, task-blind. ROS-free."""
from __future__ import annotations

import numpy as np

from gaze_controller.strategies.api import _TIE, GazeDecision
from gaze_controller.strategies.kernel import _Scene
from gaze_controller.strategies.reward import RewardBasedStrategy


class UncStrategy(RewardBasedStrategy):
    """Unc of the authors' follow-up (ACM TAP 2013): the fixation that most reduces the
    positional uncertainty of the entities it would see, regardless of the task.

    For a fixation p, every entity whose belief mean is in view from p is imagined
    observed (the same imagined observations as eq. 3: |Omega| draws from the observation
    model for particles drawn by weight) and its uncertainty is the differential entropy
    of a Gaussian with the belief's weighted covariance, H = 0.5 log det(2 pi e Sigma).
    The value of p is the expected entropy reduction summed over those entities,
    sum_e [0.5 log det Sigma_e - (1/|Omega|) sum_omega 0.5 log det Sigma_e|omega] (nats);
    p_f maximises it (ties: the most uncertain entity). No arm is consulted: ms_f = ''. The
    map search does not compete with it (nats are not eq. 2's gains): it searches like the
    baselines."""

    name = "unc"
    label = "Unc"
    style = ("tab:brown", "v")
    search_competes = False

    @staticmethod
    def _prior_logdet(sc) -> np.ndarray:
        """log det of each belief's weighted covariance (floored at 1e-16): all at once
        when the beliefs have as many particles each, else one by one (same numbers)."""
        n = len(sc.ids)
        if n and len({len(g) for g in sc.g}) == 1:
            d = np.array(sc.g) - sc.means[:, None, :]
            cov = np.matmul(np.swapaxes(d * np.array(sc.w)[:, :, None], 1, 2), d)
            return np.log(np.maximum(np.linalg.det(cov), 1e-16))
        prior = np.empty(n)
        for i in range(n):
            d = sc.g[i] - sc.means[i]
            cov = (d * sc.w[i][:, None]).T @ d
            prior[i] = np.log(max(float(np.linalg.det(cov)), 1e-16))
        return prior

    def _choose(self, context):
        sc = _Scene(context, self._table_z(context))
        n = len(sc.ids)
        sc.targ = list(range(n))
        pairs = np.argwhere(sc.visibility(context, sc.targ))
        kinds = np.array([int(b.kind) for b in sc.beliefs])
        post = self._imagine(context, pairs, sc.targ, sc.g, sc.w, sc.means, sc.fixations, [0.0], kinds,
                             want="logdet")                                 # (K, M)
        prior = self._prior_logdet(sc)
        reduction = 0.5 * (prior[pairs[:, 1]] - post.mean(axis=1))
        value = np.zeros(n)
        np.add.at(value, pairs[:, 0], reduction)
        p_f = sc.most_uncertain(np.flatnonzero(value >= value.max() - _TIE))
        return GazeDecision(self.name, sc.fixations[p_f], entity_id=sc.ids[p_f], entity_ids=sc.ids,
                            values={"": value})
