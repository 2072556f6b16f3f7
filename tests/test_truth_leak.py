"""The controller is built from the scenario's ``estimates`` (and gains) alone (issue item 5).

Build a scenario, change every true value of the arm, the contact, the surface (its kind and
``c`` included) and the camera, build again, and step both controllers through the same fixed
measurements: the torques must be bit-identical. A changed ``estimates.*`` value must move them.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from visforce.control.base import Measurement, Reference
from visforce.experiment import build
from visforce.scenario import SCHEMA, load_scenario, validate
from visforce.scenario_schema import flatten
from visforce.world import estimated_surface, true_camera

TRUE_SECTIONS = ("robot", "contact", "surface", "camera")
#: true-section keys the controller may read, and why (everything else must not move tau)
SHARED = {
    "robot.gravity": "a known constant of the environment (experiment.build: ControllerOptions)",
    "robot.joint_limits": "the arm's specification, psi's range; the plant does not use it",
}
STEPS = 6


def changed_truth(values: dict) -> dict:
    """``values`` with every true value changed (the start still on the true surface)."""
    v = copy.deepcopy(values)
    r = v["robot"]
    n = len(r["link_lengths"])
    r["link_lengths"] = [1.1 * x for x in r["link_lengths"]]
    r["link_masses"] = [1.3 * m + 0.5 for m in r["link_masses"]]
    r["com_fractions"] = [0.4] * n
    r["joint_friction"] = 2.5
    r["elbow"] = "down" if r["elbow"] == "up" else "up"
    r["start_posture"] = [0.1] + [0.9] * (n - 1)
    v["contact"] = {"friction": 3.0, "baumgarte": 40.0}
    v["camera"].update(
        focal_length=0.06,
        depth=0.62,
        pixel_scale=[9000.0, 11000.0],
        principal_point=[10.0, -5.0],
        axis_point=[0.1, 0.05],
        tilt_deg=5.0,
        image_size=[1600.0, 1200.0],
    )
    r0 = true_camera(v).back_project(v["task"]["image_start"])
    a = 2.0  # a sine through the new start point
    v["surface"] = {
        "kind": "sine" if v["surface"]["kind"] == "plane" else "plane",
        "gamma_s": 0.2,
        "c": -0.5,
        "a": a,
        "b": math.asin(r0[1]) - a * r0[0],
    }
    if v["surface"]["kind"] == "plane":  # the plane r_x + gamma_s r_y + c = 0 through r0
        v["surface"]["c"] = -(r0[0] + 0.2 * r0[1])
    return v


def torques(values: dict) -> np.ndarray:
    """The built controller's torques : (STEPS, n) over a fixed sequence of measurements."""
    setup = build(validate(values))
    n = setup.q0.size
    q = np.array([-0.5, 1.7, 0.6, 0.4, 0.3][:n])
    out = []
    for k in range(STEPS):
        meas = Measurement(
            t=k * 1e-3,
            q=q + 1e-3 * k,
            qd=np.full(n, 0.02 * k),
            x=np.array([521.0 - 0.2 * k, 199.5 + 0.1 * k]),
            xdot=np.array([1.0, 19.0 + k]),
            lam=14.0 + 0.5 * k,
        )
        ref = Reference(
            x_d=np.array([520.0, 199.0 + 0.02 * k]),
            xd_d=np.array([0.0, 20.0]),
            xdd_d=np.zeros(2),
            lam_d=15.0 + 0.01 * k,
        )
        out.append(setup.controller.step(meas, ref))
    return np.array(out)


def base(name: str, *overrides: str) -> dict:
    # path_check off: the unchanged line x_d does not follow the changed true surface
    return load_scenario(name, ["task.path_check=off", *overrides]).values


CASES = [
    ("planar", ()),
    ("planar3", ()),
    ("curve", ()),  # sine truth and belief, RBF normal model, tilted camera
    ("planar", ("controller.kind=arimoto",)),
    ("planar", ("controller.kind=naive-image",)),
    ("planar", ("controller.kind=hybrid-known",)),
]


@pytest.mark.parametrize(("name", "overrides"), CASES)
def test_changing_every_true_value_leaves_the_torque_bit_identical(name, overrides):
    v = base(name, *overrides)
    w = changed_truth(v)
    before, after = flatten(v), flatten(validate(w).values)
    for key in SCHEMA:
        if key.split(".")[0] in TRUE_SECTIONS and key not in SHARED:
            assert before[key] != after[key], f"{key} was not changed"
    tau0, tau1 = torques(v), torques(w)
    assert np.all(np.isfinite(tau0)) and np.abs(tau0).max() > 0.0
    assert tau0.tobytes() == tau1.tobytes()  # bit for bit
    assert not np.array_equal(build(validate(v)).q0, build(validate(w)).q0)  # the truth did move


ESTIMATE_CHANGES = [
    ("link_lengths", lambda x: [0.9 * e for e in x]),
    ("focal_length", lambda x: 1.1 * x),
    ("depth", lambda x: 1.05 * x),
    ("pixel_scale", lambda x: [1.2 * e for e in x]),
    ("gamma_s", lambda x: x + 0.1),
    ("surface_kind", lambda x: "sine"),
    ("dynamics", lambda x: "true"),
]


@pytest.mark.parametrize("name", ["planar", "planar3"])
@pytest.mark.parametrize(("key", "change"), ESTIMATE_CHANGES, ids=[k for k, _ in ESTIMATE_CHANGES])
def test_a_changed_estimate_moves_the_torque(name, key, change):
    v = base(name)
    w = copy.deepcopy(v)
    w["estimates"][key] = change(w["estimates"][key])
    tau0, tau1 = torques(v), torques(w)
    assert np.abs(tau1 - tau0).max() > 1e-9 * np.abs(tau0).max()


def test_the_estimated_surface_reads_estimates_only():
    v = base("planar")
    v["estimates"].update(surface_kind="plane", gamma_s=0.25, c=-0.4)
    v["surface"].update(kind="sine", c=-0.9)
    s = estimated_surface(v)
    assert (type(s).__name__, s.gamma_s, s.c) == ("PlaneSurface", 0.25, -0.4)
    v["estimates"].update(surface_kind="sine", a=2.5, b=-1.0)
    v["surface"]["kind"] = "plane"
    s = estimated_surface(v)
    assert (type(s).__name__, s.a, s.b) == ("SineSurface", 2.5, -1.0)
