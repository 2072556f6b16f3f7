"""visforce benchmark: one plant period from Python, FastPlant.step against ConstrainedPlant.step.

Run on demand: ``python benchmarks/bench_fast_plant.py [--calls N]``. For n = 2, 3, 4 links on
the Sec. IV-B sine curve (1 ms period, 2 RK4 substeps: 9 KKT solves a period) it prints the
median and 95th percentile of one ``FastPlant.step`` call (one compiled call: RK4, then the
contact force), the same for ``ConstrainedPlant.step`` (the readable wrapper over the same
kernel) and their ratio, and the compiled floor (the same step in a compiled loop, no Python
call). Goal: median <= 10 us for n = 2 and 3.

n = 2 runs on the closed-form 2-link kernels (:mod:`visforce.core.plant2`); the row ``2 gen`` is
the same arm through the general any-n kernels (``visforce.core.plant.FORCE_GENERAL``), and the
last line their ratio (issue 13).
"""

from __future__ import annotations

import argparse
import time

import numba as nb
import numpy as np

from visforce.core import plant as kp
from visforce.fast import FastPlant
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.surface import SineSurface


def make_case(n: int) -> tuple[ConstrainedPlant, np.ndarray, np.ndarray, np.ndarray]:
    """A plant of n links (total reach 0.86 m, the paper's masses spread over the links), a
    state on the curve moving along it at 0.2 m/s, and a small held torque."""
    l = np.full(n, 0.86 / n)
    m = np.full(n, 22.2 / n)
    arm = PlanarArm(link_lengths=l, link_masses=m, joint_friction=1.0)
    plant = ConstrainedPlant(arm, SineSurface(), contact_friction=1.0)
    q = np.full(n, 0.5)
    q[0] = -0.3
    for _ in range(50):  # Newton onto Psi = 0 in joint space
        r = arm.forward_kinematics(q)
        row = plant.surface.gradient(r) @ arm.jacobian(q)
        q = q - plant.surface.value(r) * row / (row @ row)
    d = plant.surface.normal(arm.forward_kinematics(q))
    qd = np.linalg.pinv(arm.jacobian(q)) @ (0.2 * np.array([-d[1], d[0]]))  # 0.2 m/s along it
    tau = np.full(n, 0.1)
    return plant, q, qd, tau


def time_calls(f, calls: int) -> np.ndarray:
    """Wall time of each of ``calls`` calls of f() : (calls,) us."""
    ts = np.empty(calls)
    clock = time.perf_counter_ns
    for i in range(calls):
        t0 = clock()
        f()
        ts[i] = clock() - t0
    return ts / 1e3


@nb.njit(cache=True)
def _floor(model, data, q, qd, tau, qdd, dt, sub, N):
    lam = 0.0
    for _ in range(N):
        lam = kp.step_force(model, data, q, qd, tau, dt, sub, qdd)
    return lam


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000, help="timed FastPlant calls per n")
    args = ap.parse_args()
    dt, sub = 1e-3, 2
    print(f"one plant period (dt = {dt * 1e3:g} ms, {sub} RK4 substeps), times in us")
    head = f"{'n':>5} {'fast med':>9} {'fast p95':>9} {'plant med':>10} {'plant p95':>10}"
    print(f"{head} {'ratio':>7} {'floor':>7}")
    floors = {}
    for n, general in ((2, False), (2, True), (3, False), (4, False)):
        plant, q0, qd0, tau = make_case(n)
        kp.FORCE_GENERAL = general
        try:
            fp = FastPlant(plant, q0, qd0, dt=dt, substeps=sub)
            model, data = kp.make_plant(plant)
            plant._kernels()  # ConstrainedPlant builds (and keeps) its model now
        finally:
            kp.FORCE_GENERAL = False
        for _ in range(1000):
            fp.step(tau)
        fp.reset(q0, qd0)
        fast = time_calls(lambda fp=fp, tau=tau: fp.step(tau), args.calls)
        assert abs(plant.constraint_violation(fp.q)) < 1e-9, "the benchmark run left the curve"
        state = [q0.copy(), qd0.copy()]

        def slow(plant=plant, tau=tau, state=state):
            state[0], state[1] = plant.step(state[0], state[1], tau, dt, sub)

        slow()
        state[:] = [q0.copy(), qd0.copy()]
        plant_t = time_calls(slow, max(args.calls // 10, 100))
        q, qd, qdd = q0.copy(), qd0.copy(), np.empty(n)
        _floor(model, data, q, qd, tau, qdd, dt, sub, 10)
        N = 20000
        t0 = time.perf_counter()
        _floor(model, data, q, qd, tau, qdd, dt, sub, N)
        floor = (time.perf_counter() - t0) / N * 1e6
        fm, pm = np.median(fast), np.median(plant_t)
        label = f"{n} gen" if general else str(n)
        floors[label] = floor
        print(
            f"{label:>5} {fm:9.2f} {np.percentile(fast, 95):9.2f} {pm:10.2f} "
            f"{np.percentile(plant_t, 95):10.2f} {pm / fm:7.1f} {floor:7.2f}"
        )
    print(f"2 links: general / closed-form floor = {floors['2 gen'] / floors['2']:.2f}")


if __name__ == "__main__":
    main()
