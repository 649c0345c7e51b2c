"""Stone Soup adapter: run Stone Soup's predictors and updaters in the benchmark.

Optional extra: ``pip install 'auv_gym[stonesoup]'`` (Stone Soup 1.9.1). Stone Soup
(https://stonesoup.readthedocs.io) is the tracking community's framework; here it serves as
a peer: its filters run on the same truth runs and readings through the same
:class:`~auv_gym.estimators.base.Estimator` interface, so their rows are scored like the
project's own.

:class:`PaperTransitionModel` is a Stone Soup ``GaussianTransitionModel`` of eq. 2/3: the
noise-free flow over the interval by RK4 (:func:`~auv_gym.estimators.ukf.drift_rk4`) and
the process noise Q of the SDE linearized at the prior mean (Van Loan,
:func:`~auv_gym.estimators.ukf.process_noise`). Readings use Stone Soup's
``LinearGaussian`` measurement model (mapping = the sensor's state indices, noise = its R).
:class:`StoneSoupFilter` wraps any predictor/updater pair built from those models; the
default is Stone Soup's ``UnscentedKalmanPredictor``/``UnscentedKalmanUpdater`` with the
project's sigma-point parameters (α = 1, β = 2, κ = 0).
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, jacobian
from auv_gym.estimators.base import Estimator
from auv_gym.estimators.ukf import drift_rk4, process_noise
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor

_EPOCH = _dt.datetime(2000, 1, 1)


def _require() -> Any:
    try:
        import stonesoup  # noqa: F401
    except ImportError:
        raise ValueError("the Stone Soup adapter needs the optional extra: "
                         "pip install 'auv_gym[stonesoup]' (stonesoup==1.9.1)") from None
    import stonesoup as ss

    return ss


def _timestamp(t: float) -> _dt.datetime:
    return _EPOCH + _dt.timedelta(microseconds=round(t * 1e6))


def make_transition_model(params: VehicleParams, Qc: Array, tau: Array,
                          max_step: float = 0.02) -> Any:
    """A Stone Soup transition model of eq. 2/3 (module docstring)."""
    _require()
    from stonesoup.base import Property
    from stonesoup.models.transition.nonlinear import GaussianTransitionModel
    from stonesoup.types.array import CovarianceMatrix, StateVectors

    class PaperTransitionModel(GaussianTransitionModel):
        """The paper's vehicle: RK4 flow of a(x, tau), Van Loan Q at the prior mean."""

        linearization: Any = Property(default=None, doc="mean Q is linearized at")

        @property
        def ndim_state(self) -> int:
            return STATE_DIM

        def function(self, state, noise=False, **kwargs):  # type: ignore[no-untyped-def]
            dt = kwargs["time_interval"].total_seconds()
            sv = np.asarray(state.state_vector, dtype=np.float64)
            out = drift_rk4(sv.T, tau, params, dt, max_step).T
            if isinstance(noise, bool) or noise is None:
                noise = self.rvs(num_samples=sv.shape[1], **kwargs) if noise else 0
            return StateVectors(out) + noise

        def covar(self, time_interval, **kwargs):  # type: ignore[no-untyped-def]
            x = np.zeros(STATE_DIM) if self.linearization is None else self.linearization
            return CovarianceMatrix(process_noise(jacobian(x, params), Qc,
                                                  time_interval.total_seconds()))

    return PaperTransitionModel()


def ukf_pair(transition_model: Any) -> tuple[Any, Callable[[Any], Any]]:
    """Stone Soup's UKF predictor and an updater factory (per measurement model)."""
    from stonesoup.predictor.kalman import UnscentedKalmanPredictor
    from stonesoup.updater.kalman import UnscentedKalmanUpdater

    pred = UnscentedKalmanPredictor(transition_model, alpha=1.0, beta=2.0, kappa=0.0)
    return pred, lambda mm: UnscentedKalmanUpdater(mm, alpha=1.0, beta=2.0, kappa=0.0)


class StoneSoupFilter(Estimator):
    """A Stone Soup predictor/updater pair as a benchmark estimator.

    Args:
        params, noise, tau: the model.
        pair: ``pair(transition_model) -> (predictor, updater_factory)`` where
            ``updater_factory(measurement_model)`` returns an updater (default
            :func:`ukf_pair`: Stone Soup's UKF).
        max_step: RK4 substep of the flow, s.
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 pair: Callable[[Any], tuple[Any, Callable[[Any], Any]]] = ukf_pair,
                 max_step: float = 0.02, name: str = "stonesoup-ukf") -> None:
        super().__init__(params, noise, tau)
        _require()
        self.model = make_transition_model(params, self.Qc, self.tau, max_step)
        self.predictor, self._updater_for = pair(self.model)
        self._updaters: dict[Sensor, Any] = {}
        self.name = name
        self.x = np.zeros(STATE_DIM)
        self.P = np.eye(STATE_DIM)

    def _state(self) -> Any:
        from stonesoup.types.state import GaussianState

        return GaussianState(np.asarray(self.x).reshape(-1, 1), np.asarray(self.P),
                             timestamp=_timestamp(self.t))

    def _take(self, st: Any) -> None:
        self.x = np.asarray(st.state_vector, dtype=np.float64).reshape(-1)
        self.P = np.asarray(st.covar, dtype=np.float64)

    def _reset(self, x0: Array, P0: Array) -> None:
        self.x, self.P = x0, P0

    def _predict(self, dt: float) -> None:
        self.model.linearization = np.asarray(self.x).copy()
        prior = self._state()
        self._take(self.predictor.predict(prior, timestamp=_timestamp(self.t + dt)))

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        from stonesoup.models.measurement.linear import LinearGaussian
        from stonesoup.types.detection import Detection
        from stonesoup.types.hypothesis import SingleHypothesis
        from stonesoup.types.prediction import GaussianStatePrediction

        if sensor not in self._updaters:
            mm = LinearGaussian(ndim_state=STATE_DIM, mapping=list(sensor.indices),
                                noise_covar=sensor.R)
            self._updaters[sensor] = (mm, self._updater_for(mm))
        mm, upd = self._updaters[sensor]
        ts = _timestamp(self.t)
        pred = GaussianStatePrediction(np.asarray(self.x).reshape(-1, 1), np.asarray(self.P),
                                       timestamp=ts)
        mp = upd.predict_measurement(pred, measurement_model=mm)
        y = z - np.asarray(mp.state_vector, dtype=np.float64).reshape(-1)
        S = np.asarray(mp.covar, dtype=np.float64)
        det = Detection(z.reshape(-1, 1), timestamp=ts, measurement_model=mm)
        self._take(upd.update(SingleHypothesis(pred, det, measurement_prediction=mp)))
        return y, S
