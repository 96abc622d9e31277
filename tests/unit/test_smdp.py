"""The per-arm SMDP (paper Sec. 2.1/2.3) and its SMDP Q-learning."""
import json

import numpy as np
import pytest

from arm_executive import qlearning as ql
from arm_executive import smdp
from arm_executive.smdp import (
    GRASP_OBJECT,
    GRASPING,
    HAND_EMPTY,
    MOVE_TO_CONTAINER,
    MOVE_TO_OBJECT,
    OBJECTS_ON_TABLE,
    ON_CONTAINER,
    ON_OBJECT,
    ON_TABLE,
    OUTSIDE_TABLE,
    RELEASE_OBJECT,
    TABLE_EMPTY,
    encode,
)
from arm_executive.testing import SMDPModelEnv


def test_encoding_round_trip_and_names():
    assert smdp.N_STATES == 16
    assert len(set(smdp.STATE_NAMES)) == 16
    for s in range(16):
        d = smdp.decode(s)
        assert d.index == s
        assert smdp.parse_state_name(smdp.state_name(s)) == s
    assert smdp.state_name(encode(ON_TABLE, HAND_EMPTY, OBJECTS_ON_TABLE)) == \
        "onTable/empty/objectsOnTable"


def test_options_order_and_durations():
    assert smdp.OPTIONS == ("moveToObject", "moveToTable", "moveToContainer",
                            "graspObject", "releaseObject")
    np.testing.assert_allclose(smdp.MEAN_DURATIONS, [2.65, 2.95, 3.25, 2.87, 1.0])


def test_terminal_and_admissible():
    for arm in range(4):
        assert smdp.is_terminal(encode(arm, HAND_EMPTY, TABLE_EMPTY))
        assert not smdp.ADMISSIBLE[encode(arm, HAND_EMPTY, TABLE_EMPTY)].any()
        assert not smdp.is_terminal(encode(arm, GRASPING, TABLE_EMPTY))
    adm = smdp.admissible_mask(encode(ON_OBJECT, HAND_EMPTY, OBJECTS_ON_TABLE))
    assert adm[GRASP_OBJECT] and not adm[RELEASE_OBJECT]
    adm = smdp.admissible_mask(encode(ON_TABLE, HAND_EMPTY, OBJECTS_ON_TABLE))
    assert not adm[GRASP_OBJECT] and adm[MOVE_TO_OBJECT]
    adm = smdp.admissible_mask(encode(ON_OBJECT, GRASPING, TABLE_EMPTY))
    assert adm[RELEASE_OBJECT] and adm[MOVE_TO_CONTAINER] and not adm[MOVE_TO_OBJECT]
    # every non-terminal state keeps an alternative, so eq. 1's minQ is meaningful
    for s in range(16):
        if not smdp.TERMINAL[s]:
            assert smdp.ADMISSIBLE[s].sum() >= 2


def test_transitions():
    s = encode(OUTSIDE_TABLE, HAND_EMPTY, OBJECTS_ON_TABLE)
    assert smdp.next_state(s, MOVE_TO_OBJECT, True) == encode(ON_OBJECT, HAND_EMPTY, 0)
    assert smdp.next_state(s, MOVE_TO_OBJECT, False) == encode(ON_TABLE, HAND_EMPTY, 0)
    s = encode(ON_OBJECT, HAND_EMPTY, OBJECTS_ON_TABLE)
    assert smdp.next_state(s, GRASP_OBJECT, True, TABLE_EMPTY) == \
        encode(ON_OBJECT, GRASPING, TABLE_EMPTY)
    assert smdp.next_state(s, GRASP_OBJECT, False) == encode(ON_TABLE, HAND_EMPTY, 0)
    s = encode(ON_CONTAINER, GRASPING, TABLE_EMPTY)
    assert smdp.release_places_object(s)
    assert smdp.is_terminal(smdp.next_state(s, RELEASE_OBJECT, False, TABLE_EMPTY))
    s = encode(ON_TABLE, GRASPING, TABLE_EMPTY)          # drop: falls on the table
    assert not smdp.release_places_object(s)
    assert smdp.next_state(s, RELEASE_OBJECT, True, "objectsOnTable") == \
        encode(ON_TABLE, HAND_EMPTY, OBJECTS_ON_TABLE)
    with pytest.raises(ValueError):
        smdp.next_state(encode(ON_TABLE, HAND_EMPTY, 0), GRASP_OBJECT, True)


def test_model_env_follows_protocol():
    env = SMDPModelEnv(seed=3)
    assert isinstance(env, smdp.SubTaskEnv)
    env.reset()
    s2, r, tau, done, info = env.step(MOVE_TO_OBJECT)
    assert r == -1.0 and tau > 0 and isinstance(info, dict)
    assert smdp.decode(s2).arm in (ON_OBJECT, ON_TABLE)


OBVIOUS = {}
for _arm in range(4):
    for _table in range(2):
        OBVIOUS[encode(_arm, GRASPING, _table)] = \
            RELEASE_OBJECT if _arm == ON_CONTAINER else MOVE_TO_CONTAINER
    OBVIOUS[encode(_arm, HAND_EMPTY, OBJECTS_ON_TABLE)] = \
        GRASP_OBJECT if _arm == ON_OBJECT else MOVE_TO_OBJECT


@pytest.fixture(scope="module")
def learnt():
    env = SMDPModelEnv(seed=11, random_start=True)
    return ql.learn(env, episodes=300, seed=5)


def test_learns_obvious_policy(learnt):
    pol = learnt.greedy_policy()
    for s, o in OBVIOUS.items():
        assert pol[s] == o, (smdp.state_name(s), smdp.OPTIONS[pol[s]])
    assert all(pol[s] == -1 for s in range(16) if smdp.TERMINAL[s])
    assert np.isnan(learnt.q[~smdp.ADMISSIBLE]).all()


def test_greedy_policy_completes_subtask(learnt):
    env = SMDPModelEnv(seed=99, n_objects=10, episode_end="all_placed")
    for _ in range(3):
        s, n, done = env.reset(), 0, False
        while not done and n < 200:
            s, _, _, done, _ = env.step(learnt.greedy_option(s))
            n += 1
        assert done and smdp.TERMINAL[s] and env.placed == 10


def test_save_load_round_trip(learnt, tmp_path):
    path = tmp_path / "q.json"
    learnt.save(path)
    d = json.loads(path.read_text())
    assert d["format_version"] == 1 and d["episodes"] == 300 and d["seed"] == 5
    assert d["policy"]["onTable/empty/objectsOnTable"] == "moveToObject"
    assert d["policy"]["onTable/empty/empty"] is None
    back = ql.QTable.load(path)
    np.testing.assert_array_equal(back.q, learnt.q)   # NaN == NaN for this helper
    assert back.gamma == learnt.gamma and back.conditions == learnt.conditions
    np.testing.assert_array_equal(back.greedy_policy(), learnt.greedy_policy())
    d["format_version"] = 99
    with pytest.raises(ValueError):
        ql.QTable.from_json_dict(d)


def test_markdown_table(learnt):
    md = learnt.policy_table_markdown()
    assert md.splitlines()[0].startswith("| armPosition")
    assert "| onObject | empty | objectsOnTable | graspObject |" in md
    assert len(md.strip().splitlines()) == 2 + 12   # 12 non-terminal states


def test_schedules():
    assert ql.epsilon_schedule(0, 100) == 1.0
    assert ql.epsilon_schedule(80, 100) == pytest.approx(0.05)
    assert ql.epsilon_schedule(99, 100) == pytest.approx(0.05)
    assert ql.learning_rate(0) == 1.0
    assert ql.learning_rate(9) == pytest.approx(10 ** -0.6)


def test_smdp_update_uses_gamma_pow_tau():
    """Deterministic chain s0 -(2 s)-> s1 -(1 s)-> terminal: Q(s0,.) = -1 - gamma**2."""
    s0 = encode(ON_TABLE, GRASPING, OBJECTS_ON_TABLE)
    s1 = encode(ON_CONTAINER, GRASPING, OBJECTS_ON_TABLE)
    end = encode(ON_CONTAINER, HAND_EMPTY, TABLE_EMPTY)

    class Chain:
        def reset(self):
            self.s = s0
            return s0

        def step(self, option):
            if self.s == s0:
                self.s = s1
                return s1, -1.0, 2.0, False, {}
            return end, -1.0, 1.0, True, {}

    gamma = 0.9
    table = ql.learn(Chain(), episodes=200, seed=0, gamma=gamma, epsilon_start=1.0,
                     epsilon_end=1.0)
    adm0 = smdp.ADMISSIBLE[s0]
    np.testing.assert_allclose(table.q[s1][smdp.ADMISSIBLE[s1]], -1.0)
    np.testing.assert_allclose(table.q[s0][adm0], -1.0 - gamma ** 2, atol=1e-3)
