"""What a gaze strategy sees and returns, and the base class every strategy derives from
(docs/strategies.md). ROS-free.

:class:`EntityBelief`, :class:`ArmStatus` and :class:`GazeContext` are one decision's input,
:class:`GazeDecision` its output, :class:`TrialInfo` what the arbiter knows of a trial when it
builds the trial's strategy. :class:`GazeStrategy` declares a strategy's name, fig3 label and
style and its own parameters, builds it from them (:meth:`GazeStrategy.from_params`), and runs
the search condition and the search action of the package doc around ``_choose``.
"""
from __future__ import annotations

import abc
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from gaze_common import option_value as eq1
from gaze_common.diffusion import DiffusionLaw
from gaze_common.params import Param
from gaze_common.vocabulary import KIND_OBJECT, N_OPTIONS
from gaze_controller.discovery import MapSearch, found_object_worth
from gaze_controller.search import InView

_TIE = 1e-12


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


def _weights(b: EntityBelief) -> np.ndarray:
    return eq1.normalised_weights(b.weights, len(b.particles))


def _sorted_beliefs(beliefs) -> list:
    return sorted(beliefs, key=lambda b: int(b.entity_id))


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
