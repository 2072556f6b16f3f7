"""The compiled closed loop and the public fast objects for a user's own loop.

:func:`simulate_fast` runs the whole closed loop - plant, sensors, the paper's law, logging -
as one compiled function over the kernels of :mod:`visforce.core` (the same kernels the Python
loop :func:`visforce.simulate.simulate` calls one by one, so the two engines compute the same
mathematics; the tests hold their logs equal). Noise is drawn by the same
``numpy.random.Generator`` in the same order before the loop, and the reference path is sampled
at every control instant before the loop (vectorised), so any path works. The baselines are other
laws and run in the Python loop only (:func:`supported` says why).

The loop runs in chunks of :data:`~visforce.fast.loop.CHUNK_S` simulated seconds, its state
carried between the compiled calls, so that a run reports progress and can be interrupted
(Ctrl-C: status ``"interrupted"``, the rows done kept) whatever its length, with a log
bit-identical to one call.

:class:`FastController` (one compiled call of the law per sample) and
:class:`~visforce.fast.FastPlant` (one compiled call of the plant per period) are the two
halves of the loop for a user's own code.
"""

from visforce.fast.controller import FastController
from visforce.fast.loop import CHUNK_S, STATUS, simulate_fast
from visforce.fast.params import controller_unsupported, supported
from visforce.fast.plant import FastPlant

__all__ = [
    "CHUNK_S",
    "STATUS",
    "FastController",
    "FastPlant",
    "controller_unsupported",
    "simulate_fast",
    "supported",
]
