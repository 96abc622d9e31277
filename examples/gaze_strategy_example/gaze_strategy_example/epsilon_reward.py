"""epsilon_reward: the paper's reward-based gaze (eqs. 2-4), but with probability epsilon a
look at an entity of the visual memory drawn uniformly instead. ROS-free.

An example of a gaze strategy plugin (docs/strategies.md): a GazeStrategy subclass with a
``name``, a fig3 ``label`` and ``style``, one parameter of its own (``epsilon``, which the
arbiter declares as ``epsilon_reward.epsilon``) and the ``from_params`` hook that builds it,
registered by this package's setup.py as an entry point of group gaze_allocation.strategies.
epsilon = 0 is the reward-based strategy's decisions exactly, epsilon = 1 the random
baseline's choice among the entities (drawn from the same seeded generator).
"""
from gaze_common.params import Param
from gaze_controller.strategies import GazeDecision, RewardBasedStrategy


class EpsilonRewardStrategy(RewardBasedStrategy):
    """Epsilon-greedy over the paper's model: explore (a uniform look) with probability
    ``epsilon``, else exploit eq. 4's p_f. The search (memory without objects) is the base
    class's, as for every strategy."""

    name = "epsilon_reward"
    label = "epsilon-greedy reward"
    style = ("tab:olive", "X")
    params = (Param("epsilon", 0.1, "probability of a uniformly random look instead of the "
                    "reward-based one (from the next trial)", 0.0, 1.0),)

    def __init__(self, *args, epsilon: float = 0.1, **kw):
        super().__init__(*args, **kw)
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError("epsilon must be in [0, 1]")
        self.epsilon = float(epsilon)

    @classmethod
    def from_params(cls, values, trial, **common):
        # values: this strategy's own parameters, without the namespace
        return cls(epsilon=values["epsilon"], **common)

    def _choose(self, context):
        rng = self._rng(context)
        if self.epsilon > 0.0 and rng.random() < self.epsilon:
            beliefs = sorted(context.beliefs, key=lambda b: int(b.entity_id))
            b = beliefs[int(rng.integers(len(beliefs)))]
            return GazeDecision(self.name, self.fixation_of(b, self._table_z(context)), entity_id=int(b.entity_id),
                                entity_ids=tuple(int(x.entity_id) for x in beliefs))
        return super()._choose(context)
