"""MuJoCo's version of a tendonarm plant, for a plant-only speed baseline.

:func:`mujoco_xml` writes the MJCF of a planar arm of N hinge joints and M
motors, each motor a hinge body of inertia ``J_m`` and viscosity ``D_m``, and
M *fixed* tendons ``L_i = r_i theta_i + sum_j Jj[i, j] q_j`` (the elongation
of :mod:`tendonarm.model.routing`). MuJoCo's tendon springs are linear, so
each spring has the constant stiffness of the SAT spring in the middle of its
range (``z = a2 (f + a1)`` at ``f = f_max / 2``, about 5.9 kN/m for arm2x6)
instead of the exponential backbone and its hysteresis; a dead band
``springlength = (-1, 0)`` makes it pull-only (no force while slack, l < 0),
as the real tendon. Gravity is off (the thesis's arm moves in a horizontal
plane), the environment (the wall) is left out and contacts are disabled:
the baseline is the plant alone, ``dt`` = the control period.

The work per step therefore differs from tendonarm's (which integrates 4 RK4
sub-steps of the non-linear, hysteretic plant plus the whole controller per
period); the comparison is plant-only MuJoCo against tendonarm's full loop.
"""

from __future__ import annotations

import numpy as np

from tendonarm.model.params import SystemParams, as_array

__all__ = ["mid_range_stiffness", "mujoco_xml", "rollout_realtime_factor"]


def mid_range_stiffness(p: SystemParams) -> np.ndarray:
    """SAT stiffness ``z = a2 (f + a1)`` at half the tension range, shape (M,) [N/m]."""
    a1 = as_array(p.plant_spring.a1)
    a2 = as_array(p.plant_spring.a2)
    return a2 * (0.5 * p.f_max + a1)


def mujoco_xml(p: SystemParams, *, integrator: str = "Euler") -> str:
    """MJCF text of the plant of ``p`` (see the module docstring)."""
    N, M = p.n_joints, p.n_tendons
    arm = p.arm
    Jj = p.Jj_array
    k = mid_range_stiffness(p)
    r = as_array(p.motor.radius)
    Jm = as_array(p.motor.inertia)
    Dm = as_array(p.motor.damping)
    T = p.controller.T

    def links(i: int) -> str:
        if i == N:
            return ""
        I_c = max(arm.inertia[i], 1e-9)
        pos = "0 0 0" if i == 0 else f"{arm.length[i - 1]:.17g} 0 0"
        return (
            f'<body name="link{i + 1}" pos="{pos}">'
            f'<joint name="q{i + 1}" type="hinge" axis="0 0 1" damping="{arm.friction[i]:.17g}"/>'
            f'<inertial pos="{arm.com[i]:.17g} 0 0" mass="{arm.mass[i]:.17g}" '
            f'diaginertia="{I_c:.17g} {I_c:.17g} {I_c:.17g}"/>' + links(i + 1) + "</body>"
        )

    motors = "".join(
        f'<body name="motor{i + 1}" pos="0 0 {-0.1 * (i + 1):.3f}">'
        f'<joint name="m{i + 1}" type="hinge" axis="0 0 1" damping="{Dm[i]:.17g}"/>'
        f'<inertial pos="0 0 0" mass="0.1" diaginertia="{Jm[i]:.17g} {Jm[i]:.17g} {Jm[i]:.17g}"/>'
        "</body>"
        for i in range(M)
    )
    tendons = "".join(
        f'<fixed name="t{i + 1}" stiffness="{k[i]:.17g}" springlength="-1 0">'
        f'<joint joint="m{i + 1}" coef="{r[i]:.17g}"/>'
        + "".join(
            f'<joint joint="q{j + 1}" coef="{Jj[i, j]:.17g}"/>' for j in range(N) if Jj[i, j] != 0
        )
        + "</fixed>"
        for i in range(M)
    )
    lim = p.motor.torque_limit
    actuators = "".join(
        f'<motor name="u{i + 1}" joint="m{i + 1}" gear="1" ctrllimited="true" '
        f'ctrlrange="{-lim:.17g} {lim:.17g}"/>'
        for i in range(M)
    )
    return (
        f'<mujoco model="{p.name}">'
        f'<option timestep="{T:.17g}" gravity="0 0 0" integrator="{integrator}">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{links(0)}{motors}</worldbody>"
        f"<tendon>{tendons}</tendon>"
        f"<actuator>{actuators}</actuator>"
        "</mujoco>"
    )


def _initial_qpos(p: SystemParams) -> np.ndarray:
    """q0 and the pretensioned motor angles of tendonarm's own initial state."""
    from tendonarm.sim.simulator import initial_state

    N, M = p.n_joints, p.n_tendons
    x = initial_state(p)
    return np.concatenate([x[:N], x[2 * N : 2 * N + M]])


def rollout_realtime_factor(
    p: SystemParams,
    duration: float,
    repeats: int,
    *,
    integrator: str = "Euler",
    python_loop: bool = False,
) -> tuple[float, str, dict]:
    """Simulated seconds per wall second of MuJoCo stepping the plant of ``p``.

    Parameters
    ----------
    p : SystemParams
    duration : float
        Simulated time per repeat [s].
    repeats : int
        The minimum over repeats is returned.
    integrator : {"Euler", "RK4", "implicitfast"}
    python_loop : bool
        False: ``mujoco.rollout.rollout`` (C loop, one thread); True: a Python
        loop of ``mujoco.mj_step``.

    Returns
    -------
    (factor, statistic, info)
        ``info`` has ``us_per_step``, ``method`` and ``mujoco`` (version).
    """
    import time

    import mujoco

    model = mujoco.MjModel.from_xml_string(mujoco_xml(p, integrator=integrator))
    data = mujoco.MjData(model)
    n = round(duration / p.controller.T)
    M = p.n_tendons
    data.qpos[:] = _initial_qpos(p)
    mujoco.mj_forward(model, data)
    # hold the pretension (tau = r f) and wiggle: the arm moves, the tendons stay taut
    f0 = -np.asarray(data.ten_length)[:M] * mid_range_stiffness(p)
    hold = as_array(p.motor.radius) * np.maximum(-f0, 0.0)
    t = np.arange(n) * p.controller.T
    u = hold[None, :] + 0.3 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.where(
        np.arange(M) % 2 == 0, 1.0, -1.0
    )
    u = np.clip(u, -p.motor.torque_limit, p.motor.torque_limit)
    times = []
    if python_loop:
        method = "Python loop of mujoco.mj_step"
        for _ in range(repeats):
            mujoco.mj_resetData(model, data)
            data.qpos[:] = _initial_qpos(p)
            t0 = time.perf_counter()
            for k in range(n):
                data.ctrl[:] = u[k]
                mujoco.mj_step(model, data)
            times.append(time.perf_counter() - t0)
    else:
        from mujoco import rollout

        method = "mujoco.rollout.rollout (C loop, 1 thread)"
        mujoco.mj_resetData(model, data)
        data.qpos[:] = _initial_qpos(p)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        x0 = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, x0, spec)
        ctrl = u[None, :, :].copy()
        rollout.rollout(model, data, x0[None, :], ctrl[:, :10], nstep=10)
        for _ in range(repeats):
            t0 = time.perf_counter()
            state, _ = rollout.rollout(model, data, x0[None, :], ctrl, nstep=n)
            times.append(time.perf_counter() - t0)
        if not np.all(np.isfinite(state)):
            raise RuntimeError("the MuJoCo baseline diverged")
    best = min(times)
    info = {"us_per_step": best / n * 1e6, "method": method, "mujoco": mujoco.__version__}
    return duration / best, f"min of {repeats}", info
