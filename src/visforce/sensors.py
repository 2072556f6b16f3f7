"""Sensors: encoders, the camera's image feature, its measured velocity, and the force sensor.

At sample k (SPEC section 1) the encoders read ``q_k, qd_k`` (noise-free), the camera reports the
image of ``h(q_k)`` plus Gaussian noise, and the force sensor reports ``lambda_k`` (computed by the
plant from ``(q_k, qd_k, tau_{k-1})``) plus Gaussian noise, with the same sign convention as the
plant (positive: the surface pushes). The measured image velocity is one of

- ``"filtered"``: the desired velocity plus the backward difference of the measured image *error*
  ``x_meas - x_d``, through a first-order low-pass of cut-off ``fc`` (Hz), discretised by backward
  Euler: ``z_k = z_{k-1} + a (u_k - z_{k-1})``, ``a = dt / (dt + tau)``, ``tau = 1 / (2 pi fc)``;
  ``xdot_meas = xd_d + z``. The desired path is known exactly, so only the error is filtered
  (filtering the image itself would add the filter's lag of the moving reference); this is the
  convention of the independent reference implementation, and it equals filtering the image when
  xd_d is constant, except for the start-up transient;
- ``"difference"``: ``xd_d`` plus the plain backward difference of the error
  ``((x_k - x_d,k) - (x_{k-1} - x_d,k-1)) / dt``;
- ``"true"``: the true image velocity ``J_I(r) J_m(q) qd`` (noise-free; an idealisation).

Optionally (``image_error_cutoff > 0``, off in the paper's scenarios) the measured image error
``x_meas - x_d`` is itself low-passed (first order, backward Euler, started at the first
measurement) and every downstream use takes ``x_d + filtered error`` in place of ``x_meas``, the
image velocity included: the reference's remedy for image noise that the rigid contact turns into
force noise (SPEC section 7). It adds filter dynamics the paper's proof does not cover.

The first sample has no difference: its error rate is taken as 0 (``xdot_meas(0) = xd_d(0)``).
All noise comes from one seeded
``numpy.random.Generator``. The filters themselves are the compiled kernel
:func:`visforce.core.sensors.sensor_step` (their one implementation, shared with the compiled
loop); :meth:`Sensors.measure` draws the noise and calls it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from visforce.camera import Camera
from visforce.control.base import Measurement
from visforce.core.sensors import make_sensors, sensor_step
from visforce.robot import PlanarArm

Array = NDArray[np.float64]

VELOCITY_SOURCES = ("filtered", "difference", "true")


@dataclass
class Sensors:
    """The sensor suite of the simulated cell (it sees the truth; the controller sees its output).

    Parameters
    ----------
    arm : PlanarArm
        The true arm (to image its tool).
    camera : Camera
        The true camera.
    dt : float, s
        Sample period.
    image_sigma : float, px
        Standard deviation of the image noise per coordinate (0: none).
    force_sigma : float, N
        Standard deviation of the force noise (0: none).
    force_bias : float, N
        A constant offset of the force sensor (a fault; 0: none).
    rng : numpy.random.Generator
    image_velocity : {"filtered", "difference", "true"}
    image_velocity_cutoff : float, Hz
    image_error_cutoff : float, Hz
        Low-pass of the measured image error (0: off).
    """

    arm: PlanarArm
    camera: Camera
    dt: float
    image_sigma: float = 0.0
    force_sigma: float = 0.0
    force_bias: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    image_velocity: str = "filtered"
    image_velocity_cutoff: float = 20.0
    image_error_cutoff: float = 0.0

    def __post_init__(self) -> None:
        if self.image_velocity not in VELOCITY_SOURCES:
            raise ValueError(f"image_velocity must be one of {VELOCITY_SOURCES}")
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the filters' history; with a seed, also re-seed the noise.

        Parameters
        ----------
        seed : int, optional
            When given, ``rng`` becomes ``numpy.random.default_rng(seed)``: a setup reset with
            the seed it was built with reruns bit-identically.

        The kernel's parameters are (re)read from the fields here, so a field changed after
        construction takes effect at the next reset.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._model, self._data = make_sensors(self)
        self._a = self._model.a_vel  # the filter coefficients (read by the compiled loop)
        self._a_err = self._model.a_err
        self._img = np.zeros(2)  # this sample's image noise, px

    def true_image(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """The true image position (2,) px and velocity (2,) px/s of the tool."""
        r = self.arm.forward_kinematics(q)
        x = self.camera.project(r)
        xdot = self.camera.jacobian(r) @ (self.arm.jacobian(q) @ qd)
        return x, xdot

    def measure(
        self,
        t: float,
        q: Array,
        qd: Array,
        lam: float,
        x_true: Array,
        xdot_true: Array,
        x_d: Array,
        xd_d: Array,
    ) -> Measurement:
        """One sample: the measurement the controller receives.

        Parameters
        ----------
        t : float, s
        q, qd : (n,) rad, rad/s, the true joint state
        lam : float, N, the true contact force at this sample
        x_true, xdot_true : (2,) px, px/s, the true image position and velocity
        x_d, xd_d : (2,) px, px/s, the desired image position and velocity at this sample
        """
        if self.image_sigma > 0.0:  # the draws in this order: see core.sensors.draw_noise
            self._img[:] = self.image_sigma * self.rng.standard_normal(2)
        f_noise = self.force_sigma * self.rng.standard_normal() if self.force_sigma else 0.0
        x = np.empty(2)
        xdot = np.empty(2)
        lam_m = sensor_step(
            self._model, self._data, x_true, xdot_true, float(lam), x_d, xd_d, self._img,
            f_noise, x, xdot,
        )  # fmt: skip
        return Measurement(t, q.copy(), qd.copy(), x, xdot, float(lam_m))
