"""The gaze solve's shortcuts change no number: the same results, bit for bit, and the same
kinematic model state afterwards as the straightforward evaluation through pybullet."""
import numpy as np
import pytest

from gaze_sim._bullet import pb
from gaze_sim.gaze import GazeController
from gaze_sim.kinematics import Kinematics


class _Reference(GazeController):
    """The solve as it was: a full ``sync`` per evaluation and no error carried over
    from the neck's Newton to the eyes'."""

    def _axis_error(self, q_full, qg, eye_link="r_eye", point=None):
        q_full[self._idx] = qg
        self.kin.sync(q_full)
        pos, rot = self.kin.link_pose(eye_link)
        v = rot.T @ (point - pos)
        return np.array([np.arctan2(v[0], v[2]), np.arctan2(v[1], v[2])])

    def _newton(self, q_full, qg, var, point, rows=(0, 1), eye_link="r_eye", iters=25, e0=None):
        rows_ = list(rows)
        h = 1e-5
        lo, hi = self.lower, self.upper
        e = self._axis_error(q_full, qg, eye_link, point)[rows_]
        for _ in range(iters):
            if np.max(np.abs(e)) < self.tolerance * 0.05:
                break
            active = list(var)
            jac_all = {}
            for j in active:
                qp = qg.copy()
                qp[j] += h
                jac_all[j] = (self._axis_error(q_full, qp, eye_link, point)[rows_] - e) / h
            while active:
                jac = np.column_stack([jac_all[j] for j in active])
                step = np.clip(np.linalg.lstsq(jac, -e, rcond=None)[0], -0.5, 0.5)
                pinned = [j for j, d in zip(active, step)
                          if (qg[j] <= lo[j] + 1e-9 and d < 0) or (qg[j] >= hi[j] - 1e-9 and d > 0)]
                if not pinned:
                    break
                active = [j for j in active if j not in pinned]
            if not active:
                break
            q_new = qg.copy()
            q_new[active] = np.clip(qg[active] + step, lo[active], hi[active])
            e_new = self._axis_error(q_full, q_new, eye_link, point)[rows_]
            if np.max(np.abs(e_new)) >= np.max(np.abs(e)) - 1e-12:
                break
            qg, e = q_new, e_new
        return qg, e


def _joint_states(kin):
    return [pb.getJointState(kin.robot.body, j, physicsClientId=kin.client)[:2] for j in kin._pb_index_list]


@pytest.fixture(scope="module")
def pair():
    a, b = Kinematics(), Kinematics()
    yield a, b
    a.close()
    b.close()


def test_sync_resets_the_joints_as_one_reset_per_joint_does(pair):
    kin, ref = pair
    rng = np.random.default_rng(7)
    q = np.zeros(len(kin.lower))
    for _ in range(50):
        q = q.copy()
        some = rng.choice(len(q), size=rng.integers(1, len(q) + 1), replace=False)
        q[some] = rng.uniform(kin.lower[some], kin.upper[some])
        kin.sync(q)
        for i, j in enumerate(ref._pb_index_list):              # the model of resetJointState per joint
            pb.resetJointState(ref.robot.body, j, float(q[i]), physicsClientId=ref.client)
        assert _joint_states(kin) == _joint_states(ref)
        for link in ("r_eye", "l_eye", "r_hand"):
            for x, y in zip(kin.link_pose(link), ref.link_pose(link)):
                assert np.array_equal(x, y)


def test_sync_slots_is_sync_for_a_vector_that_differs_only_there(pair):
    kin, ref = pair
    rng = np.random.default_rng(8)
    base = rng.uniform(kin.lower, kin.upper)
    kin.sync(base)
    ref.sync(base)
    slots_ = [17, 19, 20, 21, 22]
    for _ in range(30):
        q = base.copy()
        pick = rng.choice(slots_, size=rng.integers(0, 4), replace=False)
        q[pick] = rng.uniform(kin.lower[pick], kin.upper[pick])
        kin.sync_slots(slots_, q)
        ref.sync(q)
        assert np.array_equal(kin.q, ref.q) and _joint_states(kin) == _joint_states(ref)
        base = q


def test_solve_gives_the_reference_solutions_bit_for_bit_and_leaves_the_same_state(pair):
    kin, ref = pair
    zero = np.zeros(len(kin.lower))
    kin.sync(zero)
    ref.sync(zero)
    gaze, gaze_ref = GazeController(kin), _Reference(ref)
    rng = np.random.default_rng(9)
    accepted = 0
    for n in range(300):
        q = rng.uniform(kin.lower, kin.upper) if n % 2 else zero
        ref.sync(q)
        eye, rot = ref.eye_pose()
        d = rot @ np.array([rng.normal(0, 0.6), rng.normal(0, 0.5), 1.0])
        point = eye + d / np.linalg.norm(d) * rng.uniform(0.05, 1.5)   # some too near or out of range
        got, want = gaze.solve(point, q), gaze_ref.solve(point, q)
        assert (got.accepted, got.reason) == (want.accepted, want.reason)
        assert np.array_equal(got.axis_error, want.axis_error, equal_nan=True)
        assert (got.q is None and want.q is None) or np.array_equal(got.q, want.q)
        assert np.array_equal(kin.q, ref.q) and _joint_states(kin) == _joint_states(ref)
        accepted += got.accepted
    assert 200 < accepted < 300                                 # both outcomes were exercised
