"""The constrained plant, any n: the KKT solve of SPEC section 1 and RK4 (the public one-call
period for a user's loop is :class:`visforce.fast.FastPlant`).

Dynamics (9) with the rigid bilateral contact ``Psi(h(q)) = 0``::

    [[M, -D^T], [D, 0]] [qdd; lambda] = [tau - n(q, qd); c(q, qd)]

    n = C(q, qd) qd + g(q) + B qd + J_m^T B_t J_m qd,     D = d^T J_m,  d = grad Psi / |grad Psi|
    c = -(rd^T H rd + grad Psi^T Jdot_m qd + 2 w Psidot + w^2 Psi) / |grad Psi|

(Baumgarte rate w). M and ``C qd + g`` come from :func:`visforce.core.planar.dynamics` at the
arm's true dynamic parameters; B (n, n) and B_t (2, 2) are the plant's full friction matrices.

The (n + 1) system is solved by its Schur complement: with ``M u = tau - n`` and ``M v = D^T``
(one Cholesky factorisation of the positive definite mass matrix, two right-hand sides,
:func:`visforce.core.linalg.chol_factor`), ``lambda = (c - D u) / (D v)`` and
``qdd = u + v lambda``. It is ~3x cheaper than pivoted elimination of the whole (n + 1) system at
n = 2, and the tests hold it to a NumPy solve of the full system at random states. A mass matrix
that is not positive definite gives NaN (qdd and lambda), and ``D v = 0`` (a contact normal
orthogonal to every joint's motion) gives inf/NaN, so a run that reaches either ends with a
status rather than an exception.

Integration: classical RK4 under a held torque (zero-order hold), ``substeps`` steps per period.

Two versions, one mathematics: :func:`prepare`, :func:`solve`, :func:`accel` and the RK4 period
dispatch on ``PlantModel.kind`` (a run-time int: one predictable branch) to the general kernels
above (:data:`GENERAL`, any n) or to their closed form for a 2-link arm (:data:`TWO_LINK`,
:mod:`visforce.core.plant2`: the same terms in scalars, M inverted by its adjugate, the RK4
stages unrolled; the plant of a 10 s planar run ~3.4 ms instead of ~9.1 ms, measured on the
2-core development machine). It is kept for speed only and held to the general kernels in
``tests/test_plant2.py``. :func:`make_plant` picks the closed form for every 2-link arm unless
:data:`FORCE_GENERAL` is set (the test hook that runs a 2-link arm through the general kernels).
"""

from __future__ import annotations

import dataclasses
import math
from collections import namedtuple

import numpy as np

from visforce.core.jit import jit, jit_inline
from visforce.core.linalg import chol_factor, chol_solve
from visforce.core.planar import dynamics, kinematics, true_theta_d
from visforce.core.plant2 import accel2, prepare2, rk4_2, solve2
from visforce.core.surface import surface_eval

#: ``PlantModel.kind``: the general kernels, any n
GENERAL = 0
#: ``PlantModel.kind``: the closed-form 2-link kernels of :mod:`visforce.core.plant2`
TWO_LINK = 2
#: test hook: when True, :func:`make_plant` builds every model with kind GENERAL
FORCE_GENERAL = False

#: lengths (n,) m; theta (p,) true dynamic parameters (A, Pi, mu used); gravity m/s^2;
#: B (n, n) N m s/rad; Bt (2, 2) N s/m; baumgarte 1/s; skind int; spar (2,) surface params;
#: kind int, the kernels that step it (GENERAL or TWO_LINK)
PlantModel = namedtuple(
    "PlantModel", ["lengths", "theta", "gravity", "B", "Bt", "baumgarte", "skind", "spar", "kind"]
)

#: preallocated work arrays of :func:`accel` and :func:`step` (see :func:`make_data`): r (2,),
#: J (2, n), jd (2,) = Jdot qd, g (2,), H (2, 2) of Psi, M (n, n), nv (n,) = n(q, qd),
#: K (n+1, n+1) the Cholesky factor (M^-1 for kind TWO_LINK), b (n+1,) = u, D (n,) = d^T J_m,
#: Dv (n,) = v of the Schur complement, rd (2,) the tool velocity, fr (2,) B_t rd, cd (2,) =
#: (c, D v), cp, sp (n,) cos and sin of the absolute angles; qs (n,), V, A (4, n) the RK4 stages
#: (general kind only); a4 (n,) scratch
PlantData = namedtuple(
    "PlantData",
    [
        "r",
        "J",
        "jd",
        "g",
        "H",
        "M",
        "nv",
        "K",
        "b",
        "D",
        "Dv",
        "rd",
        "fr",
        "cd",
        "cp",
        "sp",
        "qs",
        "V",
        "A",
        "a4",
    ],
)


def make_data(model: PlantModel) -> PlantData:
    """Fresh work arrays for ``model`` (one set per thread that steps the plant)."""
    n = model.lengths.size
    e = np.empty
    return PlantData(
        e(2), e((2, n)), e(2), e(2), e((2, 2)), e((n, n)), e(n), e((n + 1, n + 1)), e(n + 1),
        e(n), e(n), e(2), e(2), e(2), e(n), e(n), e(n), e((4, n)), e((4, n)), e(n),
    )  # fmt: skip


def make_plant(plant, kind: int | None = None) -> tuple[PlantModel, PlantData]:
    """The kernels' model and work arrays of a :class:`visforce.plant.ConstrainedPlant`.

    Parameters
    ----------
    plant : ConstrainedPlant
        Its surface must have a kernel kind (:class:`~visforce.surface.PlaneSurface`,
        :class:`~visforce.surface.SineSurface`).
    kind : int, optional
        GENERAL or TWO_LINK (2 links only); default TWO_LINK for a 2-link arm (GENERAL when
        :data:`FORCE_GENERAL` is set), else GENERAL.

    Returns
    -------
    (PlantModel, PlantData)
    """
    arm = plant.arm
    n = int(arm.n)
    if kind is None:
        kind = TWO_LINK if n == 2 and not FORCE_GENERAL else GENERAL
    if kind not in (GENERAL, TWO_LINK) or (kind == TWO_LINK and n != 2):
        raise ValueError(f"plant kind {kind} is not one for a {n}-link arm")
    f64 = np.float64
    model = PlantModel(
        lengths=np.ascontiguousarray(arm.link_lengths, dtype=f64),
        # only A, Pi and mu are read; the friction entries (which need a diagonal B) are not
        theta=np.ascontiguousarray(
            true_theta_d(dataclasses.replace(arm, joint_friction=0.0), 0.0), dtype=f64
        ),
        gravity=float(arm.gravity),
        B=np.ascontiguousarray(arm.joint_friction_matrix, dtype=f64),
        Bt=np.ascontiguousarray(plant.contact_friction, dtype=f64).reshape(2, 2),
        baumgarte=float(plant.baumgarte),
        skind=int(plant.surface.kind),
        spar=np.ascontiguousarray(plant.surface.params, dtype=f64),
        kind=int(kind),
    )
    return model, make_data(model)


@jit_inline
def contact_prepare(M, nv, J, jd, B, Bt, psi, g, H, w, qd, L, v, D, rd, fr, cd):
    """The torque-independent half of the KKT solve of SPEC section 1, for any arm and task
    dimension m: with :func:`contact_solve`, the one home of the constrained dynamics (the planar
    plant below and the spatial plant of :mod:`visforce.spatial.plant` both call them).

    ``[[M, -D^T], [D, 0]] [qdd; lambda] = [tau - n; c]`` with ``n = nv + B qd + J^T B_t J qd``,
    ``D = d^T J``, ``d = g / |g|`` and ``c = -(rd^T H rd + g^T jd + 2 w Psidot + w^2 Psi) / |g|``
    is solved by its Schur complement: this half factors ``M = L L^T`` and forms ``v = M^-1 D^T``,
    ``cd = (c, D v)``; :func:`contact_solve` then gives ``lambda = (c - D u) / (D v)`` and
    ``qdd = u + v lambda`` with ``u = M^-1 (tau - n)`` for any torque at the same state.

    Parameters
    ----------
    M : (n, n) kg m^2, the mass matrix (read only)
    nv : (n,) N m, ``C(q, qd) qd + g(q)`` in; the full ``n(q, qd)`` (friction added) out
    J : (m, n) m/rad, the tool Jacobian; jd : (m,) m/s^2, ``Jdot qd``
    B : (n, n) N m s/rad joint friction; Bt : (m, m) N s/m contact friction
    psi : float, Psi at the tool; g : (m,) its gradient; H : (m, m) its Hessian
    w : float, 1/s, the Baumgarte rate
    qd : (n,) rad/s
    L : (>= n, >= n), v, D : (>= n,), rd, fr : (m,), cd : (2,) out (work for contact_solve)

    Returns
    -------
    int
        0, or 1 when M is not numerically positive definite (``cd`` is then NaN, so that
        :func:`contact_solve` gives NaN).
    """
    m = J.shape[0]
    n = qd.shape[0]
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += J[i, k] * qd[k]
        rd[i] = acc
    for i in range(m):  # the contact friction force B_t rd
        f = 0.0
        for j in range(m):
            f += Bt[i, j] * rd[j]
        fr[i] = f
    for a in range(n):
        s = nv[a]
        for k in range(n):
            s += B[a, k] * qd[k]
        for i in range(m):
            s += J[i, a] * fr[i]
        nv[a] = s
    gn2 = 0.0
    psid = 0.0
    quad = 0.0
    gjd = 0.0
    for i in range(m):
        gn2 += g[i] * g[i]
        psid += g[i] * rd[i]
        gjd += g[i] * jd[i]
        hr = 0.0
        for j in range(m):
            hr += H[i, j] * rd[j]
        quad += rd[i] * hr
    gn = math.sqrt(gn2)
    for a in range(n):
        Da = 0.0
        for i in range(m):
            Da += g[i] * J[i, a]
        Da /= gn
        D[a] = Da
        v[a] = Da
    if chol_factor(M, L, n) != 0:
        cd[0] = math.nan
        cd[1] = math.nan
        return 1
    chol_solve(L, n, v)
    dv = 0.0
    for a in range(n):
        dv += D[a] * v[a]
    cd[0] = -(quad + gjd + 2.0 * w * psid + w * w * psi) / gn
    cd[1] = dv
    return 0


@jit_inline
def contact_solve(L, nv, D, v, cd, tau, qdd, u):
    """lambda : N (> 0: the surface pushes) and qdd (n,) out under the torque tau (n,) N m, at the
    state :func:`contact_prepare` prepared (``u`` (>= n,) work). NaN when it failed."""
    n = qdd.shape[0]
    for a in range(n):
        u[a] = tau[a] - nv[a]
    chol_solve(L, n, u)
    du = 0.0
    for a in range(n):
        du += D[a] * u[a]
    lam = (cd[0] - du) / cd[1]
    for a in range(n):
        qdd[a] = u[a] + v[a] * lam
    return lam


@jit_inline
def contact_accel(M, nv, J, jd, B, Bt, psi, g, H, w, qd, tau, qdd, L, u, v, D, rd, fr, cd):
    """:func:`contact_prepare` then :func:`contact_solve`: qdd (n,) out and lambda : N."""
    contact_prepare(M, nv, J, jd, B, Bt, psi, g, H, w, qd, L, v, D, rd, fr, cd)
    return contact_solve(L, nv, D, v, cd, tau, qdd, u)


@jit_inline
def prepare(model, data, q, qd):
    """The torque-independent half of the planar plant's KKT solve at (q, qd) into ``data``
    (kinematics, dynamics, the surface, :func:`contact_prepare`); :func:`solve` finishes it
    for a torque (the closed form :func:`~visforce.core.plant2.prepare2` for kind TWO_LINK).
    Returns 0, or 1 when the mass matrix is not positive definite."""
    if model.kind == TWO_LINK:
        return prepare2(model, data, q, qd)
    kinematics(model.lengths, q, qd, data.r, data.J, data.jd, data.cp, data.sp)
    dynamics(model.theta, data.cp, data.sp, qd, model.gravity, data.M, data.nv)
    psi = surface_eval(model.skind, model.spar, data.r, data.g, data.H)
    return contact_prepare(data.M, data.nv, data.J, data.jd, model.B, model.Bt, psi, data.g,
                           data.H, model.baumgarte, qd, data.K, data.Dv, data.D, data.rd,
                           data.fr, data.cd)  # fmt: skip


@jit_inline
def solve(model, data, tau, qdd):
    """lambda : N and qdd (n,) out under tau (n,) N m at the state :func:`prepare` prepared."""
    if model.kind == TWO_LINK:
        return solve2(model, data, tau, qdd)
    return contact_solve(data.K, data.nv, data.D, data.Dv, data.cd, tau, qdd, data.b)


@jit_inline
def accel(model, data, q, qd, tau, qdd):
    """Joint accelerations and contact force of the planar plant (SPEC section 1).

    Parameters
    ----------
    model : PlantModel
    data : PlantData
        Work arrays (overwritten).
    q : (n,) rad
    qd : (n,) rad/s
    tau : (n,) N m
    qdd : (n,) rad/s^2 out

    Returns
    -------
    float
        lambda : N, the contact force along d (> 0: the surface pushes). NaN (and qdd NaN) when
        the mass matrix is not positive definite.
    """
    if model.kind == TWO_LINK:
        return accel2(model, data, q, qd, tau, qdd)
    prepare(model, data, q, qd)
    return solve(model, data, tau, qdd)


@jit
def contact_force(model, data, q, qd, tau):
    """lambda : N, the contact force at (q, qd) under tau (the KKT multiplier; see :func:`accel`).

    Uses ``data.a4`` for the accelerations it discards.
    """
    return accel(model, data, q, qd, tau, data.a4)


@jit_inline
def _rk4(model, data, q, qd, tau, dt, substeps, prepared):
    """Advance (q, qd) in place by dt seconds under the held torque tau.

    Classical RK4, ``substeps`` steps of ``dt / substeps``. With ``prepared`` the caller has
    run :func:`prepare` at (q, qd) (for the contact force under the previous torque) and the
    first stage reuses it (the same numbers, one KKT factorisation fewer a period).

    Parameters
    ----------
    model : PlantModel
    data : PlantData
    q : (n,) rad, in/out
    qd : (n,) rad/s, in/out
    tau : (n,) N m
    dt : float, s
    substeps : int
    """
    if model.kind == TWO_LINK:
        rk4_2(model, data, q, qd, tau, dt, substeps, prepared)
        return
    n = q.shape[0]
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    qs = data.qs
    V = data.V  # the stages' velocities v1 = qd, v2, v3, v4
    A = data.A  # and accelerations a1..a4
    for sub in range(substeps):
        # the four stages in one loop, so that the solve is compiled (inlined) once, not four
        # times: stage s is at (q + c_s V[s-1], qd + c_s A[s-1]), c = (0, h/2, h/2, h)
        for st in range(4):
            if st == 0:
                for i in range(n):
                    qs[i] = q[i]
                    V[0, i] = qd[i]
            else:
                c = h if st == 3 else hh
                for i in range(n):
                    qs[i] = q[i] + c * V[st - 1, i]
                    V[st, i] = qd[i] + c * A[st - 1, i]
            if prepared and sub == 0 and st == 0:  # the state prepare() saw
                solve(model, data, tau, A[0])
            else:
                accel(model, data, qs, V[st], tau, A[st])
        for i in range(n):
            q[i] = q[i] + h6 * (V[0, i] + 2.0 * V[1, i] + 2.0 * V[2, i] + V[3, i])
            qd[i] = qd[i] + h6 * (A[0, i] + 2.0 * A[1, i] + 2.0 * A[2, i] + A[3, i])


@jit
def step(model, data, q, qd, tau, dt, substeps):
    """Advance (q, qd) in place by dt seconds under the held torque tau (RK4, ``substeps`` steps
    of ``dt / substeps``; q (n,) rad, qd (n,) rad/s in/out, tau (n,) N m, dt s)."""
    _rk4(model, data, q, qd, tau, dt, substeps, False)


@jit
def step_prepared(model, data, q, qd, tau, dt, substeps):
    """:func:`step` after :func:`prepare` at (q, qd): the compiled loop's period (the contact
    force under the previous torque came from the same preparation)."""
    _rk4(model, data, q, qd, tau, dt, substeps, True)


@jit
def step_force(model, data, q, qd, tau, dt, substeps, qdd):
    """:func:`step`, then the accelerations ``qdd`` (out) and the returned contact force lambda : N
    at the new state under the same torque: one period of :class:`visforce.fast.FastPlant` in one
    call."""
    step(model, data, q, qd, tau, dt, substeps)
    return accel(model, data, q, qd, tau, qdd)
