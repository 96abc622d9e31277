"""The noise factor k: estimates whose error follows the observation model scaled by k."""
from __future__ import annotations

import numpy as np

from gaze_common.observation_model import per_kind
from gaze_common.vocabulary import KIND_OBJECT


def noise_stream(seed: int) -> np.random.Generator:
    """The random stream of a trial's extra noise: the second child of the trial seed's
    SeedSequence (the first is the simulator's spawning), so that perception in the
    simulator's process and in a node of its own draw the same numbers."""
    return np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(2)[1])


def extra_noise(obs_model, camera_xyz, fixation_xyz, estimates_xy, k: float, rng, kinds=None):
    """Perturb estimates so their error follows the observation model scaled by ``k``.

    ``kinds`` (one per estimate, default objects): each uses its kind's model
    (``obs_model.for_kind``: containers have their own calibration).

    The rendered estimate already carries the k = 1 error; adding zero-mean Gaussian
    noise of covariance (k^2 - 1) * Sigma_cell makes the total covariance k^2 * Sigma
    (docs/readings-and-departures.md: the paper leaves it open). The cell is looked up
    from the estimate, since the camera does not know the true location. No model, or
    k <= 1, returns the estimates as is.
    """
    est = np.atleast_2d(np.asarray(estimates_xy, dtype=float))
    if obs_model is None or k <= 1.0 or len(est) == 0:
        return est.copy()
    cam, fix = np.asarray(camera_xyz, float), np.asarray(fixation_xyz, float)
    kinds = np.full(len(est), KIND_OBJECT) if kinds is None else np.asarray(kinds).reshape(len(est))
    cov = per_kind(obs_model, kinds, lambda m, i: m.error_mean_cov(cam, fix, est[i], 1.0)[1])
    cov = (k * k - 1.0) * np.asarray(cov, dtype=float).reshape(len(est), 2, 2)
    # eigen-decomposition instead of Cholesky: tolerates singular cells
    w, v = np.linalg.eigh(cov)
    z = rng.standard_normal((len(est), 2)) * np.sqrt(np.clip(w, 0.0, None))
    return est + np.einsum("nij,nj->ni", v, z)
