"""The one compilation decorator of the compiled core.

Every kernel of :mod:`visforce.core` is compiled by :data:`jit` (Numba ``njit``, cached on disk,
no GIL, NumPy error semantics: a division by zero gives inf/NaN, never an exception, so that a
diverging run ends with a status rather than a traceback) *without* Numba's reference-counted
runtime (``_nrt=False``). The kernels allocate nothing - every output and work array is passed in
(the Model/Data split) - so they need no runtime, and without it the many array fields of a
model or data namedtuple cost no reference counting: measured on the 2-core development
machine, one period of the law went from ~6 us to ~0.6 us. The price: a kernel cannot allocate
or copy with ``a[:] = b`` (use :func:`visforce.core.linalg.copyto`); Numba refuses such code
at compile time ("NRT required but not enabled"). ``NUMBA_DISABLE_JIT=1`` in the
environment runs the very same functions as plain Python: the readable path for debugging
(set it before ``visforce`` is imported).
"""

from __future__ import annotations

import numba as nb

#: the decorator of every compiled kernel
jit = nb.njit(cache=True, nogil=True, error_model="numpy", _nrt=False)

#: the same, inlined into its callers at compile time (small helpers on the hot path)
jit_inline = nb.njit(cache=True, nogil=True, error_model="numpy", inline="always", _nrt=False)


def entry(kernel, args: tuple):
    """The compiled entry point of ``kernel`` for exactly the types of ``args``.

    Calling it skips the dispatcher's type resolution, which for the model and data namedtuples
    costs microseconds a call (~2.5 us for the plant's, ~6 us for the law's, measured on the
    2-core development machine); the caller guarantees the argument types never change (the
    public one-call objects :class:`~visforce.fast.FastController` and
    :class:`~visforce.fast.FastPlant` hold their arrays). Under ``NUMBA_DISABLE_JIT=1`` the
    kernel is a plain function and is returned as it is.
    """
    compile_ = getattr(kernel, "compile", None)
    if compile_ is None:
        return kernel
    return compile_(tuple(nb.typeof(a) for a in args))
