"""
Estimate the environment on-line
================================

The thesis's proposed controller (6.2.5): the one-joint arm rests on an environment whose
true parameters (Ke = 3.449 Nm/rad, De = 3.612 Nm s/rad) differ from the off-line
estimate the controller starts from (3.7819, 3.8482, Table 5.2). From 0.5 s a recursive
least-squares estimator inside the control loop adapts the estimate, under a Lagged
Fibonacci torque excitation, and the controller compensates the environment torque with
it; from ``estimator_stop`` the estimate is frozen.
"""

import numpy as np
from matplotlib.figure import Figure

import tendonarm

KE_TRUE, DE_TRUE = 3.449, 3.612
params = tendonarm.make(
    "arm1x2",
    **{
        "environment.Ke": KE_TRUE,
        "environment.De": DE_TRUE,
        "environment.q_c": 0.2,
        "arm.q0": (0.2,),
        "reference.kind": "sine",
        "reference.offset": (0.07,),
        "reference.amplitude": (0.05,),
        "reference.period": 6.0,
        "reference.start": 0.5,
        "reference.excitation_std": 0.05,
        "reference.excitation_generator": "lfg",
        "reference.excitation_start": 0.5,
        "reference.excitation_stop": 8.0,
        "controller.env_compensation": "online",
        "controller.Ke_hat": 3.7819,
        "controller.De_hat": 3.8482,
        "controller.estimator_Tf": 10.0,
        "controller.estimator_start": 0.5,
        "controller.estimator_stop": 8.0,
        "duration": 10.0,
    },
)
result = tendonarm.simulate(params, rng=0)
i_stop = int(np.searchsorted(result.time, 8.0)) - 1
Ke_hat, De_hat = result["Ke_hat"], result["De_hat"]
print(
    f"frozen at 8 s: Ke = {Ke_hat[i_stop]:.4f} (truth {KE_TRUE}), "
    f"De = {De_hat[i_stop]:.4f} (truth {DE_TRUE})"
)

# %%
# The controller's estimate, logged every period as ``Ke_hat`` and ``De_hat``, against
# the truth.

fig = Figure(figsize=(7.0, 4.5), layout="constrained")
axes = fig.subplots(2, 1, sharex=True)
for ax, est, truth, name, unit in (
    (axes[0], Ke_hat, KE_TRUE, "Ke", "Nm/rad"),
    (axes[1], De_hat, DE_TRUE, "De", "Nm s/rad"),
):
    ax.plot(result.time, est, label=f"on-line {name}")
    ax.axhline(truth, color="k", ls="--", lw=1, label="truth")
    ax.axvline(8.0, color="0.6", lw=1)
    ax.set_ylabel(f"{name} [{unit}]")
    ax.legend(loc="upper right")
axes[1].set_xlabel("time [s]")
axes[0].set_title("on-line RLS inside the loop; frozen from 8 s")

# %%
# The run itself: tracking, tensions, stiffness and torques.

fig_run = result.plot()
