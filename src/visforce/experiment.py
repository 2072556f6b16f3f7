"""From a validated scenario to a run: build the truth and the belief, simulate, analyse.

This is the harness. It is the only place that holds both worlds: it builds the plant, camera and
sensors from the scenario's true sections, and the controller from ``estimates`` and ``gains``
only. Where a belief is set to the truth on request (``estimates.dynamics = "true"``), the harness
computes it here and hands it to the controller explicitly.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visforce.analysis import monitors
from visforce.analysis.metrics import contact_metrics, lyapunov, summarize
from visforce.analysis.monitors import unreachable_time
from visforce.camera import FeatureBehindCamera
from visforce.control.baselines import (
    ArimotoController,
    BaselineGains,
    HybridKnownController,
    ModelBelief,
    NaiveImageController,
)
from visforce.control.cheah2010 import (
    Cheah2010Controller,
    ControllerOptions,
    Gains,
    InitialEstimates,
    as_gain_matrix,
)
from visforce.core.planar import n_theta_d
from visforce.estimators.kinematics import (
    CameraImageJacobian,
    PlanarImageKinematics,
    StructuralImageJacobian,
    StructuralNormalError,
)
from visforce.estimators.rbf import RBFFitError, RBFImageJacobian, RBFNormalError
from visforce.runlog import RunLog
from visforce.scenario import Scenario, revalidate
from visforce.sensors import Sensors
from visforce.setup_faults import SetupFault, not_started
from visforce.simulate import ProgressCallback, simulate
from visforce.task_checks import path_warnings
from visforce.trajectory import ForceProfile, TaskReference
from visforce.world import (  # noqa: F401 (re-exported)
    Setup,
    Truth,
    estimated_camera,
    estimated_surface,
    image_path,
    joint_rest,
    neural_dynamics,
    rbf_network,
    true_arm,
    true_camera,
    true_parameters,
    true_plant,
    true_start_posture,
    true_surface,
)

Array = NDArray[np.float64]

__all__ = [
    "ENGINES", "Setup", "Truth", "build", "estimated_camera", "estimated_surface",
    "fit_rbf_image_jacobian", "image_path", "rbf_network", "run", "true_arm", "true_camera",
    "true_parameters", "true_surface",
]  # fmt: skip


def build(scenario: Scenario) -> Setup:
    """Build plant, sensors, controller and reference from a validated scenario.

    Arms of n links: q0 is the closed-form inverse kinematics (``robot.elbow``) for two links,
    else :func:`~visforce.world.true_start_posture` from ``robot.start_posture``; theta_d has
    ``n_theta_d(n)`` entries; psi's options (``controller.k_psi``, ``q_rest``, and ``q_span``
    from ``robot.joint_limits``, :func:`~visforce.world.joint_rest`) go to the controller.

    Raises
    ------
    SetupFault
        When the scenario cannot be set up (the image path passes behind the camera, the RBF
        fit fails, the start's inverse kinematics does not converge); :func:`run` reports it as
        a status.
    """
    v = scenario.values
    arm = true_arm(v)
    n = arm.n
    plant = true_plant(v, arm)
    cam = true_camera(v)
    dt = 1.0 / v["sim"]["control_rate"]
    noise = v["noise"]
    rng = np.random.default_rng(v["sim"]["seed"])
    sense = dict(
        image_sigma=noise["image_sigma"] if noise["enabled"] else 0.0,
        force_sigma=noise["force_sigma"] if noise["enabled"] else 0.0,
        force_bias=noise["force_bias"],
        rng=rng,
        image_velocity=v["sensors"]["image_velocity"],
        image_velocity_cutoff=v["sensors"]["image_velocity_cutoff"],
        image_error_cutoff=v["sensors"]["image_error_cutoff"],
    )
    if v["sensors"]["features"] == "rendered":  # MuJoCo's camera images, the marker tracked
        from visforce.rendered_sensors import RenderedSensors  # noqa: PLC0415

        sensors = RenderedSensors(
            plant, arm, cam, dt, image_size=v["camera"]["image_size"],
            frame_rate=v["sensors"]["frame_rate"], latency_frames=v["sensors"]["latency_frames"],
            multisamples=v["sensors"]["multisamples"], **sense,
        )  # fmt: skip
    else:
        sensors = Sensors(arm, cam, dt, **sense)
    task = v["task"]
    r0 = cam.back_project(task["image_start"])
    try:
        path = image_path(v, cam)
    except FeatureBehindCamera as exc:
        raise SetupFault(
            "feature_lost", f"t = 0.0000 s (before the run): the desired image path: {exc}"
        ) from exc
    reference = TaskReference(
        path,
        ForceProfile(task["force_mean"], task["force_amplitude"], task["force_frequency"]),
    )
    if n == 2:
        q0 = arm.inverse_kinematics(r0, elbow_up=v["robot"]["elbow"] == "up")
    else:
        try:
            q0 = true_start_posture(arm, r0, v["robot"]["start_posture"])
        except ValueError as exc:
            raise SetupFault("unreachable", f"t = 0.0000 s (before the run): {exc}") from exc
    truth = true_parameters(v, arm, cam)
    # ---- belief: estimates and gains only
    est = v["estimates"]
    l_hat = np.array(est["link_lengths"])
    scale_hat = est["focal_length"] / (est["depth"] - est["focal_length"])
    scale_hat = scale_hat * np.array(est["pixel_scale"])
    dynamics_model = neural_dynamics(v) if est["dynamics"] == "rbf" else None
    if est["dynamics"] == "true":
        theta_d0 = truth.theta_d.copy()
    else:  # the paper's theta_d(0) = 0 (the networks' weights too)
        theta_d0 = np.zeros(n_theta_d(n) if dynamics_model is None else dynamics_model.n_params)
    theta_ki0 = PlanarImageKinematics.theta_ki_from(scale_hat, l_hat)
    net = rbf_network(v)
    image_model = StructuralImageJacobian(n)
    if est["image_model"] == "rbf":
        image_model = RBFImageJacobian(net, n)
        try:
            theta_ki0 = fit_rbf_image_jacobian(image_model, v, theta_ki0)
        except RBFFitError as exc:
            raise SetupFault(
                "singular",
                f"t = 0.0000 s (before the run): the initial fit of the RBF J_hat: {exc}; "
                "check rbf.width and rbf.counts",
            ) from exc
    elif est["image_model"] == "camera":
        image_model = CameraImageJacobian(estimated_camera(v), l_hat)
        theta_ki0 = np.zeros(0)
    normal_model = RBFNormalError(net, n) if est["normal_model"] == "rbf" else None
    normal_model = normal_model or StructuralNormalError(n)
    estimates = InitialEstimates(
        theta_ki=theta_ki0,
        theta_f=l_hat.copy(),
        theta_md=np.zeros(normal_model.n_params),
        theta_d=theta_d0,
        link_lengths=l_hat,
        surface=estimated_surface(v),
        image_model=image_model,
        normal_model=normal_model,
        dynamics_model=dynamics_model,
    )
    g = v["gains"]
    gains = Gains(
        alpha=g["alpha"],
        beta=g["beta"],
        gamma=g["gamma"],
        K=as_gain_matrix(g["K"], 2),
        L_ki=as_gain_matrix(g["L_ki"], image_model.n_params),
        L_d=as_gain_matrix(g["L_d"], theta_d0.size),
        L_f=as_gain_matrix(g["L_f"], n),
        L_md=as_gain_matrix(g["L_md"], normal_model.n_params),
    )
    c = v["controller"]
    q_rest, q_span = joint_rest(v)  # the arm's specified limits: known by design
    # gravity is a known constant of the environment (the masses it acts on are not known)
    options = ControllerOptions(
        rotation=c["rotation"],
        qr_ddot=c["qr_ddot"],
        adapt=c["adapt"],
        gravity=v["robot"]["gravity"],
        rotation_safeguard_deg=c["rotation_safeguard_deg"],
        jacobian_inverse=c["jacobian_inverse"],
        dls_damping=c["dls_damping"],
        safeguard=v["adaptation"]["safeguard"],
        sigma=v["adaptation"]["sigma"],
        deadzone_px=v["adaptation"]["deadzone_px"],
        radii=tuple(v["adaptation"][f"radius_{g}"] for g in ("d", "f", "md", "ki")),
        k_psi=c["k_psi"],
        q_rest=tuple(q_rest),
        q_span=tuple(q_span),
    )
    if c["kind"] == "cheah2010":
        controller = Cheah2010Controller(gains, estimates, dt, options)
    else:
        belief = ModelBelief(
            link_lengths=l_hat,
            theta_d=theta_d0,
            surface=estimates.surface,
            camera=estimated_camera(v),
            gravity=v["robot"]["gravity"],
        )
        bg = BaselineGains(**v["baseline"])
        if c["kind"] == "arimoto":
            controller = ArimotoController(belief, bg, dt)
        elif c["kind"] == "hybrid-known":
            controller = HybridKnownController(belief, bg, dt)
        else:
            controller = NaiveImageController(belief, bg, dt, theta_ki=theta_ki0)
    return Setup(
        scenario=scenario,
        plant=plant,
        camera=cam,
        sensors=sensors,
        controller=controller,
        reference=reference,
        q0=q0,
        qd0=np.zeros(n),
        duration=v["sim"]["duration"],
        dt=dt,
        substeps=v["sim"]["substeps"],
        truth=truth,
    )


def fit_rbf_image_jacobian(
    model: RBFImageJacobian, v: Mapping[str, Any], theta_ki0: Array, points: int = 21
) -> Array:
    """Initial RBF weights: a least-squares fit to the initial structural estimate of J_hat over
    a ``points x points`` grid of the RBF box (the controller's belief only)."""
    r = v["rbf"]
    g1 = np.linspace(*r["q1_range"], points)
    g2 = np.linspace(*r["q2_range"], points)
    Q = np.array([(a, b) for a in g1 for b in g2])
    structural = StructuralImageJacobian(2)
    J = np.array([structural.jacobian(q, theta_ki0) for q in Q])
    return model.fit(Q, J)


ENGINES = ("auto", "fast", "readable")


def planned_duration(setup: Setup) -> tuple[float, tuple[float, str] | None]:
    """(the duration to simulate, s; the unreachable finding ``(t, message)`` or None).

    With ``monitors.unreachable = "stop"`` a desired path that leaves the workspace is simulated
    only up to the first infeasible time (the rest cannot be tracked)."""
    mode = setup.scenario.get("monitors.unreachable")
    duration, unreachable = setup.duration, None
    if mode != "off":
        unreachable = unreachable_time(setup)
        if unreachable is not None and mode == "stop":
            duration = max(unreachable[0], setup.dt)  # simulate up to the first infeasible time
    return duration, unreachable


def judge(log: RunLog, setup: Setup, unreachable: tuple[float, str] | None) -> list[dict]:
    """The monitors' verdict on a finished log, in place (status and message; a stopped run's
    log cut at its causal stop), and the warnings, as :func:`run` reports them.

    A Ctrl-C wins (exit 130): what a monitor saw is then a warning. An unreachable path stops
    a completed run (``monitors.unreachable = "stop"``) or warns; ``task.path_check = "warn"``
    findings come first."""
    if log.status == "interrupted":
        found = sorted(monitors.trips(log, setup).items(), key=lambda kv: kv[1][0])
        warnings = [{"monitor": name, "t": float(k * setup.dt), "message": why}
                    for name, (k, why) in found]  # fmt: skip
    else:
        warnings = monitors.apply(log, setup)
    if unreachable is not None:
        if setup.scenario.get("monitors.unreachable") == "stop" and log.completed:
            log.status, log.message = "unreachable", unreachable[1]
        else:
            warnings.insert(0, {"monitor": "unreachable", "t": unreachable[0],
                                "message": unreachable[1]})  # fmt: skip
    warnings[:0] = path_warnings(setup.scenario.values)  # path_check = "warn": x_d off surface
    return warnings


def run(
    scenario: Scenario,
    progress: ProgressCallback | None = None,
    engine: str = "auto",
    lyapunov_terms: bool = True,
) -> tuple[RunLog, dict]:
    """Simulate a scenario and analyse it.

    Parameters
    ----------
    scenario : Scenario or dict
        Validated again first (its ``values`` may have been changed after loading; a plain
        nested dict is accepted): a bad value raises :class:`~visforce.scenario.ScenarioError`.
        With ``task.path_check = "warn"``, x_d leaving the true surface is the warning
        ``path_off_surface`` in ``summary["warnings"]``.
    progress : callable(t, duration), optional
        Called during the simulation (both engines: the compiled loop between its chunks) and
        once at its end. A ``KeyboardInterrupt`` (Ctrl-C), raised in it or anywhere in the
        loop, ends the run with status ``"interrupted"`` and the rows done.
    engine : {"auto", "fast", "readable"}
        ``"fast"``: the compiled loop of :mod:`visforce.fast` (the same numbers to ~1e-12);
        ``"readable"``: :func:`visforce.simulate.simulate`; ``"auto"``: fast where it applies.
    lyapunov_terms : bool
        Compute V and the right-hand side of (46) (skip it in sweeps).

    Returns
    -------
    log : RunLog
        The simulator's log plus ``theta_*_true`` (the truth, for analysis), ``V`` (eq. 40) and
        ``V_rhs`` (the right-hand side of eq. 46).
    summary : dict
        The figures of :func:`visforce.analysis.metrics.summarize` and of
        :func:`~visforce.analysis.metrics.contact_metrics` (penetration, slip, lost contact).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}")
    scenario = revalidate(scenario)  # a Scenario changed after loading, or a dict: ScenarioError
    try:
        setup = build(scenario)
    except SetupFault as fault:  # a run that cannot start: 0 samples, the status says why
        return not_started(scenario, fault)
    duration, unreachable = planned_duration(setup)
    use_fast = engine == "fast"
    if engine == "auto":
        from visforce.fast import supported  # noqa: PLC0415

        use_fast = supported(setup) is None
    if use_fast:
        from visforce.fast import simulate_fast  # noqa: PLC0415

        log = simulate_fast(setup, duration=duration, progress=progress)
    else:
        setup.reset()  # as simulate_fast does: a rerun of the setup is the same run
        log = simulate(
            setup.plant,
            setup.sensors,
            setup.controller,
            setup.reference,
            setup.q0,
            setup.qd0,
            duration,
            setup.dt,
            setup.substeps,
            progress=progress,
        )
    close = getattr(setup.sensors, "close", None)  # rendered features: the GL context
    if close is not None:
        close()
    warnings = judge(log, setup, unreachable)
    tr = setup.truth
    log.data["theta_d_true"] = tr.theta_d
    log.data["theta_f_true"] = tr.theta_f
    log.data["theta_md_true"] = tr.theta_md
    log.data["theta_ki_true"] = tr.theta_ki
    for name in ("ki", "md"):  # RBF weight vectors are long: their norms read at a glance
        log.data[f"theta_{name}_norm"] = np.linalg.norm(log.data[f"theta_{name}_hat"], axis=1)
    V = rhs = None
    # vectorised: measured 1.2 s for a 600 s log at 1 kHz (the monitors 0.5 s), so no progress
    # of its own (benchmarks/bench_long_run.py)
    if lyapunov_terms:
        try:
            V, rhs = lyapunov(log, setup)
        except KeyboardInterrupt:  # keep the log; only V is lost
            log.status = "interrupted"
            log.message = f"t = {log.t[-1] if len(log.t) else 0.0:.4f} s: interrupted (Ctrl-C) "
            log.message += "during the analysis (V not computed)"
    if V is None:
        V = rhs = np.full(len(log.t), np.nan)
    log.data["V"] = V
    log.data["V_rhs"] = rhs
    summary = summarize(log, setup)
    summary.update(contact_metrics(log, setup))  # penetration, slip, lost contact (not in sweeps)
    summary["complete"] = log.completed
    summary["warnings"] = warnings
    return log, summary
