"""The planar scenario keys of the law and the run's supervision: ``controller.*``,
``baseline.*``, ``adaptation.*``, ``monitors.*`` and ``analysis.*`` (:data:`LAW_KEYS`, in the
order :data:`visforce.scenario_schema.SCHEMA` lists them, which includes them). Split from the
table of keys by concept; the field makers are :mod:`visforce.scenario_fields`'.
"""

from __future__ import annotations

import math

from visforce.scenario_fields import Field
from visforce.scenario_fields import choice_field as _one_of
from visforce.scenario_fields import nonneg_field as _nonneg
from visforce.scenario_fields import num_field as _num
from visforce.scenario_fields import pos_field as _pos
from visforce.scenario_sizes import n_joints

#: the modes of every ``monitors.*`` switch
MONITOR_MODES = ("stop", "warn", "off")


def _mode(doc: str, default: str) -> Field:
    return _one_of(doc, default, *MONITOR_MODES)


LAW_KEYS: dict[str, Field] = {
    "controller.kind": _one_of(
        "control law, or a baseline",
        "cheah2010",
        "cheah2010",
        "arimoto",
        "naive-image",
        "hybrid-known",
    ),
    "controller.rotation": _one_of(
        "paper (eq. 36) or identity (R = I)", "paper", "paper", "identity"
    ),
    "controller.qr_ddot": _one_of(
        "qr_ddot of (24): directional, difference or none",
        "directional",
        "directional",
        "difference",
        "none",
    ),
    "controller.adapt": Field(
        "bool", doc="false: the same law with frozen estimates", default=True
    ),
    "controller.k_psi": _nonneg(
        "1/s", "redundancy gain: psi = -k_psi grad c(q) in (23) (n > 2; 0 = off)", 0.0
    ),
    "controller.q_rest": Field(
        "word_or_vector",
        "rad",
        "rest posture of c(q) = 1/2 sum ((q - q_rest) / span)^2: mid (of robot.joint_limits) "
        "or one angle per joint",
        choices=("mid",),
        length=n_joints,
        low=-2.0 * math.pi,
        high=2.0 * math.pi,
        default="mid",
    ),
    "baseline.alpha": _pos("1/s", "arimoto, naive-image: position error gain", 10.0),
    "baseline.K_s": _pos("N m s/rad", "arimoto, naive-image: sliding-vector gain", 20.0),
    "baseline.force_integral": _nonneg("1/s", "baselines: force-integral gain", 5.0),
    "baseline.kp": _pos("1/s^2", "hybrid-known: position gain", 400.0),
    "baseline.kv": _pos("1/s", "hybrid-known: velocity gain", 40.0),
    "controller.jacobian_inverse": _one_of(
        "J_hat^{-1} in (23): exact, or dls (Remark 2)", "exact", "exact", "dls"
    ),
    "controller.dls_damping": _pos("px/rad", "damping mu of (J^T J + mu^2 I)^-1 J^T", 1.0),
    "adaptation.safeguard": _one_of(
        "none (the paper's law), projection, sigma or deadzone",
        "none",
        "none",
        "projection",
        "sigma",
        "deadzone",
    ),
    "adaptation.radius_d": _pos("", "projection: max |theta_d - theta_d(0)|", 100.0),
    "adaptation.radius_f": _pos("m", "projection: max |theta_f - theta_f(0)|", 0.2),
    "adaptation.radius_md": _pos("m", "projection: max |theta_md - theta_md(0)|", 0.5),
    "adaptation.radius_ki": _pos("px", "projection: max |theta_ki - theta_ki(0)|", 300.0),
    "adaptation.sigma": _pos("1/s", "sigma-modification leakage toward theta(0)", 0.1),
    "adaptation.deadzone_px": _nonneg("px", "dead-zone: no adaptation while |dx| < it", 1.0),
    "monitors.diverged": _mode("non-finite state, or beyond the two bounds below", "stop"),
    "monitors.diverged_qd_max": _pos("rad/s", "diverged beyond this joint speed", 50.0),
    "monitors.diverged_tau_max": _pos("N m", "diverged beyond this torque", 1000.0),
    "monitors.contact_lost": _mode(
        "lambda < contact_lambda_min (<= on the one-sided MuJoCo plant, where a tip that left "
        "reads 0) for contact_lost_time in a row",
        "stop",
    ),
    "monitors.contact_lambda_min": _num("N", "contact lost below this force", 0.0),
    "monitors.contact_lost_time": _nonneg("s", "for longer than this", 0.02),
    "monitors.surface_pulls": _mode(
        "lambda < 0 (the surface pulls) for surface_pulls_time", "stop"
    ),
    "monitors.surface_pulls_time": _nonneg("s", "cumulative time with lambda < 0", 0.02),
    "monitors.contact_bounces": _mode(
        "one-sided MuJoCo plant: lambda <= contact_lambda_min (the tip off the surface) for "
        "contact_bounces_time in total, however short each stretch",
        "warn",
    ),
    "monitors.contact_bounces_time": _nonneg(
        "s", "cumulative time with the tip off the one-sided surface", 0.02
    ),
    "monitors.singular": _mode("a singular value of J_hat or J_m_hat below its minimum", "stop"),
    "monitors.singular_image_min": _nonneg("px/rad", "min singular value of J_hat", 1.0),
    "monitors.singular_task_min": _nonneg("m/rad", "min singular value of J_m_hat", 0.001),
    "monitors.feature_lost": _mode("the feature leaves camera.image_size or the view", "stop"),
    "monitors.unreachable": _mode("the desired path leaves the workspace (pre-run)", "stop"),
    "monitors.rotation_singular": _mode("R d_hat flips or exceeds rotation_max_deg", "warn"),
    "monitors.rotation_jump_deg": _num(
        "deg", "flip: angle change per sample", 90.0, low=0, high=180
    ),
    "monitors.rotation_max_deg": _num("deg", "R d_hat this far from d_hat", 85.0, low=0, high=180),
    "analysis.image_band_px": _pos("px", "settling band of |x - x_d| (summary)", 1.0),
    "analysis.force_band_N": _pos("N", "settling band of |lambda - lambda_d| (summary)", 0.5),
    "controller.rotation_safeguard_deg": _num(
        "deg",
        "R = I when R d_hat is beyond this angle from d_hat; 0 = off",
        0.0,
        low=0.0,
        high=90.0,
    ),
}
