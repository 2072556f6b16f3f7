"""The compiled core: each concept of the simulated cell and of the paper's law written once,
n-generic, as Numba kernels over a Model/Data split.

A *model* is an immutable :func:`collections.namedtuple` of arrays, floats and integer kind codes
(what a robot, surface, camera or law *is*); a *data* object is a namedtuple of preallocated
workspace and state arrays (what it is *doing*). Kernels take ``(model, data, inputs..., out)``,
write in place and allocate nothing on the hot path, so that the compiled closed loop
(:mod:`visforce.fast`), the Python loop (:mod:`visforce.simulate`), the public
:class:`~visforce.fast.FastController` and :class:`~visforce.fast.FastPlant`, and the
readable classes (:class:`~visforce.control.cheah2010.Cheah2010Controller`,
:class:`~visforce.plant.ConstrainedPlant`) all call the same mathematics. With
``NUMBA_DISABLE_JIT=1`` they run as plain Python, for debugging.

Modules
-------
:mod:`~visforce.core.jit`             the compilation decorators and :func:`entry`
:mod:`~visforce.core.linalg`          a copy, a 2x2 inverse, a Cholesky factor and solve
:mod:`~visforce.core.angles`          the angle cache (cos, sin of the absolute link angles)
:mod:`~visforce.core.planar`          n-link planar kinematics and the structural regressors of
                                      the belief (Y_f, Y_md, Y_ki, J_hat)
:mod:`~visforce.core.planar_dynamics` the exact dynamic regressor Y_d and M, C qd + g
:mod:`~visforce.core.surface`         planar constraint surfaces Psi(r) by kind code
:mod:`~visforce.core.surface3`        3-D surfaces (plane, sphere, cylinder, sine height field)
:mod:`~visforce.core.camera`          the thin-lens camera with a pose (the planar cell)
:mod:`~visforce.core.camera3`         pinhole and affine cameras in 3-D
:mod:`~visforce.core.sensors`         noise, the image-velocity filter, the image-error low-pass
:mod:`~visforce.core.plant`           the KKT solve (any task dimension), RK4
:mod:`~visforce.core.belief`          the RBF and known-camera belief models
:mod:`~visforce.core.law_model`       the law's Model/Data (:data:`LawModel`, :data:`LawData`)
:mod:`~visforce.core.law`             one period of the paper's law (any n, m, kappa): its stages
:mod:`~visforce.core.law_planar`      the planar belief and :func:`law_step` (one whole period)
:mod:`~visforce.core.law_rotation`    the rotation R of (36)-(38)
:mod:`~visforce.core.law_qrdd`        qr_ddot (24), step 7
:mod:`~visforce.core.neural_dynamics` the RBF dynamics regressor of eq. (57)
"""
