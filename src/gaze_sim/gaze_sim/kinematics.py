"""Forward and inverse kinematics of the reduced iCub, on a robot-only DIRECT client.

The simulated robot is kinematic (see ``world.py``): its joint vector lives in numpy and
this client is only an FK/Jacobian engine. Joints are copied in before each query, and
only those that changed are reset, so a query costs a few microseconds.

Arm IK is damped least squares on the position Jacobian of a grasp point on the palm,
from ``calculateJacobian``; the torso can be included, but the world keeps it at a
fixed forward lean because the two arms share it and run at the same time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._bullet import pb
from .robot_model import (
    ACTIVE_JOINTS,
    ARM_JOINTS,
    EYE_LINK,
    HAND_LINKS,
    TORSO_JOINTS,
    RobotModel,
    connect_direct,
    load_robot,
)

# Grasp point on each palm, in the hand link frame (the URDF frame of r_hand / l_hand):
# the centroid of the hand mesh, i.e. the middle of the palm between the fingers, about
# 4.5 cm from the wrist joint along the fingers. The left hand mirrors the right.
GRASP_POINT_LOCAL = {"right": np.array([-0.045, 0.010, 0.015]),
                     "left": np.array([0.045, 0.010, 0.015])}
JOINT_SLOT = {n: i for i, n in enumerate(ACTIVE_JOINTS)}   # name -> index in a full q vector


def slots(names) -> np.ndarray:
    """Indices of ``names`` in a full joint vector (ordered as ACTIVE_JOINTS)."""
    return np.array([JOINT_SLOT[n] for n in names], dtype=int)


@dataclass(frozen=True)
class IKResult:
    """Joint targets for ``joints`` and the residual distance (m) of the grasp point."""

    joints: tuple
    q: np.ndarray
    error: float
    iterations: int


class Kinematics:
    """The robot-only client: FK of links, the palm grasp point and the eye; arm IK."""

    def __init__(self, damping: float = 0.04, max_iterations: int = 50, tolerance: float = 2e-4):
        self.client = connect_direct()
        self.robot: RobotModel = load_robot(self.client, with_geometry=False)
        self.damping = damping
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self._pb_index = np.array([self.robot.joint_index[n] for n in ACTIVE_JOINTS])
        self._pb_index_list = [int(j) for j in self._pb_index]
        self._cur = np.zeros(len(ACTIVE_JOINTS))
        for j in self._pb_index:
            pb.resetJointState(self.robot.body, int(j), 0.0, physicsClientId=self.client)
        lo, hi = self.robot.limits(ACTIVE_JOINTS)
        self.lower, self.upper = lo, hi
        # pybullet's DoF order for calculateJacobian = movable joints by joint index
        order = sorted(range(len(ACTIVE_JOINTS)), key=lambda i: self._pb_index[i])
        self._dof_of_slot = np.empty(len(ACTIVE_JOINTS), dtype=int)
        self._dof_of_slot[order] = np.arange(len(ACTIVE_JOINTS))
        # calculateJacobian (pybullet 3.2.7, fixed base) takes the point in the link frame
        # and returns the Jacobian in the base frame: rotate it into the robot frame.
        _, q_base = pb.getBasePositionAndOrientation(self.robot.body, physicsClientId=self.client)
        self._base_rot = np.array(pb.getMatrixFromQuaternion(q_base)).reshape(3, 3)

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    # ---- state -------------------------------------------------------------------
    def sync(self, q_full) -> None:
        """Copy a full joint vector in (ACTIVE_JOINTS order); only changed joints are reset,
        all in one pybullet command (a command per joint costs ~5 us each)."""
        q_full = np.asarray(q_full, dtype=float)
        changed = np.flatnonzero(q_full != self._cur)
        if changed.size:
            self._reset(self._pb_index[changed].tolist(), q_full[changed].tolist())
        self._cur[:] = q_full

    def _reset(self, joints: list, values: list) -> None:
        """Teleport pybullet joints to ``values`` at rest (as resetJointState's default)."""
        pb.resetJointStatesMultiDof(self.robot.body, joints, [[v] for v in values],
                                    targetVelocities=[[0.0]] * len(joints), physicsClientId=self.client)

    def sync_slots(self, slots_, q_full) -> None:
        """``sync(q_full)`` for a vector known to equal the current one outside ``slots_``
        (a list of ints): only those are compared, the same joints are reset."""
        cur, index = self._cur, self._pb_index_list
        joints, values = [], []
        for i in slots_:
            v = q_full[i]
            if v != cur[i]:
                joints.append(index[i])
                values.append(float(v))
                cur[i] = v
        if joints:
            self._reset(joints, values)

    def set_slots(self, idx, values) -> None:
        q = self._cur.copy()
        q[idx] = values
        self.sync(q)

    @property
    def q(self) -> np.ndarray:
        return self._cur.copy()

    # ---- forward kinematics --------------------------------------------------------
    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        return self.robot.link_pose(link)

    def grasp_point(self, side: str) -> np.ndarray:
        """World position of ``side``'s palm grasp point in the current configuration."""
        pos, rot = self.robot.link_pose(HAND_LINKS[side])
        return pos + rot @ GRASP_POINT_LOCAL[side]

    def eye_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Right-eye frame: origin and rotation (columns x right, y down, z optical axis)."""
        return self.robot.link_pose(EYE_LINK)

    def grasp_path(self, side: str, q_path) -> np.ndarray:
        """Grasp-point positions (N, 3) along a sampled joint path (N, 23)."""
        out = np.empty((len(q_path), 3))
        for k, q in enumerate(q_path):
            self.sync(q)
            out[k] = self.grasp_point(side)
        return out

    # ---- inverse kinematics --------------------------------------------------------
    def solve_arm(self, side: str, target_xyz, seeds, use_torso: bool = False) -> IKResult:
        """Joint values that put ``side``'s grasp point at ``target_xyz``.

        ``seeds`` is a list of starting vectors for the solved joints (the arm's 7, with
        the torso's 3 in front when ``use_torso``); the best result is returned. The rest
        of the robot stays as last synced. Joint limits are enforced by clipping.
        """
        if side not in ARM_JOINTS:
            raise ValueError(f"unknown side {side!r}")
        target = np.asarray(target_xyz, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError("target must be a finite (3,) point")
        names = (TORSO_JOINTS if use_torso else ()) + ARM_JOINTS[side]
        idx = slots(names)
        base_q = self._cur.copy()
        best = None
        for seed in seeds:
            res = self._dls(side, target, idx, names, np.asarray(seed, dtype=float), base_q)
            if best is None or res.error < best.error:
                best = res
            if best.error < self.tolerance:
                break
        self.sync(base_q)
        return best

    def _dls(self, side, target, idx, names, seed, base_q) -> IKResult:
        lo, hi = self.lower[idx], self.upper[idx]
        q = np.clip(seed.copy(), lo, hi)
        cols = self._dof_of_slot[idx]
        body, link = self.robot.body, self.robot.link_index[HAND_LINKS[side]]
        lam2 = self.damping ** 2
        full = base_q.copy()
        zeros = [0.0] * len(full)
        local = GRASP_POINT_LOCAL[side].tolist()
        err, it = np.inf, 0
        for it in range(1, self.max_iterations + 1):  # noqa: B007 (the count is returned after the loop)
            full[idx] = q
            self.sync(full)
            e = target - self.grasp_point(side)
            err = float(np.linalg.norm(e))
            if err < self.tolerance:
                break
            dofs = np.empty(len(full))
            dofs[self._dof_of_slot] = full
            jlin, _ = pb.calculateJacobian(body, link, local, dofs.tolist(), zeros, zeros,
                                           physicsClientId=self.client)
            jac = self._base_rot @ np.asarray(jlin)[:, cols]
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(3), e)
            step = np.linalg.norm(dq)
            if step > 0.3:                       # keep each step in the linear regime
                dq *= 0.3 / step
            q = np.clip(q + dq, lo, hi)
        else:
            full[idx] = q
            self.sync(full)
            err = float(np.linalg.norm(target - self.grasp_point(side)))
        return IKResult(joints=names, q=q, error=err, iterations=it)
