"""The timing-aware variant ``reward_timed``: eqs. 1-3 on the beliefs predicted to each arm's
decision time (docs/design.md, "The timing-aware variant"). ROS-free."""
from __future__ import annotations

from typing import Optional

import numpy as np

from gaze_common.diffusion import DiffusionLaw
from gaze_common.params import Param
from gaze_controller.strategies.reward import RewardBasedStrategy

#: the visual memory's prediction step (gaze_common.diffusion.DiffusionLaw: the trial's law,
#: which visual_memory.memory applies); the timing-aware variant predicts beliefs with it
Diffusion = DiffusionLaw


class TimedRewardStrategy(RewardBasedStrategy):
    """The paper's model (eqs. 1-3) evaluated on the beliefs as they will be when each arm
    decides, not as they are now (``reward_timed``; docs/design.md, "The timing-aware
    variant").

    For arm ms, whose next decision comes at T_ms (ArmStatus.decision_time: the end of
    its running option; an arm that runs nothing decides at the next decision point,
    taken as the moment the fixation is reached), every belief is predicted to T_ms by
    applying the memory's diffusion due by then (the trial's diffusion law,
    gaze_common.diffusion.DiffusionLaw, the very one the memory applies, from each
    entity's last full view: n events add n sigma_m^2 of variance). A look at p is
    reached at t_look = now + ``gaze_time_s``: the target's
    belief is diffused to t_look, the imagined observation reweights it (eq. 3), and it
    is diffused on from t_look (its new last view) to T_ms. A look reached after T_ms
    cannot inform that decision: its V^p is the no-look prediction. max_o V^o_ms of
    eq. 2 is the no-look prediction at T_ms. The diffusion noise is sampled once per
    decision (one draw per particle and entity, the same for every fixation), so the
    fixations are compared on common random numbers; the arms share the imagined
    observations too (one eq.-3 update per pair, tested on each arm's post-look
    particles). Without ``context.now`` it is the paper's model."""

    name = "reward_timed"
    label = "timing-aware reward (RUG-t)"
    style = ("tab:purple", "D")
    params = (
        Param("gaze_time_s", 0.7, "sim s from a decision to the fixation reached (the neck's trajectory "
              "time; from the next trial)", 0.0, 10.0),
    )

    @classmethod
    def from_params(cls, values, trial, **common):
        """The look lands ``gaze_time_s`` after the decision plus the decision's own charged
        delay (a charged decision waits too); the diffusion law is the trial's (its
        conditions, which the memory applies too: ``trial.diffusion``)."""
        return cls(gaze_time_s=values["gaze_time_s"] + trial.decision_delay_s,
                   diffusion=trial.diffusion, **common)

    def __init__(self, *args, gaze_time_s: float = 0.7, diffusion: Optional[DiffusionLaw] = None, **kw):
        super().__init__(*args, **kw)
        if not gaze_time_s >= 0.0:
            raise ValueError("gaze_time_s must be >= 0")
        self.gaze_time_s = float(gaze_time_s)
        self.diffusion = diffusion or DiffusionLaw()

    def _timing(self, context, sc):
        """Per decision: decision times, diffusion counts and the noise draws."""
        if "timing" in sc.cache:
            return sc.cache["timing"]
        if context.now is None:
            sc.cache["timing"] = None
            return None
        now = float(context.now)
        t_look = now + self.gaze_time_s
        d = self.diffusion
        last = np.array([now if b.last_seen is None else float(b.last_seen) for b in sc.beliefs])
        applied = d.events(last, now)
        rng = self._rng(context)
        t = dict(now=now, t_look=t_look, applied=applied, last=last,
                 decide=[t_look if a.decision_time is None else max(float(a.decision_time), now)
                         for a in context.arms],
                 z_pre=None, z_post=None)
        # the noise draws of every entity, then of every entity again per arm: one call
        # (the generator's normals are a stream, so the pieces are those of one call each)
        sizes = [g.size for g in sc.g]
        n_arms = len(context.arms)
        draws = rng.standard_normal(sum(sizes) * (1 + n_arms))
        if sc.stack is not None:
            # as many particles each: the pieces are the rows of one reshape (the same numbers)
            t["z_stack"] = draws.reshape((1 + n_arms,) + sc.stack.shape)
            t["z_pre"] = list(t["z_stack"][0])
            t["z_post"] = [list(t["z_stack"][1 + a]) for a in range(n_arms)]
        else:
            z = iter(np.split(draws, np.cumsum(sizes * (1 + n_arms))[:-1]))
            t["z_pre"] = [next(z).reshape(g.shape) for g in sc.g]
            t["z_post"] = [[next(z).reshape(g.shape) for g in sc.g] for _ in context.arms]
        t["k_pre"] = d.events(last, t_look) - applied                      # to the look
        t["k_cur"] = [d.events(last, T) - applied for T in t["decide"]]   # no look, to T
        t["k_post"] = [int(d.events(t_look, T)) for T in t["decide"]]     # after the look
        sc.cache["timing"] = t
        return t

    def _noise(self, t, z, k):
        """The noise of ``k`` diffusion events in one draw: ``k`` independent N(0, sigma_m^2)
        sum to N(0, k sigma_m^2), the variance the memory's ``k`` events add."""
        return None if k <= 0 else (self.diffusion.sigma_m * np.sqrt(k)) * z

    def _p_now(self, context, sc, k, i, thr) -> float:
        t = self._timing(context, sc)
        if t is None:
            return super()._p_now(context, sc, k, i, thr)
        key = ("at decision", k, i, thr)
        if key not in sc.cache:
            sc.cache[key] = float(sc.w[i][self._d2_at_decision(t, sc, k, i) <= thr * thr].sum())
        return sc.cache[key]

    def _d2_at_decision(self, t, sc, k, i) -> np.ndarray:
        """(N,) squared distances of entity i's particles, predicted to arm k's decision,
        from their weighted mean. When the beliefs have as many particles each, every
        entity's at once on first use (the same operations element for element: the
        noise, the stacked matmul of the means, the squares), else entity by entity."""
        if sc.stack is None:
            noise = self._noise(t, t["z_post"][k][i], int(t["k_cur"][k][i]))
            g = sc.g[i] if noise is None else sc.g[i] + noise
            return ((g - sc.w[i] @ g) ** 2).sum(1)
        key = ("d2 at decision", k)
        if key not in sc.cache:
            kc = np.asarray(t["k_cur"][k])
            moved = np.flatnonzero(kc > 0)
            g = sc.stack.copy()
            g[moved] += (self.diffusion.sigma_m * np.sqrt(kc[moved]))[:, None, None] * t["z_stack"][1 + k][moved]
            mean = np.matmul(sc.w[:, None, :], g)                  # (E, 1, 2)
            sc.cache[key] = ((g - mean) ** 2).sum(2)
        return sc.cache[key][i]

    def _p_within_pairs(self, context, sc, k) -> np.ndarray:
        t = self._timing(context, sc)
        if t is None:
            return super()._p_within_pairs(context, sc, k)
        thr = float(context.arms[k].threshold)
        m = max(1, int(context.n_imagined))
        targets = np.asarray(sc.targ)[sc.pairs[:, 1]]
        if t["t_look"] > t["decide"][k] + 1e-9:       # the look comes after the decision
            p = np.array([self._p_now(context, sc, k, int(i), thr) for i in targets])
            return np.repeat(p[:, None], m, axis=1)
        pre = [self._noise(t, t["z_pre"][i], int(t["k_pre"][i])) for i in sc.targ]
        post = [self._noise(t, t["z_post"][k][i], t["k_post"][k]) for i in sc.targ]
        kinds = np.array([int(sc.beliefs[i].kind) for i in sc.targ])
        # the arms' looks share the pre-look diffusion, so their imagined update too
        return self._imagine(context, sc.pairs, sc.targ, sc.g, sc.w, sc.means, sc.fixations, [thr], kinds,
                             pre_noise=pre, post_noise=post,
                             memo=sc.cache.setdefault("imagined look", {}))[:, 0, :]
