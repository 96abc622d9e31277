"""Particle-filter resampling (the belief bel(e_i) of paper Sec. 2.2 is a particle filter).

Each function takes weights of shape (P,) or a batch (R, P) (one row per entity, rows
resampled independently in one vectorised call) and returns particle indices of the
same shape. Weights need not be normalised; they must be finite, >= 0, with a positive
sum per row.

Which one:
* ``systematic_resample`` (default): one uniform draw per row, P evenly spaced
  pointers. Lowest variance of the counts in practice, O(P), and a particle of weight
  w gets floor(P w) or ceil(P w) copies. Its weakness: pointers are correlated, so a
  weight vector with a periodic pattern aligned to the spacing can be resampled
  unevenly; particle order here is random enough that this does not arise.
* ``stratified_resample``: one uniform draw per stratum [j/P, (j+1)/P). A count
  differs from P w by less than 2, and independent pointers avoid the periodic
  artefact; slightly more variance than systematic. Prefer it when particle order may
  be structured (e.g. particles laid on a grid).
* Avoid plain multinomial resampling (P independent draws, np.random.choice): it adds
  the most Monte-Carlo noise (count variance P w (1 - w)), losing diversity for no
  gain, and costs O(P log P).

Resample only when the effective sample size falls below a fraction of P (see
``effective_sample_size``): resampling every step throws away information.
"""
from __future__ import annotations

import numpy as np


def _normalised_cumsum(weights) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.ndim not in (1, 2) or w.shape[-1] == 0:
        raise ValueError("weights must have shape (P,) or (R, P) with P > 0")
    cdf = np.cumsum(w, axis=-1)
    total = cdf[..., -1:].copy()
    # A nan or inf weight makes its row's total non-finite: two cheap checks suffice.
    if not (np.all(np.isfinite(total)) and np.all(total > 0) and w.min() >= 0):
        raise ValueError("weights must be finite, non-negative, with a positive sum")
    cdf /= total
    cdf[..., -1] = 1.0                     # no pointer may fall past the end by round-off
    return cdf


def _invert_cdf(cdf: np.ndarray, pointers: np.ndarray) -> np.ndarray:
    """Index i with cdf[i-1] <= pointer < cdf[i], row by row, in one searchsorted.

    Row r is shifted by r (its cdf then spans [r, r+1]) so all rows form one sorted
    array; zero-weight particles (flat cdf steps) are never chosen.
    """
    if cdf.ndim == 1:
        return np.searchsorted(cdf, pointers, side="right")
    rows, n = cdf.shape
    offset = np.arange(rows, dtype=float)[:, None]
    flat = (cdf + offset).ravel()
    idx = np.searchsorted(flat, (pointers + offset).ravel(), side="right")
    idx = idx.reshape(rows, -1) - (np.arange(rows) * n)[:, None]
    return np.minimum(idx, n - 1)


def systematic_resample(weights, rng: np.random.Generator) -> np.ndarray:
    """Indices by systematic resampling: pointers (u + j) / P, one u ~ U[0,1) per row.

    Computed from copy counts, not a search: particle i is hit by the pointers j
    with P cdf[i-1] - u <= j < P cdf[i] - u, i.e. ceil(P cdf[i] - u) - ceil(P cdf[i-1]
    - u) of them; np.repeat then lays out the sorted indices in O(P).
    """
    cdf = _normalised_cumsum(weights)
    n = cdf.shape[-1]
    rows = cdf.reshape(-1, n)
    u = rng.random((rows.shape[0], 1))
    edges = np.ceil(rows * n - u)                 # pointers below each cdf step
    edges[:, -1] = n                              # cdf[-1] = 1 exactly: all n pointers
    counts = np.diff(edges, axis=1, prepend=0.0).astype(np.intp)
    idx = np.repeat(np.tile(np.arange(n), rows.shape[0]), counts.ravel())
    return idx.reshape(cdf.shape)


def stratified_resample(weights, rng: np.random.Generator) -> np.ndarray:
    """Indices by stratified resampling: pointers (u_j + j) / P, u_j ~ U[0,1) each."""
    cdf = _normalised_cumsum(weights)
    n = cdf.shape[-1]
    return _invert_cdf(cdf, (rng.random(cdf.shape) + np.arange(n)) / n)


def effective_sample_size(weights) -> np.ndarray | float:
    """ESS = (sum w)^2 / sum w^2 (= 1 / sum w^2 for normalised weights), per row.

    Ranges from 1 (one particle holds all the weight) to P (uniform weights).
    """
    w = np.asarray(weights, dtype=float)
    ess = w.sum(axis=-1) ** 2 / np.sum(w * w, axis=-1)
    return float(ess) if ess.ndim == 0 else ess
