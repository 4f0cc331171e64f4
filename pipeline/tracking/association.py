"""Data association: which detection belongs to which track (paper: GNN with eq. 6 gating).

Costs come from a pluggable distance (like norfair's `get_distance_by_name`): a `Distance`,
chosen once by name (TrackerConfig.distance), turns the tracks' predicted measurements and the
observations into an (N tracks, M observations) cost matrix and says what a pair right on the
gate costs (the price of leaving a track unmatched). Gates:

    pixel gate (paper eq. 6):  sqrt(min(|du|, W - |du|)^2 + dv^2) <= gate_px      (neck to neck,
                               ankle to ankle when a neck is missing)
    Mahalanobis gate:          d^2 = y^T S^-1 y <= gate_mahalanobis2,  y wrapped on u

`assign_gnn` is the globally optimal assignment (Hungarian, scipy.optimize.linear_sum_assignment);
`assign_greedy` takes the cheapest pair first, as the reference code did (ASSIGNERS, by
TrackerConfig.association; both take (cost, allowed, miss_cost)).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable, Mapping

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..wrap import pixel_distance
from .ukf import IS_U, MeasurementPrediction, wrap_residual

# Cost of a forbidden pair: larger than any gated cost, finite so the solver stays well posed.
FORBIDDEN = 1e9


@dataclass
class Observations:
    """M observations: z (M, 4) [neck_u, neck_v, ankle_u, ankle_v], NaN where a part is not seen
    (z is not changed after construction: which parts are seen is computed once)."""

    z: np.ndarray

    @cached_property
    def has_neck(self) -> np.ndarray:
        return np.isfinite(self.z[:, 0])

    @cached_property
    def has_ankle(self) -> np.ndarray:
        return np.isfinite(self.z[:, 2])

    @cached_property
    def patterns(self) -> dict[tuple[int, ...], list[int]]:
        """The observed parts (dims_of) -> the observations with exactly those, in order."""
        out: dict[tuple[int, ...], list[int]] = {}
        for j, (n, a) in enumerate(zip(self.has_neck.tolist(), self.has_ankle.tolist())):
            out.setdefault(dims_of(n, a), []).append(j)
        return out

    def __len__(self) -> int:
        return self.z.shape[0]


def dims_of(has_neck: bool, has_ankle: bool) -> tuple[int, ...]:
    return (0, 1) * bool(has_neck) + (2, 3) * bool(has_ankle)


def mahalanobis2(pred: MeasurementPrediction, obs: Observations, period: float | None) -> np.ndarray:
    """d^2_ij = y_ij^T S_i^-1 y_ij on the parts observation j has (wrapped innovation)."""
    N, M = pred.z.shape[0], len(obs)
    out = np.full((N, M), np.inf)
    if N == 0 or M == 0:
        return out
    for dims, cols in obs.patterns.items():
        if not dims:
            continue
        idx = list(dims)
        Sinv = np.linalg.inv(pred.S[:, idx][:, :, idx])  # (N, d, d)
        y = wrap_residual(obs.z[cols][:, idx][None, :, :], pred.z[:, idx][:, None, :], IS_U[idx], period)
        out[:, cols] = np.einsum("nmi,nij,nmj->nm", y, Sinv, y)
    return out


def neg_log_likelihood(pred: MeasurementPrediction, obs: Observations, period: float | None,
                       d2: np.ndarray | None = None) -> np.ndarray:
    """d^2 + ln det S (twice the Gaussian -log-likelihood up to a constant): the reference code's cost.
    d2: the Mahalanobis matrix when already computed."""
    d2 = mahalanobis2(pred, obs, period) if d2 is None else d2
    if d2.size == 0:
        return d2
    out = d2.copy()
    for j in range(len(obs)):
        idx = list(dims_of(obs.has_neck[j], obs.has_ankle[j]))
        if idx:
            out[:, j] += np.linalg.slogdet(pred.S[:, idx][:, :, idx])[1]
    return out


def pixel_distance_matrix(pred: MeasurementPrediction, obs: Observations, period: float | None) -> np.ndarray:
    """Paper eq. 6 between predicted and observed neck (ankle when the neck is missing)."""
    N, M = pred.z.shape[0], len(obs)
    out = np.full((N, M), np.inf)
    if N == 0 or M == 0:
        return out
    use_ankle = ~obs.has_neck & obs.has_ankle
    cols = np.where(use_ankle, 2, 0)
    zo = np.stack([obs.z[np.arange(M), cols], obs.z[np.arange(M), cols + 1]], axis=1)  # (M, 2)
    zp = np.stack([pred.z[:, cols], pred.z[:, cols + 1]], axis=-1)  # (N, M, 2)
    d = pixel_distance(zp, zo[None], period)
    d[:, ~(obs.has_neck | obs.has_ankle)] = np.inf
    return d


@dataclass(frozen=True)
class Distance:
    """An association cost: `cost(pred, obs, period, d2, dpx)` -> (N, M) from the Mahalanobis and
    pixel matrices (both always computed for the gates), and `gate_cost(pred, gate_px,
    gate_mahalanobis2)` -> the cost of a pair right on the gate, per track or one for all."""

    name: str
    cost: Callable[[MeasurementPrediction, Observations, float | None, np.ndarray, np.ndarray], np.ndarray]
    gate_cost: Callable[[MeasurementPrediction, float, float], float | np.ndarray]


DISTANCES: Mapping[str, Distance] = {
    "mahalanobis": Distance("mahalanobis", lambda pred, obs, period, d2, dpx: d2, lambda pred, gate_px, gate_m2: gate_m2),
    "nll": Distance("nll", lambda pred, obs, period, d2, dpx: neg_log_likelihood(pred, obs, period, d2),
                    lambda pred, gate_px, gate_m2: gate_m2 + np.linalg.slogdet(pred.S)[1]),
    "pixel": Distance("pixel", lambda pred, obs, period, d2, dpx: dpx, lambda pred, gate_px, gate_m2: gate_px),
}


def gated_costs(pred: MeasurementPrediction, obs: Observations, period: float | None, *,
                distance: Distance = DISTANCES["mahalanobis"], gate_px: float, gate_mahalanobis2: float):
    """(cost, allowed, d2): the distance's cost, the pairs inside both gates, and Mahalanobis d^2."""
    d2 = mahalanobis2(pred, obs, period)
    dpx = pixel_distance_matrix(pred, obs, period)
    allowed = (dpx <= gate_px) & (d2 <= gate_mahalanobis2)
    return distance.cost(pred, obs, period, d2, dpx), allowed, d2


def assign_gnn(cost: np.ndarray, allowed: np.ndarray, miss_cost=None) -> list[tuple[int, int]]:
    """Global nearest neighbour: the assignment of minimum total cost, leaving a track unmatched
    at miss_cost (per track, default: the largest allowed cost + 1).

    Each track row also gets its own "missed" column, so the solver weighs cost_ij against
    leaving track i without a detection; without it, a square problem would be forced to pair
    every track and would prefer two poor pairs over one good pair and a miss.
    """
    N, M = cost.shape
    if cost.size == 0 or not allowed.any():
        return []
    if miss_cost is None:
        miss_cost = float(np.max(cost[allowed])) + 1.0
    miss = np.broadcast_to(np.asarray(miss_cost, dtype=float), (N,))
    aug = np.full((N, M + N), FORBIDDEN)
    aug[:, :M] = np.where(allowed, cost, FORBIDDEN)
    aug[np.arange(N), M + np.arange(N)] = miss
    rows, cols = linear_sum_assignment(aug)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if j < M and allowed[i, j]]


def assign_greedy(cost: np.ndarray, allowed: np.ndarray, miss_cost=None) -> list[tuple[int, int]]:
    """Cheapest allowed pair first, then the next among the free rows and columns (reference code);
    a track is left unmatched only when no allowed pair is left for it (miss_cost plays no part)."""
    if cost.size == 0 or not allowed.any():
        return []
    ii, jj = np.nonzero(allowed)
    order = np.argsort(cost[ii, jj], kind="stable")
    used_i, used_j, out = set(), set(), []
    for k in order:
        i, j = int(ii[k]), int(jj[k])
        if i not in used_i and j not in used_j:
            used_i.add(i)
            used_j.add(j)
            out.append((i, j))
    return out


ASSIGNERS: Mapping[str, Callable] = {"gnn": assign_gnn, "greedy": assign_greedy}
