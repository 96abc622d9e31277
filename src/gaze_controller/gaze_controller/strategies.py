"""Gaze allocation strategies (paper Sec. 2.4 "Gaze Coordination", Sec. 3), ROS-free.

One interface, :meth:`GazeStrategy.decide` ``(GazeContext) -> GazeDecision``, and
the paper's three strategies: :class:`RewardBasedStrategy` (eqs. 2-4), :class:`RandomStrategy`
and :class:`RoundRobinStrategy` (its baselines); beside them :class:`TimedRewardStrategy`,
:class:`UncStrategy` and :class:`RUStrategy`. Each is a plugin: gaze_controller's setup.py
registers it under its ``name`` as an entry point of group ``gaze_allocation.strategies``
(gaze_common.strategy_registry; docs/strategies.md), and it declares its fig3 ``label`` and
``style``, its own ``params`` and how it is built from them (:meth:`GazeStrategy.from_params`).
All of them search the table instead when the search condition holds, with the search they
were given:

* ``raster`` (the paper's): the systematic
  :class:`~gaze_controller.search.TableSearch`, the next fixation of its raster;
* ``map``: a :class:`~gaze_controller.discovery.MapSearch`, the fixation where the
  discovery map expects the most worth of unknown objects (see that module). A
  strategy whose class sets ``search_competes`` (the reward-based one) also weighs
  the search action against its perceptual actions at every decision, per arm: it
  searches when some arm's search gain S_ms exceeds every arm's eq.-2 gain. The
  baselines value nothing, so they search where they searched before (no object in
  memory, an arm waiting), at the map's fixation instead of the raster's.

Search condition (``search_when``): the paper searches "every time the visual memory
is empty". Default ``"no_objects"``: search when the memory holds no *object*
(containers alone give no arm anything to do, and with only containers known the
reward-based arbiter would stare at them for ever, never finding an object). The
literal reading is ``"empty_memory"``. A side without objects does not trigger the
search: that arm idles, which is the paper's own explanation of finding 4 (with a
small FoV the reward-based strategy loses more because "the left arm remains idle").

Fixation points: every entity in memory is a perceptual action p; fixating p means
looking at its belief's weighted mean on the table plane (z = ``table_z``).
"""
from __future__ import annotations

import abc
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from gaze_common import option_value as eq1
from gaze_common.diffusion import DiffusionLaw
from gaze_common.observation_model import kind_groups, per_kind
from gaze_common.params import Param
from gaze_common.vocabulary import KIND_OBJECT, N_OPTIONS
from gaze_controller.discovery import MapSearch, found_object_worth
from gaze_controller.search import InView

_TIE = 1e-12
_LOG0 = -1e30        # log weight of a padding particle (finite, so matmuls stay NaN-free)


@dataclass
class EntityBelief:
    """One visual-memory entry: particles (P, 2) on the table plane, weights (P,)."""

    entity_id: int
    kind: int
    particles: np.ndarray
    weights: Optional[np.ndarray] = None
    last_seen: Optional[float] = None    # sim s of its last full view (its diffusion clock)


@dataclass
class ArmStatus:
    """What the gaze arbiter needs of one arm (motor system ms).

    ``option_targets``: (5,) entity id per option in design order; 0 for an exactly
    known target (moveToTable: table centre) or none (releaseObject).
    ``admissible``: (5,) bool, default where ``q_row`` is finite.
    ``current_value``: max_o V^o_ms from eq. 1, cached by the arm executive; computed
    here from the beliefs when None. ``object_value``: max_o Q(s+, o), the arm's learnt
    value were an object to appear on its side (s+: its state with objectsOnTable),
    for the worth of a found object (:func:`gaze_controller.discovery.found_object_worth`).
    """

    name: str
    state: int
    q_row: np.ndarray
    option_targets: Sequence[int]
    admissible: Optional[np.ndarray] = None
    threshold: float = 0.01
    current_value: Optional[float] = None
    decision_time: Optional[float] = None   # sim s of its next decision (the running option's end)
    object_value: Optional[float] = None


@dataclass
class GazeContext:
    """Everything a strategy may use for one decision.

    ``model``: observation model (docs/design.md API). ``in_view(fixation_xyz,
    points_xy) -> (N,) bool`` (see :func:`gaze_controller.search.make_in_view`);
    None means everything is visible. ``camera_for_fixation(fixation_xyz) ->
    camera_xyz`` gives the imagined oculomotor position for an imagined fixation; None
    uses ``camera_xyz``. ``rng`` overrides the strategy's own generator.
    """

    beliefs: Sequence[EntityBelief]
    arms: Sequence[ArmStatus]
    camera_xyz: np.ndarray
    fixation_xyz: Optional[np.ndarray] = None
    model: Any = None
    k: float = 1.0
    n_imagined: int = 20
    rng: Optional[np.random.Generator] = None
    in_view: Optional[InView] = None
    table_z: Optional[float] = None
    camera_for_fixation: Optional[Callable[[np.ndarray], np.ndarray]] = None
    now: Optional[float] = None              # sim s of the decision (the timing-aware variant)


@dataclass
class GazeDecision:
    """Where to look next and why.

    ``arm``: ms_f ('' for the baselines and the raster search; a map search names the
    arm it searches for, '' when none values it); ``entity_id``: p_f (0 when
    searching); ``gains``: eq. 2's bracket per arm; ``values``: V^p per arm, aligned
    with ``entity_ids``; ``current_values``: max_o V^o per arm; ``search_gains``:
    the search action's S_ms per arm (``map`` search only); ``decision_time_s``: wall
    time of decide() (time.perf_counter).
    """

    strategy: str
    fixation_xyz: np.ndarray
    entity_id: int = 0
    arm: str = ""
    searching: bool = False
    gains: Dict[str, float] = field(default_factory=dict)
    entity_ids: Tuple[int, ...] = ()
    values: Dict[str, np.ndarray] = field(default_factory=dict)
    current_values: Dict[str, float] = field(default_factory=dict)
    search_gains: Dict[str, float] = field(default_factory=dict)
    decision_time_s: float = 0.0


@dataclass(frozen=True)
class TrialInfo:
    """What the arbiter knows of a trial when it builds the trial's strategy."""

    decision_delay_s: float = 0.0   # sim s the gaze waits per decision (decision_time_mode fixed), else 0
    #: the trial's diffusion law (its conditions diffusion_*: the one the visual memory applies)
    diffusion: DiffusionLaw = field(default_factory=DiffusionLaw)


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
        size = int(np.prod(shape))
        buf = self._flat.get((name, np.dtype(dtype)))
        if buf is None or buf.size < size:
            buf = self._flat[(name, np.dtype(dtype))] = np.empty(max(size, 1), dtype)
        return buf[:size].reshape(shape)


def _scratch(work: Optional[_Scratch], name: str, shape, dtype=float) -> np.ndarray:
    return np.empty(shape, dtype) if work is None else work.get(name, shape, dtype)


def _moment_features(x) -> np.ndarray:
    """(..., N, 5) particle features (x, y, xx, xy, yy) whose weighted sums are the moments."""
    x0, x1 = x[..., :1], x[..., 1:]
    return np.concatenate([x, x0 * x0, x0 * x1, x1 * x1], axis=-1)


def _augmented(x) -> np.ndarray:
    """(..., N, 3) particles with their squared norm, for the within-threshold matmul."""
    return np.concatenate([x, (x * x).sum(-1, keepdims=True)], axis=-1)


def _weights(b: EntityBelief) -> np.ndarray:
    return eq1.normalised_weights(b.weights, len(b.particles))


def _sorted_beliefs(beliefs) -> list:
    return sorted(beliefs, key=lambda b: int(b.entity_id))


#: the visual memory's prediction step (gaze_common.diffusion.DiffusionLaw: the trial's law,
#: which visual_memory.memory applies); the timing-aware variant predicts beliefs with it
Diffusion = DiffusionLaw


class _Scene:
    """The beliefs of one decision as arrays, shared by the steps of a strategy."""

    def __init__(self, context: GazeContext, table_z: float):
        self.beliefs = _sorted_beliefs(context.beliefs)
        self.ids = tuple(int(b.entity_id) for b in self.beliefs)
        self.index = {e: i for i, e in enumerate(self.ids)}
        self.w = [_weights(b) for b in self.beliefs]
        self.g = [np.asarray(b.particles, dtype=float).reshape(-1, 2) for b in self.beliefs]
        self.means = np.array([w @ g for w, g in zip(self.w, self.g)]).reshape(-1, 2)
        self.fixations = np.column_stack([self.means, np.full(len(self.ids), table_z)])
        self.cache = {}
        self.targ, self.pairs = [], np.zeros((0, 2), dtype=np.int64)

    def spread(self, i) -> float:
        """Trace of entity i's belief covariance (m^2)."""
        return float(self.w[i] @ ((self.g[i] - self.means[i]) ** 2).sum(1))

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


class GazeStrategy(abc.ABC):
    """Common part: search condition, the search action, fixation points, timing of decide().

    ``search``: a :class:`~gaze_controller.search.TableSearch` (raster), a
    :class:`~gaze_controller.discovery.MapSearch` (map) or None (stay put).
    """

    #: the registered name (entry point of group gaze_allocation.strategies; TrialConditions.strategy)
    name = "base"
    #: fig3's name of it in legends and tables ('' = ``name``)
    label = ""
    #: fig3's line: (matplotlib colour, marker)
    style = (None, "x")
    #: its own parameters (gaze_common.params.Param, names without a namespace): the arbiter
    #: declares each as ``<name>.<param>`` and passes their values to :meth:`from_params`
    params: Tuple[Param, ...] = ()
    #: weigh the ``map`` search against the decision's eq.-2 gains at every decision
    search_competes = False

    def __init__(self, search=None, search_when: str = "no_objects", seed: int = 0):
        if search_when not in ("no_objects", "empty_memory"):
            raise ValueError("search_when must be 'no_objects' or 'empty_memory'")
        self.search = search
        self.search_when = search_when
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_params(cls, values: Dict[str, Any], trial: TrialInfo, **common) -> "GazeStrategy":
        """The strategy of one trial: ``values`` are its own ``params`` ({name without the
        namespace: value}), ``trial`` what the arbiter knows of the trial, ``common`` the
        arguments every strategy takes (search, search_when, seed)."""
        return cls(**common)

    def needs_search(self, context: GazeContext) -> bool:
        """The search condition of the module doc."""
        if self.search_when == "empty_memory":
            return len(context.beliefs) == 0
        return not any(int(b.kind) == KIND_OBJECT for b in context.beliefs)

    def _table_z(self, context: GazeContext) -> float:
        if context.table_z is not None:
            return float(context.table_z)
        return float(self.search.table.z) if self.search is not None else 0.0

    def fixation_of(self, belief: EntityBelief, table_z: float) -> np.ndarray:
        """(3,) fixation point of an entity: its belief mean on the table plane."""
        mean = _weights(belief) @ np.asarray(belief.particles, dtype=float)
        return np.array([mean[0], mean[1], table_z])

    def decide(self, context: GazeContext) -> GazeDecision:
        t0 = time.perf_counter()
        if self.needs_search(context):
            decision = self.search_decision(context)
        else:
            decision = self._choose(context)
            if self.search_competes and isinstance(self.search, MapSearch):
                decision = self._compete_with_search(decision, context)
        decision.decision_time_s = time.perf_counter() - t0
        return decision

    # ---- the search action --------------------------------------------------------
    def search_decision(self, context: GazeContext, waiting: Sequence[str] = ()) -> GazeDecision:
        """A search fixation: the raster's next one, or the map's best.

        ``waiting``: arms that wait for an entity the memory has never held (say their
        container); the map search then looks where their side has gone unseen longest.
        """
        if not isinstance(self.search, MapSearch):
            if self.search is not None:
                fix = self.search.next_fixation()
            elif context.fixation_xyz is not None:
                fix = np.asarray(context.fixation_xyz, dtype=float).copy()
            else:
                fix = np.zeros(3)
            return GazeDecision(self.name, fix, searching=True)
        if waiting:
            return GazeDecision(self.name, self.search.stalest(waiting), arm=waiting[0],
                                searching=True)
        gains = self.search.arm_gains(self.found_object_worths(context))
        sg = {a: g for a, (g, _) in gains.items()}
        arm = self._best_search_arm(context, gains)
        if arm is not None:
            return GazeDecision(self.name, gains[arm][1], arm=arm, searching=True,
                                search_gains=sg)
        # no arm values a discovery (none idle, or none reports its Q): where the most
        # unknown objects are expected, else the table's stalest part
        total, fix = self.search.most_discoveries()
        if total <= 0.0:
            fix = self.search.stalest()
        return GazeDecision(self.name, fix, searching=True, search_gains=sg)

    @staticmethod
    def found_object_worths(context: GazeContext) -> Dict[str, float]:
        """W_ms per arm (:func:`~gaze_controller.discovery.found_object_worth`); an arm
        is idle when none of its options is admissible."""
        out = {}
        for a in context.arms:
            q = np.asarray(a.q_row, dtype=float).reshape(N_OPTIONS)
            adm = np.isfinite(q)
            if a.admissible is not None:
                adm &= np.asarray(a.admissible, dtype=bool).reshape(N_OPTIONS)
            out[a.name] = found_object_worth(a.object_value, idle=not adm.any())
        return out

    @staticmethod
    def _best_search_arm(context, gains) -> Optional[str]:
        """The arm of the largest positive search gain (ties: first in ``context.arms``)."""
        best, arm = 0.0, None
        for a in context.arms:
            g = gains[a.name][0] if a.name in gains else 0.0
            if g > best + _TIE:
                best, arm = g, a.name
        return arm

    def _compete_with_search(self, decision: GazeDecision, context: GazeContext) -> GazeDecision:
        """Search instead of ``decision`` when some arm's S_ms beats every eq.-2 gain
        (ties keep the perceptual action)."""
        gains = self.search.arm_gains(self.found_object_worths(context))
        decision.search_gains = {a: g for a, (g, _) in gains.items()}
        arm = self._best_search_arm(context, gains)
        if arm is None:
            return decision
        finite = [g for g in decision.gains.values() if np.isfinite(g)]
        if finite and gains[arm][0] <= max(finite) + _TIE:
            return decision
        return GazeDecision(self.name, gains[arm][1], arm=arm, searching=True,
                            gains=decision.gains, entity_ids=decision.entity_ids,
                            values=decision.values, current_values=decision.current_values,
                            search_gains=decision.search_gains)

    @abc.abstractmethod
    def _choose(self, context: GazeContext) -> GazeDecision:
        """Pick a fixation among the entities in memory (memory not empty)."""

    def _rng(self, context: GazeContext) -> np.random.Generator:
        return context.rng if context.rng is not None else self.rng


class RandomStrategy(GazeStrategy):
    """Baseline: an entity of the visual memory drawn uniformly (seeded)."""

    name = "random"
    label = "random"
    style = ("tab:orange", "s")

    def _choose(self, context):
        beliefs = _sorted_beliefs(context.beliefs)
        b = beliefs[int(self._rng(context).integers(len(beliefs)))]
        return GazeDecision(self.name, self.fixation_of(b, self._table_z(context)),
                            entity_id=int(b.entity_id),
                            entity_ids=tuple(int(x.entity_id) for x in beliefs))


class RoundRobinStrategy(GazeStrategy):
    """Baseline: entities in ascending id order, cyclically.

    The next entity is the one with the smallest id above the last fixated id
    (wrapping to the smallest), so new entities join the cycle in id order and
    removed ones simply drop out; no entity is skipped or repeated within a cycle.
    """

    name = "round_robin"
    label = "round-robin"
    style = ("tab:green", "^")

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.last_id = 0

    def _choose(self, context):
        beliefs = _sorted_beliefs(context.beliefs)
        ids = [int(b.entity_id) for b in beliefs]
        later = [i for i, e in enumerate(ids) if e > self.last_id]
        b = beliefs[later[0] if later else 0]
        self.last_id = int(b.entity_id)
        return GazeDecision(self.name, self.fixation_of(b, self._table_z(context)),
                            entity_id=self.last_id, entity_ids=tuple(ids))


class RewardBasedStrategy(GazeStrategy):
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

    def __init__(self, *args, batched_moments: Optional[bool] = None, **kw):
        super().__init__(*args, **kw)
        self.batched_moments = batched_moments   # None: try the row-wise batch once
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
            vo = np.broadcast_to(v_cur, (n_p, m, N_OPTIONS)).copy()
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
            d2 = ((sc.g[i] - sc.means[i]) ** 2).sum(1)
            sc.cache[key] = float(sc.w[i][d2 <= thr * thr].sum())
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
        xc = np.zeros((n_t, n_max, 2))
        wt = np.zeros((n_t, n_max))
        post = np.zeros((n_t, n_max, 2)) if post_noise is not None else None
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
        if memo is not None and "posterior" in memo and want == "mass":
            w, s, pm = memo["posterior"]
            return self._within_mass(w, s, pm, _augmented(xw)[tt], thresholds, self._work)
        if context.camera_for_fixation is None:
            cam = np.broadcast_to(np.asarray(context.camera_xyz, dtype=float), (kk, 3))
        else:
            cam = np.array([context.camera_for_fixation(f) for f in fix], dtype=float)

        # particles g_j by weight, one inverse-CDF search per target entity
        u = rng.random((kk, m))
        j = np.empty((kk, m), dtype=np.int64)
        for t in range(n_t):
            rows = tt == t
            if rows.any():
                cdf = np.cumsum(wt[t])
                j[rows] = np.minimum(np.searchsorted(cdf, u[rows] * cdf[-1], side="right"),
                                     n_max - 1)

        pair_kind = (np.zeros(kk, np.int64) if kinds is None
                     else np.asarray(kinds, dtype=np.int64)[tt])
        if hasattr(model, "error_mean_cov"):
            work = self._work
            loc = x + centre[:, None, :]
            mu, cov = per_kind(model, pair_kind,
                               lambda mk, i: self._moments(mk, cam[i], fix[i], loc[i], k), 2)
            h = x + mu                                     # predicted observations
            a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
            det = a * c - b * b
            pa, pb, pc = c / det, -b / det, a / det
            hx, hy = h[..., 0], h[..., 1]
            phx, phy = pa * hx + pb * hy, pb * hx + pc * hy
            # log N(omega; h, S) = feat(omega) . coef: quadratic features of omega
            coef = work.get("coef", (kk, 6, n_max))
            coef[:, 0], coef[:, 1], coef[:, 2], coef[:, 3], coef[:, 4] = -0.5 * pa, -pb, -0.5 * pc, phx, phy
            coef[:, 5] = -0.5 * (hx * phx + hy * phy) - 0.5 * np.log(det) + logw[tt]
            kidx = np.arange(kk)[:, None]
            aj, bj, cj, hj = a[kidx, j], b[kidx, j], c[kidx, j], h[kidx, j]
            z = rng.standard_normal((kk, m, 2))
            l11 = np.sqrt(aj)
            l21 = bj / l11
            l22 = np.sqrt(np.maximum(cj - l21 * l21, 0.0))
            ox = hj[..., 0] + l11 * z[..., 0]
            oy = hj[..., 1] + l21 * z[..., 0] + l22 * z[..., 1]
            feat = work.get("feat", (kk, m, 6))                 # (K, M, 6)
            feat[..., 0], feat[..., 1], feat[..., 2], feat[..., 3], feat[..., 4] = ox * ox, ox * oy, oy * oy, ox, oy
            feat[..., 5] = 1.0
            # Shift each row by the log-likelihood of the particle omega came from
            # (without its weight, with the largest weight instead) rather than by the
            # row max: that particle is within a few Mahalanobis units of the best, so
            # exp() cannot overflow, and the shift costs (K, M, 6) instead of two
            # passes over (K, M, N). Rows that still underflow are redone exactly.
            coef_j = np.take_along_axis(coef, j[:, None, :], axis=2)     # (K, 6, M)
            ref = np.einsum("kmf,kfm->km", feat, coef_j) \
                - np.take_along_axis(logw[tt], j, axis=1) + logw[tt].max(axis=1)[:, None]
            ll = np.matmul(feat, coef, out=work.get("ll", (kk, m, n_max)))    # (K, M, N)
            ll -= ref[..., None]
            if want == "logdet":
                return self._posterior_logdet(ll, x, shifted=True, work=work, feats=_moment_features(xc)[tt])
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
                return self._posterior_logdet(ll, x, work=self._work)
        if memo is None:
            return self._posterior_mass(ll, x, thresholds, shifted=shifted, work=self._work,
                                        xa=_augmented(xw)[tt])
        # weights of their own: the next arm's call reads them after this one's test
        w, s, pm = self._posterior_mean(ll, x, shifted=shifted, work=self._work, key="w shared")
        memo["posterior"] = (w, s, pm)
        return self._within_mass(w, s, pm, _augmented(xw)[tt], thresholds, self._work)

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
    def _posterior_weights(ll, shifted=False, work=None, key="w"):
        """Unnormalised posterior weights (K, M, N) from log-likelihoods and their sums (K, M).

        ``shifted``: rows already shifted so that their max is moderate (see
        ``_imagine``); otherwise the row max is subtracted first. ``work``: a
        :class:`_Scratch` for the weights (else a new array), under ``key``.
        """
        if not shifted:
            ll -= ll.max(axis=2, keepdims=True)
        with np.errstate(over="ignore", under="ignore"):
            w = np.exp(ll, out=_scratch(work, key, ll.shape))
        s = w.sum(axis=2)
        bad = ~(np.isfinite(s) & (s > 0))
        if bad.any():        # extreme models only: redo those rows with the row max
            rows = ll[bad]
            w[bad] = np.exp(rows - rows.max(axis=1, keepdims=True))
            s[bad] = w[bad].sum(axis=1)
        return w, s

    @classmethod
    def _posterior_logdet(cls, ll, x, shifted=False, work=None, feats=None) -> np.ndarray:
        """(K, M) log det of each posterior's weighted covariance (floored at (0.1 mm)^4).

        ``feats``: :func:`_moment_features` of ``x`` if the caller has them."""
        w, s = cls._posterior_weights(ll, shifted, work)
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
    def _posterior_mass(cls, ll, x, thresholds, shifted=False, work=None, xa=None) -> np.ndarray:
        """Posterior weights from log-likelihoods (K, M, N) -> P_within (K, n_thr, M).

        ``xa``: :func:`_augmented` of the particles the within-threshold test is made on
        (K, N, 3; the diffused ones for the timing-aware variant); by default ``x``'s.
        """
        w, s, pm = cls._posterior_mean(ll, x, shifted, work)
        if xa is None:
            xa = _augmented(x)                                       # (K, N, 3)
        return cls._within_mass(w, s, pm, xa, thresholds, work)

    @classmethod
    def _posterior_mean(cls, ll, x, shifted=False, work=None, key="w"):
        """Posterior weights (K, M, N), their sums (K, M) and the posterior means (K, M, 2)."""
        w, s = cls._posterior_weights(ll, shifted, work, key)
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


class RUStrategy(RewardBasedStrategy):
    """RU of the authors' follow-up (Nunez-Varela & Wyatt, ACM TAP 2013): the fixation that
    maximises the expected value of acting after the look,

        ms_f = argmax_ms max_p V^p_ms,   p_f = argmax_p V^p_{ms_f}

    (eq. 2 without subtracting the current max_o V^o_ms; V^p of eq. 3, the same imagined
    observations as the paper's model, RUG in that naming). Same ties as RUG. Its scores
    are values, not gains, so the map search does not compete with it: it searches like
    the baselines."""

    name = "ru"
    label = "RU"
    style = ("tab:pink", "P")
    search_competes = False

    def _select(self, sc, arms, values, gains, current) -> GazeDecision:
        value_of_best_look = {n: float(np.max(v)) if len(v) else -np.inf for n, v in values.items()}
        return self._pick(sc, arms, values, gains, current, score=value_of_best_look)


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
                 z_pre=[rng.standard_normal(g.shape) for g in sc.g],
                 z_post=[[rng.standard_normal(g.shape) for g in sc.g] for _ in context.arms])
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
            noise = self._noise(t, t["z_post"][k][i], int(t["k_cur"][k][i]))
            g = sc.g[i] if noise is None else sc.g[i] + noise
            mean = sc.w[i] @ g
            sc.cache[key] = float(sc.w[i][((g - mean) ** 2).sum(1) <= thr * thr].sum())
        return sc.cache[key]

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

    def _choose(self, context):
        sc = _Scene(context, self._table_z(context))
        n = len(sc.ids)
        sc.targ = list(range(n))
        pairs = np.argwhere(sc.visibility(context, sc.targ))
        kinds = np.array([int(b.kind) for b in sc.beliefs])
        post = self._imagine(context, pairs, sc.targ, sc.g, sc.w, sc.means, sc.fixations, [0.0], kinds,
                             want="logdet")                                 # (K, M)
        prior = np.empty(n)
        for i in range(n):
            d = sc.g[i] - sc.means[i]
            cov = (d * sc.w[i][:, None]).T @ d
            prior[i] = np.log(max(float(np.linalg.det(cov)), 1e-16))
        reduction = 0.5 * (prior[pairs[:, 1]] - post.mean(axis=1))
        value = np.zeros(n)
        np.add.at(value, pairs[:, 0], reduction)
        p_f = sc.most_uncertain(np.flatnonzero(value >= value.max() - _TIE))
        return GazeDecision(self.name, sc.fixations[p_f], entity_id=sc.ids[p_f], entity_ids=sc.ids,
                            values={"": value})

