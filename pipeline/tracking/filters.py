"""The tracker's filter backends, chosen once by name (TrackerConfig.backend; like norfair's
FilterFactory, the filter plugs in as an object). Both run the same UKF maths (ukf.py):

- "batched": `BatchedFilters`, numpy over every track at once (the default);
- "filterpy": `FilterpyFilters`, one filterpy UnscentedKalmanFilter per track (the reference the
  tests hold the batched maths to).

A backend keeps each track's state x and covariance P current: `start` when a track is born,
`predict` for every track before association (returning the predicted measurements), `correct`
for the matched (track, observation) pairs.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Protocol

import numpy as np

from ..camera import EquirectCamera
from ..config import TrackerConfig
from .association import Observations, dims_of
from .ground_frame import Pose2D
from .ukf import BatchUKF, FilterpyPersonUKF, MeasurementPrediction

if TYPE_CHECKING:  # pragma: no cover
    from .tracker import TrackState


class FilterBackend(Protocol):
    def start(self, track: "TrackState") -> None: ...

    def predict(self, tracks: list["TrackState"], dt: float, pose: Pose2D) -> MeasurementPrediction: ...

    def correct(self, tracks: list["TrackState"], pred: MeasurementPrediction, matches: list[tuple[int, int]],
                obs: Observations, pose: Pose2D) -> None: ...


class BatchedFilters:
    """Every track in one numpy computation; a correction is one batched solve per pattern of
    observed parts (neck and ankles, neck only, ankles only)."""

    def __init__(self, camera: EquirectCamera, config: TrackerConfig):
        self.ukf = BatchUKF(camera, config)

    def start(self, track: "TrackState") -> None:
        pass

    def predict(self, tracks, dt, pose):
        X = np.array([tr.x for tr in tracks])  # (np.array of equal shapes is np.stack, without its overhead)
        P = np.array([tr.P for tr in tracks])
        if dt > 0:
            X, P = self.ukf.predict(X, P, dt)
        for tr, x, p in zip(tracks, X, P):
            tr.x, tr.P = x, p
        return self.ukf.predict_measurement(X, P, pose)

    def correct(self, tracks, pred, matches, obs, pose):
        groups: dict[tuple[int, ...], list[tuple[int, int]]] = {}
        for i, j in matches:
            groups.setdefault(dims_of(obs.has_neck[j], obs.has_ankle[j]), []).append((i, j))
        for dims, pairs in groups.items():
            ii = [i for i, _ in pairs]
            jj = [j for _, j in pairs]
            X = np.array([tracks[i].x for i in ii])
            P = np.array([tracks[i].P for i in ii])
            z = obs.z[jj][:, list(dims)]
            X, P, d2 = self.ukf.update_many(X, P, pred.z[ii], pred.S[ii], pred.Pxz[ii], z, dims)
            for k, i in enumerate(ii):
                tracks[i].x, tracks[i].P, tracks[i].mahalanobis2 = X[k], P[k], float(d2[k])


class FilterpyFilters:
    """One filterpy UnscentedKalmanFilter per track (`TrackState.filter`), with the wrap hooks."""

    def __init__(self, camera: EquirectCamera, config: TrackerConfig):
        self.camera = camera
        self.config = config

    def start(self, track: "TrackState") -> None:
        track.filter = FilterpyPersonUKF(self.camera, self.config, track.x, track.P)

    def predict(self, tracks, dt, pose):
        zs, Ss = [], []
        for tr in tracks:
            if dt > 0:
                tr.filter.predict(dt)
            tr.x, tr.P = tr.filter.x, tr.filter.P
            z, S = tr.filter.predict_measurement(pose)
            zs.append(z)
            Ss.append(S)
        # no cross covariance: filterpy does its own correction
        return MeasurementPrediction(np.array(zs), np.array(Ss), np.zeros((len(tracks), 5, 4)))

    def correct(self, tracks, pred, matches, obs, pose):
        for i, j in matches:
            zrow = obs.z[j]
            dims = dims_of(np.isfinite(zrow[0]), np.isfinite(zrow[2]))
            tr = tracks[i]
            tr.filter.update(zrow[list(dims)], pose, dims)
            tr.x, tr.P = tr.filter.x.copy(), tr.filter.P.copy()
            tr.mahalanobis2 = None


FILTER_BACKENDS: Mapping[str, type] = {"batched": BatchedFilters, "filterpy": FilterpyFilters}
