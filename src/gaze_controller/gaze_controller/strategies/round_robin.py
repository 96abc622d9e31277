"""The paper's round-robin baseline (Sec. 3), ROS-free."""
from __future__ import annotations

from gaze_controller.strategies.api import GazeDecision, GazeStrategy, _sorted_beliefs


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
