"""The controller's non-structural belief models, compiled: RBF networks and a known camera.

Sec. III-B of the paper (eqs. 57 and 59) replaces what cannot be written as a regressor times
parameters - the image Jacobian of a camera whose depth varies and the constraint term
``J_m^T (d - d_hat)`` of a curved surface - by Gaussian RBF networks, linear in their weights:

- image Jacobian: ``J_hat[i, j](q) = sum_u w[(i n + j) N + u] phi_u(q)``, so that
  ``J_hat qd = Y_ki(q, qd) w`` with ``Y_ki[i, i n N + j N + u] = qd_j phi_u(q)`` (2 x 2 n N);
- normal error: ``J_m^T (d - d_hat) ~ Y_md(q) w`` with ``Y_md[i, i N + u] = phi_u(q)`` (n x n N);
- ``phi_u(q) = exp(-|q - c_u|^2 / width^2)``, its rate ``-2 phi_u (q - c_u).qd / width^2``.

The known-camera model (the best-case baselines' belief when the camera is tilted) is
``J_hat(q) = J_I(h(q; l)) J_m(q; l)``, with no parameters, its rate a central difference.

These kernels are the one home of that mathematics: the last four functions dispatch on the
law's model kind codes (structural, RBF, camera) for
:func:`visforce.core.law_planar.law_step` (at the q whose angle cache the law holds in
``data.cp``, ``data.sp``), and the Python classes of :mod:`visforce.estimators` (used to fit
initial weights and by the analysis) wrap the others. The structural models of Sec. IV live in
:mod:`visforce.core.planar`.
"""

from __future__ import annotations

import math

from visforce.core import planar
from visforce.core.camera import image_jacobian
from visforce.core.jit import jit, jit_inline
from visforce.core.law_model import IMAGE_RBF, IMAGE_STRUCTURAL, NORMAL_STRUCTURAL


# --------------------------------------------------------------------------- RBF networks
@jit
def rbf_phi(centres, width, q, phi):
    """Activations ``phi`` (N,) out of the units with ``centres`` (N, n) rad at q (n,) rad."""
    w2 = width * width
    for u in range(centres.shape[0]):
        d2 = 0.0
        for j in range(centres.shape[1]):
            dd = q[j] - centres[u, j]
            d2 += dd * dd
        phi[u] = math.exp(-d2 / w2)


@jit
def rbf_phi_rate(centres, width, q, qd, phi, rate):
    """Activations ``phi`` (N,) and their time derivative along qd, ``rate`` (N,) 1/s, out."""
    w2 = width * width
    for u in range(centres.shape[0]):
        d2 = 0.0
        dq = 0.0
        for j in range(centres.shape[1]):
            dd = q[j] - centres[u, j]
            d2 += dd * dd
            dq += dd * qd[j]
        p = math.exp(-d2 / w2)
        phi[u] = p
        rate[u] = p * (-2.0 / w2) * dq


@jit_inline
def _weights_times(th, basis, J):
    """``J[i, j] = sum_u th[(i n + j) N + u] basis[u]`` for J (2, n)."""
    n = J.shape[1]
    N = basis.shape[0]
    for i in range(2):
        for j in range(n):
            acc = 0.0
            for u in range(N):
                acc += th[(i * n + j) * N + u] * basis[u]
            J[i, j] = acc


@jit
def rbf_image_jac(centres, width, th, q, J, phi):
    """RBF J_hat(q; w) : (2, n) px/rad out (``phi`` (N,) scratch)."""
    rbf_phi(centres, width, q, phi)
    _weights_times(th, phi, J)


@jit
def rbf_image_jac_dot(centres, width, th, q, qd, Jd, phi, rate):
    """d J_hat / dt along qd at fixed weights : (2, n) px/(rad s) out (``phi``, ``rate``
    scratch)."""
    rbf_phi_rate(centres, width, q, qd, phi, rate)
    _weights_times(th, rate, Jd)


@jit
def rbf_image_regressor(centres, width, q, qd, Y, phi):
    """Y_ki(q, qd) : (2, 2 n N) out with ``Y_ki w = J_hat(q; w) qd`` (``phi`` scratch)."""
    rbf_phi(centres, width, q, phi)
    N = centres.shape[0]
    n = q.shape[0]
    Y[:, :] = 0.0
    for j in range(n):
        for u in range(N):
            b = qd[j] * phi[u]
            Y[0, j * N + u] = b
            Y[1, n * N + j * N + u] = b


@jit
def rbf_normal_regressor(centres, width, q, Y, phi):
    """Y_md(q) : (n, n N) out, ``Y_md[i, i N + u] = phi_u(q)`` (``phi`` scratch)."""
    rbf_phi(centres, width, q, phi)
    N = centres.shape[0]
    Y[:, :] = 0.0
    for i in range(q.shape[0]):
        for u in range(N):
            Y[i, i * N + u] = phi[u]


# --------------------------------------------------------------------------- known camera
@jit
def camera_model_jac(cam, l, q, J, r, JI, Jm):
    """``J_hat(q) = J_I(h(q; l)) J_m(q; l)`` : (2, n) px/rad out, for the camera ``cam`` (10,)
    and link lengths l (n,) m believed (``r`` (2,), ``JI`` (2, 2), ``Jm`` (2, n) scratch)."""
    planar.fk(l, q, r)
    image_jacobian(cam, r, JI)
    planar.jac(l, q, Jm)
    for i in range(2):
        for j in range(q.shape[0]):
            J[i, j] = JI[i, 0] * Jm[0, j] + JI[i, 1] * Jm[1, j]


@jit
def camera_model_jac_dot(cam, l, q, qd, Jd, qq, J1, J2, r, JI, Jm):
    """d J_hat / dt along qd : (2, n) out, by a central difference, h = 1e-6 / |qd| (error
    ~1e-10); ``qq`` (n,), ``J1``, ``J2`` (2, n) and the scratch of :func:`camera_model_jac`."""
    n = q.shape[0]
    nrm = 0.0
    for j in range(n):
        nrm += qd[j] * qd[j]
    nrm = math.sqrt(nrm)
    if nrm == 0.0:
        Jd[:, :] = 0.0
        return
    h = 1e-6 / nrm
    for j in range(n):
        qq[j] = q[j] + h * qd[j]
    camera_model_jac(cam, l, qq, J1, r, JI, Jm)
    for j in range(n):
        qq[j] = q[j] - h * qd[j]
    camera_model_jac(cam, l, qq, J2, r, JI, Jm)
    for i in range(2):
        for j in range(n):
            Jd[i, j] = (J1[i, j] - J2[i, j]) / (2.0 * h)


# --------------------------------------------------------------------------- the law's dispatch
@jit_inline
def image_jac(model, data, q, th, J):
    """J_hat(q; th) : (2, n) px/rad of the controller's image model (linear in th)."""
    k = model.image_kind
    if k == IMAGE_STRUCTURAL:
        planar.image_jac_c(data.cp, data.sp, th, J)
    elif k == IMAGE_RBF:
        rbf_image_jac(model.img_centres, model.img_width, th, q, J, data.phi_i)
    else:
        camera_model_jac(model.cam, model.cam_l, q, J, data.r2, data.cJI, data.cJm)


@jit_inline
def image_jac_dot(model, data, q, qd, th, Jd):
    """d J_hat / dt along qd at fixed th : (2, n) px/(rad s)."""
    k = model.image_kind
    if k == IMAGE_STRUCTURAL:
        planar.image_jac_dot_c(data.cp, data.sp, qd, th, Jd)
    elif k == IMAGE_RBF:
        rbf_image_jac_dot(
            model.img_centres, model.img_width, th, q, qd, Jd, data.phi_i, data.rate_i
        )
    else:
        camera_model_jac_dot(model.cam, model.cam_l, q, qd, Jd, data.vn2, data.cJ,
                                    data.cJ2, data.r2, data.cJI, data.cJm)  # fmt: skip


@jit_inline
def image_regressor(model, data, q, qd, Y):
    """Y_ki(q, qd) : (2, p_ki) with ``Y_ki th = J_hat(q; th) qd`` (15); empty for the camera."""
    k = model.image_kind
    if k == IMAGE_STRUCTURAL:
        planar.Y_ki_c(data.cp, data.sp, qd, Y)
    elif k == IMAGE_RBF:
        rbf_image_regressor(model.img_centres, model.img_width, q, qd, Y, data.phi_i)


@jit_inline
def normal_regressor(model, data, q, Y):
    """Y_md(q) : (n, p_md) with ``Y_md th_md ~ J_m^T (d - d_hat)`` (18)."""
    if model.normal_kind == NORMAL_STRUCTURAL:
        planar.Y_md_c(data.cp, data.sp, Y)
    else:
        rbf_normal_regressor(model.nrm_centres, model.nrm_width, q, Y, data.phi_n)
