"""Test doubles for the observation model: SYNTHETIC calibration data and a stand-in
model, for unit tests and benches that have no calibration run. Never used by a node.
"""
from __future__ import annotations

import math

import numpy as np

from gaze_common.observation_model import _to_gaze, _to_robot, gaze_axes


def _error_growing_laterally(lateral, rng):
    """Default error law of synthetic_calibration: 1 mm depth bias, depth std
    3 mm + 5 % of |lateral offset|, lateral std half of it."""
    sd = 0.003 + 0.05 * np.abs(lateral)
    e_d = 0.001 + sd * rng.standard_normal(len(lateral))
    e_l = 0.5 * sd * rng.standard_normal(len(lateral))
    return e_d, e_l


def synthetic_calibration(rng, n, camera_xyz, error=None):
    """``n`` SYNTHETIC calibration-like samples (the dict ``fit`` takes), for tests and
    benches that have no calibration run: cameras jittered 1 cm about ``camera_xyz``,
    fixations on x 0.2..0.5, y -0.3..0.3 m, objects within 0.2 m of them.

    ``error(lateral, rng) -> (depth, lateral)`` draws each sample's gaze-frame error
    from its lateral offset (default: _error_growing_laterally). One definition, so the
    benches and the unit tests draw the same data for the same seed.
    """
    cam = np.asarray(camera_xyz, dtype=float) + rng.normal(0.0, 0.01, (n, 3))
    fix = np.column_stack([rng.uniform(0.2, 0.5, n), rng.uniform(-0.3, 0.3, n), np.zeros(n)])
    true = fix[:, :2] + rng.uniform(-0.2, 0.2, (n, 2))
    u, _, _ = gaze_axes(cam, fix)
    ux, uy = u[:, 0], u[:, 1]
    _, lateral = _to_gaze(true[:, 0] - fix[:, 0], true[:, 1] - fix[:, 1], ux, uy)
    e_d, e_l = (error or _error_growing_laterally)(lateral, rng)
    err = np.column_stack(_to_robot(e_d, e_l, ux, uy))
    return {"camera_xyz": cam, "fixation_xyz": fix, "true_xy": true, "estimate_xy": true + err}


class SyntheticIsotropicModel:
    """SYNTHETIC stand-in for ObservationModel, for tests and benches only.

    Isotropic zero-mean Gaussian error whose standard deviation grows with the
    distance from the fixation point: sigma = k * (sigma0 + slope * distance). Same
    method names as ObservationModel (docs/design.md), one cell for everything;
    camera/fixation may be (3,) or (N, 3). Shared by the gaze strategy tests and bench.
    """

    def __init__(self, sigma0=0.003, slope=0.05):
        self.sigma0, self.slope = sigma0, slope

    def _sigma(self, fixation_xyz, xy, k):
        fix = np.asarray(fixation_xyz, dtype=float)[..., :2]
        d = np.linalg.norm(np.asarray(xy, dtype=float) - fix, axis=-1)
        return k * (self.sigma0 + self.slope * d)

    def cell_index(self, camera_xyz, fixation_xyz, locations_xy):
        return np.zeros(len(np.asarray(locations_xy).reshape(-1, 2)), dtype=int)

    def error_mean_cov(self, camera_xyz, fixation_xyz, locations_xy, k=1.0):
        loc = np.asarray(locations_xy, dtype=float)
        s2 = self._sigma(fixation_xyz, loc, k) ** 2
        cov = np.zeros(loc.shape[:-1] + (2, 2))
        cov[..., 0, 0] = s2
        cov[..., 1, 1] = s2
        return np.zeros_like(loc), cov

    def log_likelihood(self, observation_xy, hypotheses_xy, camera_xyz, fixation_xyz,
                       k=1.0):
        hyp = np.asarray(hypotheses_xy, dtype=float)
        s2 = self._sigma(fixation_xyz, hyp, k) ** 2
        r2 = ((np.asarray(observation_xy, dtype=float) - hyp) ** 2).sum(-1)
        return -0.5 * r2 / s2 - np.log(2.0 * math.pi * s2)

    def sample(self, hypotheses_xy, camera_xyz, fixation_xyz, rng, k=1.0):
        hyp = np.asarray(hypotheses_xy, dtype=float)
        s = self._sigma(fixation_xyz, hyp, k)
        return hyp + s[..., None] * rng.standard_normal(hyp.shape)
