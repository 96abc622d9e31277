"""The paper's random baseline (Sec. 3), ROS-free."""
from __future__ import annotations

from gaze_controller.strategies.api import GazeDecision, GazeStrategy, _sorted_beliefs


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
