"""
Check a controller design
=========================

:func:`tendonarm.design_controller` computes the layered controller's gains and
matrices from a scenario (thesis 4.4). Before a run starts, the simulator checks the two
linear loops it can check at the control period, the motor loops and the joint loop in
free motion and in every contact, and refuses a scenario whose loop would be unstable
with a one-line :class:`tendonarm.ParameterError` that names the field and its largest
stable value. ``tendonarm design PRESET`` prints the same.
"""

import numpy as np
from matplotlib.figure import Figure

import tendonarm
from tendonarm.control.checks import check_scenario, stability_report

params = tendonarm.make("arm1x2")
design = tendonarm.design_controller(params)
checks = stability_report(params, design)
for c in checks:
    print(f"{c.loop:45s} max |z| = {c.spectral_radius:.6f}  stable: {c.stable}")

# %%
# The closed-loop poles in the z-plane: every one inside the unit circle, the joint
# loop's close to 1 (its bandwidth is far below the 1 kHz sampling rate).

fig = Figure(figsize=(9.0, 5.0), layout="constrained")
ax_all, ax_zoom = fig.subplots(1, 2)
circle = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 400))
for ax in (ax_all, ax_zoom):
    ax.plot(circle.real, circle.imag, "k", lw=0.8)
    for c in checks:
        ax.plot(c.poles.real, c.poles.imag, "x", label=c.loop)
    ax.set(xlabel="Re z", ylabel="Im z")
    ax.set_aspect("equal")
ax_zoom.set(xlim=(0.9, 1.01), ylim=(-0.05, 0.05), title="near z = 1")
ax_all.set_title("closed-loop poles, arm1x2")
fig.legend(*ax_all.get_legend_handles_labels(), loc="outside lower center", ncols=2)

# %%
# A controller that over-compensates the environment (an estimate ``Ke_hat`` above the
# joint's proportional gain plus the true stiffness) would drive the arm into the
# obstacle: :func:`~tendonarm.control.checks.check_scenario`, which the simulator runs
# first, refuses it with the field to change and how far.

over = tendonarm.make(
    "arm1x2", **{"controller.env_compensation": "fixed", "controller.Ke_hat": 8.0}
)
try:
    check_scenario(over)
except tendonarm.ParameterError as err:
    print(err)
