"""The compiled core: each concept of the simulated cell and of the paper's law written once,
n-generic, as Numba kernels over a Model/Data split.

A *model* is an immutable :func:`collections.namedtuple` of arrays, floats and integer kind codes
(what a robot, surface, camera or law *is*); a *data* object is a namedtuple of preallocated
workspace and state arrays (what it is *doing*). Kernels take ``(model, data, inputs..., out)``,
write in place and allocate nothing on the hot path, so that the compiled closed loop
(:mod:`visforce.fast`), the Python loop (:mod:`visforce.simulate`), the public
:class:`~visforce.fast.FastController` and :class:`~visforce.core.plant.FastPlant`, and the
readable classes (:class:`~visforce.control.cheah2010.Cheah2010Controller`,
:class:`~visforce.plant.ConstrainedPlant`) all call the same mathematics. With
``NUMBA_DISABLE_JIT=1`` they run as plain Python, for debugging.

Modules
-------
:mod:`~visforce.core.jit`      the compilation decorator
:mod:`~visforce.core.linalg`   small dense solves and pseudo-inverses
:mod:`~visforce.core.planar`   n-link planar arms: kinematics, the dynamic regressor, the
                               structural regressors of the belief (Y_f, Y_md, Y_ki, J_hat)
:mod:`~visforce.core.surface`  constraint surfaces Psi(r) by kind code
:mod:`~visforce.core.camera`   the thin-lens camera with a pose
:mod:`~visforce.core.plant`    the constrained plant (KKT solve, RK4) and :class:`FastPlant`
:mod:`~visforce.core.law`      one period of the paper's law, :func:`law_step`
:mod:`~visforce.core.law_model` its Model/Data (:data:`LawModel`, :data:`LawData`)
:mod:`~visforce.core.belief`   the RBF and known-camera belief models
"""
