"""State estimation of the ``fidelity`` stage: an extended Kalman filter on filterpy.

**State** ``x = (p, v, b, w)`` (4d): position [m], velocity [m/s], accelerometer bias [m/s^2]
and the wind at the drone [m/s]. **Input** the accelerometer reading ``m`` [m/s^2], modelled
as the propulsive (thrust) acceleration plus its bias, so that the drag enters through the
filter's model. This is a modelling simplification, shared by the simulated sensor: a real
accelerometer senses the drag too, and then the prediction would need no drag model and the
wind would not be observable from GPS and accelerometer alone. One prediction per
accelerometer sample (``dt``):

    a   = m - b - k |v - w| (v - w)
    p+  = p + v dt + a dt^2 / 2,     v+ = v + a dt,
    b+  = b,                          w+ = w_mean + phi (w - w_mean),   phi = exp(-dt / T_gust)

with the Jacobian ``F = df/dx`` (``J(r) = k (|r| I + r r^T / |r|)``, ``r = v - w``):

    F = [[I, dt I - dt^2/2 J, -dt^2/2 I, dt^2/2 J],
         [0, I - dt J,         -dt I,     dt J    ],
         [0, 0,                 I,        0       ],
         [0, 0,                 0,        phi I   ]]

and process noise ``Q = G s_a^2 G^T + diag(0, 0, s_b^2 dt, s_g^2 (1 - phi^2))``,
``G = (dt^2/2 I, dt I, 0, 0)``: accelerometer noise, bias random walk and the gust process,
exactly the plant's. **Update** with each GPS fix ``z = p + n``, ``n ~ N(0, R)``; filterpy's
update keeps the covariance in Joseph form ``P = (I - KH) P (I - KH)^T + K R K^T``.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import NDArray

from .point_mass_kernel import ekf_jacobian, ekf_predict_rows, ekf_transition, ekf_update_rows

FloatArray = NDArray[np.float64]


def ekf_model(
    d: int, dt: float, gust_time: float, gust_var: FloatArray, accel_var: float, bias_walk_var: float
) -> tuple[float, FloatArray, FloatArray]:
    """``(phi, Q (4d, 4d), F0 (4d, 4d))``: the gust decay per step, the process noise and the
    drag-free part of the Jacobian (see the module docstring)."""
    phi = math.exp(-dt / gust_time)
    eye = np.eye(d)
    g = np.vstack([0.5 * dt * dt * eye, dt * eye, np.zeros((2 * d, d))])
    q = accel_var * (g @ g.T)
    q[2 * d : 3 * d, 2 * d : 3 * d] += bias_walk_var * dt * eye
    q[3 * d :, 3 * d :] += np.diag(np.asarray(gust_var, dtype=float) * (1.0 - phi**2))
    f = np.eye(4 * d)
    f[:d, d : 2 * d] = dt * eye
    f[:d, 2 * d : 3 * d] = -0.5 * dt * dt * eye
    f[d : 2 * d, 2 * d : 3 * d] = -dt * eye
    f[3 * d :, 3 * d :] = phi * eye
    return phi, q, f


class DroneEKF(ExtendedKalmanFilter):
    """EKF of one drone on filterpy (see the module docstring for the model): the reference that
    :class:`EKFBank`, which the simulation runs, is tested against.

    Parameters
    ----------
    dimension
        d, 2 or 3.
    dt
        Prediction step [s].
    drag
        k [1/m].
    wind_mean
        (d,) [m/s].
    gust_time
        T [s].
    gust_var
        (d,) stationary gust variance per axis [m^2/s^2].
    accel_var
        Accelerometer noise variance per sample [m^2/s^4].
    bias_walk_var
        Bias random-walk intensity squared [m^2/s^5].
    gps_cov
        (d, d) R [m^2].
    x0, P0
        Initial estimate (4d,) and covariance (4d, 4d).
    """

    def __init__(
        self,
        dimension: int,
        dt: float,
        drag: float,
        wind_mean: FloatArray,
        gust_time: float,
        gust_var: FloatArray,
        accel_var: float,
        bias_walk_var: float,
        gps_cov: FloatArray,
        x0: FloatArray,
        P0: FloatArray,
    ) -> None:
        d = dimension
        super().__init__(dim_x=4 * d, dim_z=d)
        self.d = d
        self.dt = dt
        self.k = drag
        self.wind_mean = np.asarray(wind_mean, dtype=float)
        self.phi, self.Q, self._F0 = ekf_model(d, dt, gust_time, gust_var, accel_var, bias_walk_var)
        self.R = np.asarray(gps_cov, dtype=float)
        self.x = np.asarray(x0, dtype=float).copy()
        self.P = np.asarray(P0, dtype=float).copy()
        self._H = np.hstack([np.eye(d), np.zeros((d, 3 * d))])

    def transition(self, x: FloatArray, m: FloatArray) -> FloatArray:
        """``f(x, m)`` of the module docstring (compiled: :func:`.point_mass_kernel.ekf_transition`)."""
        return ekf_transition(x, m, self.d, self.dt, self.k, self.wind_mean, self.phi)

    def jacobian(self, x: FloatArray) -> FloatArray:
        """``F = df/dx`` at ``x`` (compiled: :func:`.point_mass_kernel.ekf_jacobian`)."""
        return ekf_jacobian(x, self._F0, self.d, self.dt, self.k)

    def predict_x(self, u: FloatArray = 0) -> None:  # filterpy hook: the nonlinear prior mean
        self.x = self.transition(self.x, u)

    def predict_accel(self, m: FloatArray) -> None:
        """One prediction with the accelerometer reading ``m`` (d,)."""
        self.F = self.jacobian(self.x)  # at the prior state, before predict_x moves it
        self.predict(u=m)

    def update_gps(self, z: FloatArray) -> None:
        """GPS update ``z = H x + n`` (filterpy's EKF update, Joseph form)."""
        self.update(z, HJacobian=self._h_jacobian, Hx=self._hx)

    def _h_jacobian(self, x: FloatArray) -> FloatArray:
        return self._H

    def _hx(self, x: FloatArray) -> FloatArray:
        return x[: self.d]

    def nees(self, truth: FloatArray, states: NDArray[np.int64] | None = None) -> float:
        """Normalised estimation error squared ``e^T P^-1 e``, ``e = truth - x``, over the
        ``states`` given (all by default; the marginal covariance ``P[states, states]``)."""
        e = truth - self.x
        if states is None:
            return float(e @ np.linalg.solve(self.P, e))
        e = e[states]
        return float(e @ np.linalg.solve(self.P[np.ix_(states, states)], e))


class EKFBank:
    """The filters of all drones of a run in arrays, stepped together by compiled kernels
    (:func:`.point_mass_kernel.ekf_predict_rows`, :func:`.point_mass_kernel.ekf_update_rows`):
    the same model and arithmetic as :class:`DroneEKF`, without its per-call overhead (tested
    equal to it). ``x`` (n, 4d) and ``P`` (n, 4d, 4d); a drone's rows are set by :meth:`start`.
    The parameters are those of :class:`DroneEKF`, shared by all drones."""

    def __init__(
        self,
        n: int,
        dimension: int,
        dt: float,
        drag: float,
        wind_mean: FloatArray,
        gust_time: float,
        gust_var: FloatArray,
        accel_var: float,
        bias_walk_var: float,
        gps_cov: FloatArray,
    ) -> None:
        d = self.d = dimension
        self.dt, self.k = dt, drag
        self.wind_mean = np.asarray(wind_mean, dtype=float)
        self.phi, self.Q, self._F0 = ekf_model(d, dt, gust_time, gust_var, accel_var, bias_walk_var)
        self.R = np.ascontiguousarray(gps_cov, dtype=float)
        self.x = np.zeros((n, 4 * d))
        self.P = np.tile(np.eye(4 * d), (n, 1, 1))

    def start(self, i: int, x0: FloatArray, P0: FloatArray) -> None:
        """Drone ``i``'s filter starts at ``x0`` (4d,) with covariance ``P0`` (4d, 4d)."""
        self.x[i] = x0
        self.P[i] = P0

    def predict(self, rows: NDArray[np.int64], m: FloatArray) -> None:
        """One prediction of drones ``rows`` with their accelerometer readings ``m`` (len(rows), d)."""
        ekf_predict_rows(self.x, self.P, rows, m, self._F0, self.Q, self.d, self.dt, self.k,
                         self.wind_mean, self.phi)

    def update(self, rows: NDArray[np.int64], z: FloatArray) -> None:
        """GPS update of drones ``rows`` with fixes ``z`` (len(rows), d)."""
        ekf_update_rows(self.x, self.P, rows, z, self.R)

    def nees(self, rows: NDArray[np.int64], truth: FloatArray, states: NDArray[np.int64]) -> FloatArray:
        """(len(rows),) ``e^T P^-1 e`` over ``states`` (see :meth:`DroneEKF.nees`), ``truth``
        (len(rows), 4d)."""
        e = (truth - self.x[rows])[:, states]
        cov = self.P[rows][:, states][:, :, states]
        return np.einsum("ij,ij->i", e, np.linalg.solve(cov, e[:, :, None])[:, :, 0])

    def position_std(self, rows: NDArray[np.int64]) -> FloatArray:
        """(len(rows), d) the filters' standard deviations of the position [m]."""
        d = self.d
        return np.sqrt(np.diagonal(self.P[rows], axis1=1, axis2=2)[:, :d])


class RawGpsBank:
    """The EKF ablation, with :class:`EKFBank`'s interface: the last raw fix as the position, the
    plan's velocity as the velocity (set by the controller each period), the mean wind as the
    wind; no covariance. (Differencing 10 Hz fixes of 1 m noise gives velocities off by some
    15 m/s, and the loop runs away.)"""

    def __init__(self, n: int, dimension: int, wind_mean: FloatArray) -> None:
        self.d = dimension
        self.wind_mean = np.asarray(wind_mean, dtype=float)
        self.x = np.zeros((n, 4 * dimension))

    def start(self, i: int, x0: FloatArray, P0: FloatArray | None = None) -> None:
        self.x[i] = x0

    def predict(self, rows: NDArray[np.int64], m: FloatArray) -> None:
        """No estimator, so the accelerometer goes unused."""

    def update(self, rows: NDArray[np.int64], z: FloatArray) -> None:
        self.x[rows, : self.d] = z
