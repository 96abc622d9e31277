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

The package, a module a job: :mod:`.api` (the beliefs, arms, context, decision and trial
a strategy sees, and :class:`GazeStrategy`, the base class with its parameter declaration
and the search action), :mod:`.kernel` (the imagined observations of eq. 3 and the arrays of
one decision, which eqs. 2-4 share), and one module per built-in strategy: :mod:`.reward`,
:mod:`.random`, :mod:`.round_robin`, :mod:`.reward_timed`, :mod:`.unc`, :mod:`.ru`. Every
name is re-exported here, so ``from gaze_controller.strategies import X`` is the import to
use; the entry points of gaze_controller's setup.py name each class in its own module.
"""
from gaze_controller.strategies.api import (
    ArmStatus,
    EntityBelief,
    GazeContext,
    GazeDecision,
    GazeStrategy,
    TrialInfo,
)
from gaze_controller.strategies.kernel import _Scene  # noqa: F401  (the tests build one)
from gaze_controller.strategies.random import RandomStrategy
from gaze_controller.strategies.reward import RewardBasedStrategy
from gaze_controller.strategies.reward_timed import Diffusion, TimedRewardStrategy
from gaze_controller.strategies.round_robin import RoundRobinStrategy
from gaze_controller.strategies.ru import RUStrategy
from gaze_controller.strategies.unc import UncStrategy

__all__ = [
    "ArmStatus", "EntityBelief", "GazeContext", "GazeDecision", "GazeStrategy", "TrialInfo",
    "RewardBasedStrategy", "RandomStrategy", "RoundRobinStrategy", "TimedRewardStrategy", "UncStrategy",
    "RUStrategy", "Diffusion",
]
