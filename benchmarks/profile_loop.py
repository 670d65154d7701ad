"""Profile of the closed loop and the estimators: ``python -m benchmarks.profile_loop``.

Run from a checkout of the repository (it is not installed with the package).

Prints, as markdown, what ``tendonarm bench`` does not break down:

* per control period, the closed loop against the plant alone (open loop),
  per sub-step count, so the controller's share is the difference;
* the cost of one plant derivative evaluation (four per RK4 step);
* the spread of the closed loop's speed over heap layouts (where its arrays land);
* how much the sub-step count changes a log (ideal sensors, against 16 sub-steps);
* the general RLS kernel against the two-parameter one;
* the off-line fits with OpenBLAS's threads against one thread.

Numbers are minima over repeats of 4 simulated seconds from a state 2 s into the run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from tendonarm._jit import jit_hot
from tendonarm.sim.plant import plant_derivative

__all__ = [
    "derivative_cost",
    "layout_sensitivity",
    "main",
    "rls",
    "split",
    "substep_accuracy",
]


def _state_at(p, t_end):
    from tendonarm.control.stack import controller_arrays, controller_buffers, memory_size
    from tendonarm.sim.kernel import loop_chunk, plant_buffers, run_loop
    from tendonarm.sim.plant import plant_arrays
    from tendonarm.sim.simulator import controller_channels, initial_state, plant_channels

    N, M = p.n_joints, p.n_tendons
    C = controller_arrays(p)
    P = plant_arrays(p)
    z = np.zeros((C.fb.shape[0], C.fb.shape[1] - 1))
    cs = np.zeros(memory_size(N, M))
    x = initial_state(p, C=C, z=z, cs=cs)
    n = round(t_end / p.controller.T)
    plog = np.zeros((n, len(plant_channels(p))))
    clog = np.zeros((n, len(controller_channels(N, M))))
    st = np.empty(3, dtype=np.int64)
    noise, excite = np.zeros((n, 2 * N + 1)), np.zeros((n, N))
    io = loop_chunk(np.zeros((1, M)), noise, excite, plog, clog, st, 0)
    run_loop(P, C, plant_buffers(p, x), controller_buffers(C, z, cs), io, 0, n)
    if st[0] >= 0:
        raise RuntimeError(f"{p.name} diverged while reaching the profiled state")
    return P, C, x, z, cs


def _per_period(loop, p, P, C, x0, z0, cs0, open_loop=0, n=4000, reps=5):
    """Min over repeats of the wall time per period [us]; the logs of the last repeat."""
    from tendonarm.control.stack import controller_buffers
    from tendonarm.sim.kernel import loop_chunk, plant_buffers
    from tendonarm.sim.simulator import controller_channels, plant_channels

    N, M = p.n_joints, p.n_tendons
    plog = np.zeros((n, len(plant_channels(p))))
    clog = np.zeros((n, len(controller_channels(N, M))))
    tau = np.ascontiguousarray(cs0[2 * N : 2 * N + M][None, :])
    ts = []
    for _ in range(reps + 1):
        x = x0.copy()
        z = z0.copy()
        cs = cs0.copy()
        io = loop_chunk(tau, np.zeros((n, 2 * N + 1)), np.zeros((n, N)), plog, clog,
                        np.empty(3, dtype=np.int64), open_loop)  # fmt: skip
        args = (P, C, plant_buffers(p, x), controller_buffers(C, z, cs), io, 2000, n)
        t0 = time.perf_counter()
        loop(*args)
        ts.append(time.perf_counter() - t0)
    return min(ts[1:]) / n * 1e6, plog.copy(), clog.copy()


def split(preset: str):
    """``[(substeps, closed loop, plant only)]``, time per control period [us]."""
    import tendonarm
    from tendonarm.sim.kernel import run_loop

    rows = []
    for ns in (1, 2, 4):
        p = tendonarm.make(preset).replace(substeps=ns)
        P, C, x, z, cs = _state_at(p, 2.0)
        closed, _, _ = _per_period(run_loop, p, P, C, x, z, cs, open_loop=0)
        plant, _, _ = _per_period(run_loop, p, P, C, x, z, cs, open_loop=1)
        rows.append((ns, closed, plant))
    return rows


@jit_hot
def _derivatives(P, x, tau_m, Ke, De, dx, f, tau_ext, Mq, Jw, rhs, ddq, W, n):
    for _ in range(n):
        plant_derivative(P, x, tau_m, Ke, De, dx, f, tau_ext, Mq, Jw, rhs, ddq, W)


def derivative_cost(preset: str, n: int = 200_000, reps: int = 5) -> float:
    """ns per plant derivative evaluation at the state 2 s into the run (min over repeats)."""
    import tendonarm
    from tendonarm.sim.plant import new_workspace

    p = tendonarm.make(preset)
    P, _, x, _, cs = _state_at(p, 2.0)
    N, M = p.n_joints, p.n_tendons
    tau = np.ascontiguousarray(cs[2 * N : 2 * N + M])
    Ke, De = p.environment.Ke, p.environment.De
    args = (P, x, tau, Ke, De, np.empty_like(x), np.empty(M), np.empty(N))
    ws = (np.empty((N, N)), np.empty((2, N)), np.empty(N), np.empty(N), new_workspace(N))
    _derivatives(*args, *ws, 1)
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        _derivatives(*args, *ws, n)
        ts.append(time.perf_counter() - t0)
    return min(ts) / n * 1e9


def layout_sensitivity(preset: str, trials: int = 8, rng: int = 0) -> list[float]:
    """us per period in ``trials`` heap layouts: a few junk arrays allocated before each.

    The same loop on the same inputs runs in one of two speeds depending on
    where its arrays land (arm1x2: about 0.8 or 1.3-1.6 us), most likely 4K
    aliasing between its stores and loads; this shows the spread.
    """
    import tendonarm
    from tendonarm.sim.kernel import run_loop

    gen = np.random.default_rng(rng)
    p = tendonarm.make(preset)
    junk = []
    out = []
    for _ in range(trials):
        junk.append(np.empty(int(gen.integers(1, 300))))
        P, C, x, z, cs = _state_at(p, 0.5)
        us, _, _ = _per_period(run_loop, p, P, C, x, z, cs, n=2000, reps=3)
        out.append(us)
    return out


def substep_accuracy(preset: str, duration: float):
    """Max and RMS deviation of a log from 16 sub-steps, relative to the channel's max |value|.

    Ideal encoders and no force noise: with quantised encoders a one-count flip
    makes the logs diverge chaotically whatever the integrator.
    """
    import tendonarm
    from tendonarm.sim import simulate

    p = (
        tendonarm.make(preset)
        .with_changes(
            **{
                "sensors.joint_encoder_step": 0.0,
                "sensors.motor_encoder_step": 0.0,
                "sensors.force_noise_std": 0.0,
            }
        )
        .replace(duration=duration)
    )
    ref = simulate(p.replace(substeps=16))
    rows = []
    for ns in (1, 2, 4):
        r = simulate(p.replace(substeps=ns))
        row = {}
        for grp in ("q", "f", "tau_ext", "tau_m"):
            a = r[grp].reshape(r.n_steps, -1)
            b = ref[grp].reshape(ref.n_steps, -1)
            scale = np.max(np.abs(b), axis=0)
            scale = np.where(scale > 0, scale, 1.0)
            row[grp] = (
                float(np.max(np.max(np.abs(a - b), axis=0) / scale)),
                float(np.max(np.sqrt(np.mean((a - b) ** 2, axis=0)) / scale)),
            )
        rows.append((ns, row))
    return rows


def rls():
    """ns per sample over 10^6 samples: the general-n kernel and the two-parameter one."""
    import tendonarm.ident.recursive as rec
    from tendonarm.bench.ident_bench import BETA, P0, synthetic_regression

    G, y = synthetic_regression(1_000_000)

    def run(kernel):
        alpha = np.zeros(2)
        P = P0 * np.eye(2)
        e = np.empty((0, 2))
        e1 = np.empty(0)
        kernel(G, y, alpha, P, BETA, 0, 0.0, 1e300, False, e, e, e1, e1, np.zeros(0, bool),
               *rec._no_detection(2))  # fmt: skip
        return alpha

    def best(kernel):
        run(kernel)
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            run(kernel)
            ts.append(time.perf_counter() - t0)
        return min(ts) / G.shape[0] * 1e9

    a0 = run(rec._rls_kernel)
    a2 = run(rec._rls2_kernel)
    return [
        ("general-n kernel (_rls_kernel)", best(rec._rls_kernel), 0.0),
        (
            "two-parameter kernel (_rls2_kernel, what RecursiveLeastSquares runs for n = 2)",
            best(rec._rls2_kernel),
            float(np.max(np.abs(a2 - a0) / np.abs(a0))),
        ),
    ]


_FIT_TIMER = """
import json, time
from tendonarm.bench.ident_bench import contact_log, fit_ls, fit_oe
log = contact_log()
out = {}
for name, f in (("ls", fit_ls), ("oe", fit_oe)):
    f(log)
    ts = []
    for _ in range(7):
        t0 = time.perf_counter(); f(log); ts.append(time.perf_counter() - t0)
    out[name] = min(ts) * 1e3
print(json.dumps(out))
"""


def blas_threads():
    """ms per off-line fit with OpenBLAS's default threads and with one thread."""
    import json

    out = {}
    for label, extra in (
        ("default threads", {}),
        ("OPENBLAS_NUM_THREADS=1", {"OPENBLAS_NUM_THREADS": "1"}),
    ):
        proc = subprocess.run(
            [sys.executable, "-c", _FIT_TIMER],
            capture_output=True,
            text=True,
            env={**os.environ, **extra},
            check=True,
        )
        out[label] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the profile as markdown."""
    import tendonarm

    presets = ("arm2x6", "arm1x2")
    print(f"# closed-loop profile, tendonarm {tendonarm.__version__}\n")
    for name in presets:
        print(f"## {name}: plant and controller per control period [us]\n")
        print("| substeps | closed loop | plant only | controller + logging |")
        print("| --- | --- | --- | --- |")
        for ns, closed, plant in split(name):
            print(f"| {ns} | {closed:.2f} | {plant:.2f} | {closed - plant:.2f} |")
        print(f"\none plant derivative: {derivative_cost(name):.0f} ns\n")
        spread = ", ".join(f"{v:.2f}" for v in layout_sensitivity(name))
        print(f"closed loop in 8 heap layouts (junk arrays allocated between): {spread} us\n")
    for name, dur in (("arm1x2", 5.0), ("arm2x6", 8.0)):
        print(f"## {name}: deviation from 16 sub-steps, {dur:g} s, ideal sensors\n")
        print("| substeps | q max / rms | f max / rms | tau_ext max / rms | tau_m max / rms |")
        print("| --- | --- | --- | --- | --- |")
        for ns, row in substep_accuracy(name, dur):
            cells = " | ".join(
                f"{row[g][0]:.1e} / {row[g][1]:.1e}" for g in ("q", "f", "tau_ext", "tau_m")
            )
            print(f"| {ns} | {cells} |")
        print()
    print("## RLS over 10^6 samples\n")
    print("| kernel | ns/sample | max rel. diff of the estimate |")
    print("| --- | --- | --- |")
    for label, ns, diff in rls():
        print(f"| {label} | {ns:.1f} | {diff:.1e} |")
    print("\n## off-line fits of a 15 s log [ms]\n")
    for label, d in blas_threads().items():
        print(f"- {label}: ls {d['ls']:.1f} ms, oe {d['oe']:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
