"""The compiled fast path: the whole closed loop (plant, sensors, controller, logging) as
Numba-compiled code, for the paper's 2-link case with structural regressors.

It is a transcription of the readable modules - :class:`~visforce.plant.TwoLinkKernel`,
:class:`~visforce.sensors.Sensors`, :class:`~visforce.control.cheah2010.Cheah2010Controller` and
:func:`~visforce.simulate.simulate` - into scalar code, and the tests hold it to them: the whole
noise-free ``planar`` log agrees to 1e-9 relative. Noise is drawn by the same
``numpy.random.Generator`` in the same order before the loop, so noisy runs agree too. The
reference path is sampled at every control instant before the loop (vectorised), so any path
works. What it does not cover (RBF or camera models, damped least squares, baselines, n != 2)
falls back to the readable loop (:func:`supported` says why).

The loop runs in chunks of :data:`~visforce.fast.loop.CHUNK_S` simulated seconds, its state
carried between the compiled calls, so that a run reports progress and can be interrupted
(Ctrl-C: status ``"interrupted"``, the rows done kept) whatever its length, with a log
bit-identical to one call.

Modules: :mod:`~visforce.fast.kernels` (plant, geometry, one controller period),
:mod:`~visforce.fast.loop` (the chunked loop, :func:`simulate_fast`),
:mod:`~visforce.fast.params` (coverage and argument packing), :mod:`~visforce.fast.controller`
(:class:`FastController`).

Why compiled: measured on the 2-core development machine, the readable loop costs 0.4-0.7 ms per
control step (small-array NumPy dominates) and plain-float Python ~70 us for the plant alone, while
the whole compiled step takes about 1.3 us. Compilation is cached on disk (``cache=True``).
"""

from visforce.fast.controller import FastController
from visforce.fast.kernels import _accel, _rk4, controller_step
from visforce.fast.loop import CHUNK_S, STATUS, simulate_fast
from visforce.fast.params import (
    _camera_tuple,
    _plant_tuple,
    _surface_code,
    controller_params,
    controller_unsupported,
    supported,
)

__all__ = [
    "CHUNK_S",
    "STATUS",
    "FastController",
    "_accel",
    "_camera_tuple",
    "_plant_tuple",
    "_rk4",
    "_surface_code",
    "controller_params",
    "controller_step",
    "controller_unsupported",
    "simulate_fast",
    "supported",
]
