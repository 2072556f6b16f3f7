"""The angle cache of the planar kernels: cos and sin of the absolute link angles.

``phi_j = q_1 + ... + q_j``. A caller that evaluates several kernels at one q (the law, the plant)
fills the cache once with :func:`angles` and calls the ``*_c`` kernels of
:mod:`visforce.core.planar` and :mod:`visforce.core.planar_dynamics`; the plain kernels take q and
make their own trigonometric calls through the same :func:`_trig`.
"""

from __future__ import annotations

import math

from visforce.core.jit import jit, jit_inline


@jit_inline
def _trig(j, q, cp, sp, cached, phi):
    """(cos phi_j, sin phi_j, phi_j): from the cache ``cp``, ``sp`` (n,) of :func:`angles`, or
    computed from the running sum ``phi`` of q (the kernels' two ways of getting an angle)."""
    if cached:
        return cp[j], sp[j], phi
    phi += q[j]
    return math.cos(phi), math.sin(phi), phi


@jit
def angles(q, cp, sp):
    """``cp[j] = cos phi_j``, ``sp[j] = sin phi_j`` (n,) out, the absolute angles
    ``phi_j = q_1 + ... + q_j``: the cache the ``*_c`` kernels read, so that a caller evaluating
    several of them at one q (the law) makes 2n trigonometric calls instead of 2n per kernel."""
    phi = 0.0
    for j in range(q.shape[0]):
        phi += q[j]
        cp[j] = math.cos(phi)
        sp[j] = math.sin(phi)
