"""RU of the authors' follow-up (ACM TAP 2013): the best look's value, not its gain. ROS-free."""
from __future__ import annotations

import numpy as np

from gaze_controller.strategies.api import GazeDecision
from gaze_controller.strategies.reward import RewardBasedStrategy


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
