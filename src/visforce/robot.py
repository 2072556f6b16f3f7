"""Planar serial arms: kinematics and rigid-body dynamics (the plant's truth).

An n-link planar arm with revolute joints. Joint angles are relative (q_k is the angle of link k
to link k-1), so the absolute angle of link j is ``phi_j = q_1 + ... + q_j``. Link j has length
``l_j``, mass ``m_j``, its centre of mass at distance ``lc_j`` from its proximal joint and inertia
``I_j`` about that centre. Gravity, when present, acts along -y.

The mass matrix is written as a fixed tensor contracted with ``cos(phi_j - phi_k)``; this gives
M, its partial derivatives, the Christoffel matrix C (so that ``Mdot - 2C`` is skew-symmetric)
and the gravity torque for any n with a handful of array operations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlanarArm:
    """An n-link planar arm.

    Parameters
    ----------
    link_lengths : (n,) m
    link_masses : (n,) kg
    com_fractions : (n,), optional
        Centre of mass of each link as a fraction of its length (default 0.5: uniform links).
    inertias : (n,) kg m^2, optional
        Inertia of each link about its centre of mass (default ``m l^2 / 12``: uniform rods).
    joint_friction : (n,) or (n, n) N m s/rad
        Viscous joint friction B (a vector is a diagonal).
    gravity : float, m/s^2
        Gravitational acceleration along -y (0 for an arm in a horizontal plane).
    """

    link_lengths: Array
    link_masses: Array
    com_fractions: Array | None = None
    inertias: Array | None = None
    joint_friction: Array | float = 0.0
    gravity: float = 0.0
    _W: Array = field(init=False, repr=False, compare=False)
    _Iterm: Array = field(init=False, repr=False, compare=False)
    _G: Array = field(init=False, repr=False, compare=False)
    _B: Array = field(init=False, repr=False, compare=False)
    _tri: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        l = np.asarray(self.link_lengths, dtype=float).reshape(-1)
        m = np.asarray(self.link_masses, dtype=float).reshape(-1)
        n = l.size
        if m.size != n:
            raise ValueError("link_masses must have one entry per link")
        frac = (
            np.full(n, 0.5)
            if self.com_fractions is None
            else np.asarray(self.com_fractions, float).reshape(-1)
        )
        inertia = (
            m * l**2 / 12.0 if self.inertias is None else np.asarray(self.inertias, float).ravel()
        )
        object.__setattr__(self, "link_lengths", l)
        object.__setattr__(self, "link_masses", m)
        object.__setattr__(self, "com_fractions", frac)
        object.__setattr__(self, "inertias", inertia)
        B = np.asarray(self.joint_friction, dtype=float)
        B = np.diag(np.broadcast_to(B, (n,)).copy()) if B.ndim < 2 else B.copy()
        object.__setattr__(self, "_B", B)
        # L[i, j]: lever of segment j in the position of the centre of mass of link i.
        L = np.zeros((n, n))
        for i in range(n):
            L[i, :i] = l[:i]
            L[i, i] = frac[i] * l[i]
        idx = np.arange(n)
        # ind[a, j] = 1 if joint a moves segment j (a <= j)
        ind = (idx[:, None] <= idx[None, :]).astype(float)
        # W[a, b, j, k] = sum_i m_i L[i, j] L[i, k] [a <= j <= i] [b <= k <= i]
        W = np.zeros((n, n, n, n))
        for i in range(n):
            below = (idx <= i).astype(float)
            Li = L[i] * below
            W += m[i] * np.einsum(
                "aj,bk,j,k->abjk", ind * below[None, :], ind * below[None, :], Li, Li
            )
        object.__setattr__(self, "_W", W)
        Iterm = np.zeros((n, n))
        for i in range(n):
            Iterm[: i + 1, : i + 1] += inertia[i]
        object.__setattr__(self, "_Iterm", Iterm)
        # gravity: g_c = g sum_j G[c, j] cos(phi_j), G[c, j] = [c <= j] sum_{i >= j} m_i L[i, j]
        G = ind * (m[:, None] * L).sum(axis=0)[None, :]
        object.__setattr__(self, "_G", G)
        object.__setattr__(self, "_tri", np.tril(np.ones((n, n))))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.link_lengths.size)

    @property
    def joint_friction_matrix(self) -> Array:
        """B : (n, n) N m s/rad."""
        return self._B

    # ------------------------------------------------------------------ kinematics
    def absolute_angles(self, q: ArrayLike) -> Array:
        """phi : (n,) rad, absolute angle of each link, ``phi_j = q_1 + ... + q_j``."""
        return np.cumsum(q)

    def forward_kinematics(self, q: ArrayLike) -> Array:
        """r = h(q) : (2,) m, the end-effector position in the base frame."""
        phi = np.cumsum(q)
        l = self.link_lengths
        return np.array([l @ np.cos(phi), l @ np.sin(phi)])

    def jacobian(self, q: ArrayLike) -> Array:
        """J_m(q) = dh/dq : (2, n) m/rad."""
        phi = np.cumsum(q)
        l = self.link_lengths
        # column k = sum_{j >= k} l_j (-sin phi_j, cos phi_j)
        tx = -l * np.sin(phi)
        ty = l * np.cos(phi)
        return np.vstack([np.cumsum(tx[::-1])[::-1], np.cumsum(ty[::-1])[::-1]])

    def jacobian_dot_qd(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Jdot_m(q, qd) qd : (2,) m/s^2, the velocity-product term of the tool acceleration."""
        phi = np.cumsum(q)
        w = np.cumsum(qd)
        c = self.link_lengths * w * w
        return -np.array([c @ np.cos(phi), c @ np.sin(phi)])

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: ArrayLike) -> Array:
        """M(q) : (n, n) kg m^2, symmetric positive definite."""
        phi = np.cumsum(q)
        cd = np.cos(phi[:, None] - phi[None, :])
        return np.einsum("abjk,jk->ab", self._W, cd) + self._Iterm

    def mass_matrices(self, Q: ArrayLike) -> Array:
        """M(q) at many configurations Q : (N, n) rad -> (N, n, n) (vectorised)."""
        phi = np.cumsum(np.asarray(Q, float), axis=1)
        cd = np.cos(phi[:, :, None] - phi[:, None, :])
        return np.einsum("abjk,Njk->Nab", self._W, cd) + self._Iterm[None]

    def jacobians(self, Q: ArrayLike) -> Array:
        """J_m(q) at many configurations Q : (N, n) rad -> (N, 2, n) (vectorised)."""
        phi = np.cumsum(np.asarray(Q, float), axis=1)
        tx = -self.link_lengths * np.sin(phi)
        ty = self.link_lengths * np.cos(phi)
        sx = np.cumsum(tx[:, ::-1], axis=1)[:, ::-1]
        sy = np.cumsum(ty[:, ::-1], axis=1)[:, ::-1]
        return np.stack([sx, sy], axis=1)

    def mass_matrix_derivatives(self, q: ArrayLike) -> Array:
        """dM/dq : (n, n, n), element [c, a, b] = dM_ab / dq_c."""
        n = self.n
        phi = np.cumsum(q)
        sd = np.sin(phi[:, None] - phi[None, :])
        idx = np.arange(n)
        ind = (idx[:, None] <= idx[None, :]).astype(float)  # [c, j] = c <= j
        # d cos(phi_j - phi_k)/dq_c = -sin(phi_j - phi_k) ([c <= j] - [c <= k])
        dcd = -sd[None, :, :] * (ind[:, :, None] - ind[:, None, :])
        return np.einsum("abjk,cjk->cab", self._W, dcd)

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """C(q, qd) : (n, n), Christoffel form, so that ``Mdot - 2C`` is skew-symmetric.

        ``C[k, j] = sum_i Gamma_ijk qd_i``,
        ``Gamma_ijk = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2``.
        """
        dM = self.mass_matrix_derivatives(q)
        qd = np.asarray(qd, float)
        t1 = np.einsum("ikj,i->kj", dM, qd)
        t2 = np.einsum("jki,i->kj", dM, qd)
        t3 = np.einsum("kij,i->kj", dM, qd)
        return 0.5 * (t1 + t2 - t3)

    def mass_matrix_dot(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Mdot(q, qd) = sum_c dM/dq_c qd_c : (n, n)."""
        phi = np.cumsum(q)
        w = np.cumsum(qd)
        sd = np.sin(phi[:, None] - phi[None, :])
        return np.einsum("abjk,jk->ab", self._W, -sd * (w[:, None] - w[None, :]))

    def coriolis_vector(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """C(q, qd) qd : (n,) N m, computed without forming C.

        Uses ``C qd = Mdot qd - 1/2 d/dq (qd^T M qd)``.
        """
        phi = np.cumsum(q)
        w = np.cumsum(qd)
        sd = np.sin(phi[:, None] - phi[None, :])
        dw = w[:, None] - w[None, :]
        Mdot = np.einsum("abjk,jk->ab", self._W, -sd * dw)
        # d/dq_c (qd^T M qd) = sum_jk P_jk (-sd_jk)([c<=j] - [c<=k]), P_jk = qd^T W[:,:,j,k] qd
        P = np.einsum("a,b,abjk->jk", qd, qd, self._W)
        S = -sd * P
        grad = np.cumsum((S.sum(axis=1) - S.sum(axis=0))[::-1])[::-1]
        return Mdot @ qd - 0.5 * grad

    def gravity_torque(self, q: ArrayLike) -> Array:
        """g(q) : (n,) N m, gravity along -y with magnitude ``self.gravity``."""
        if self.gravity == 0.0:
            return np.zeros(self.n)
        phi = np.cumsum(q)
        return self.gravity * (self._G @ np.cos(phi))

    def potential_energy(self, q: ArrayLike) -> float:
        """U(q) : J, gravitational potential energy (zero at y = 0)."""
        if self.gravity == 0.0:
            return 0.0
        phi = np.cumsum(q)
        # y of centre of mass i = sum_j L[i, j] sin phi_j; U = g sum_i m_i y_ci
        l = self.link_lengths
        m = self.link_masses
        y_joint = np.concatenate([[0.0], np.cumsum(l * np.sin(phi))])[:-1]
        y_c = y_joint + self.com_fractions * l * np.sin(phi)
        return float(self.gravity * (m @ y_c))

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """T = 1/2 qd^T M(q) qd : J."""
        qd = np.asarray(qd, float)
        return float(0.5 * qd @ self.mass_matrix(q) @ qd)

    def inverse_kinematics(self, r: ArrayLike, elbow_up: bool = True) -> Array:
        """Joint angles reaching r for a 2-link arm : (2,) rad.

        ``elbow_up=True`` picks q_2 > 0. Raises ValueError when r is out of reach.
        """
        if self.n != 2:
            raise NotImplementedError("closed-form inverse kinematics is for 2-link arms")
        l1, l2 = self.link_lengths
        x, y = np.asarray(r, float)
        c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if not -1.0 <= c2 <= 1.0:
            raise ValueError(f"point ({x:.4g}, {y:.4g}) m is out of the arm's reach")
        q2 = np.arccos(c2) * (1.0 if elbow_up else -1.0)
        q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        return np.array([q1, q2])

    def dynamic_parameters(self, contact_friction: float = 0.0) -> Array:
        """theta_d : (10,), the true parameter vector of the 2-link regressor ``Y_d``.

        ``(a1, a2, a3, a4, a5, b1, b2, bt l1^2, bt l2^2, bt l1 l2)`` (SPEC section 3), with the
        contact friction bt (N s/m, isotropic). Only the simulator and analysis may call this.
        """
        if self.n != 2:
            raise NotImplementedError("the dynamic regressor is implemented for 2-link arms")
        l1, l2 = self.link_lengths
        m1, m2 = self.link_masses
        lc1, lc2 = self.com_fractions * self.link_lengths
        I1, I2 = self.inertias
        B = self._B
        if abs(B[0, 1]) > 0 or abs(B[1, 0]) > 0:
            raise NotImplementedError("Y_d assumes a diagonal joint friction matrix")
        bt = float(contact_friction)
        return np.array(
            [
                I1 + m1 * lc1**2 + I2 + m2 * (l1**2 + lc2**2),
                I2 + m2 * lc2**2,
                m2 * l1 * lc2,
                m1 * lc1 + m2 * l1,
                m2 * lc2,
                B[0, 0],
                B[1, 1],
                bt * l1**2,
                bt * l2**2,
                bt * l1 * l2,
            ]
        )
