"""
Identify a contact from a log
=============================

:func:`tendonarm.synthetic_contact_log` makes a log ``(t, q, tau)`` of a joint pressing a
Kelvin-Voigt environment ``tau = Ke (q - q_c) + De dq``, with a known truth, a 30 dB
torque noise and the thesis's encoder quantization. The identification that
``tendonarm identify`` runs, :func:`tendonarm.ident.identify_contact`, finds the contact
and fits the model; the least-squares fit :func:`tendonarm.fit_least_squares` shows its
prediction against the measurement.
"""

import numpy as np
from matplotlib.figure import Figure

import tendonarm
from tendonarm.ident import identify_contact

Ke, De = 3.449, 3.612  # [Nm/rad], [Nm s/rad]: the thesis's on-line result (6.2.5)
t, q, tau = tendonarm.synthetic_contact_log(Ke, De, duration=15.0, rng=3)

result = identify_contact(t, q, tau)
print(result.summary())

# %%
# The off-line least-squares fit on state-variable-filtered signals (thesis 5.3): the
# measured torque, the model's prediction and the residual.

fit = tendonarm.fit_least_squares(t, q, tau)
print(f"Ke = {fit.Ke:.4f} Nm/rad (truth {Ke}), De = {fit.De:.4f} Nm s/rad (truth {De})")
fig = fit.plot()

# %%
# Torque against angle: the samples and the identified law at zero velocity, the static
# part of the contact.

estimate = result.parameters()
fig_law = Figure(figsize=(6.0, 4.0), layout="constrained")
ax = fig_law.add_subplot()
ax.plot(q, tau, ".", ms=1, alpha=0.3, label="log")
grid = np.linspace(q.min(), q.max(), 50)
q_c = result.q_c or 0.0
ax.plot(grid, estimate["Ke"] * (grid - q_c), "k", label=f"Ke = {estimate['Ke']:.3f} Nm/rad")
ax.set(xlabel="joint angle q [rad]", ylabel="torque [Nm]", title="static part of the fit")
ax.legend()

# %%
# A recursive estimate over the same log
# --------------------------------------
#
# :func:`tendonarm.fit_recursive` runs recursive least squares with forgetting
# (``Tf`` = 1 s) through the log; the figure adds the tracks of Ke and De.

rls = tendonarm.fit_recursive(t, q, tau, method="svf-rls", Tf=1.0)
print(f"at the end: Ke = {rls.Ke:.4f}, De = {rls.De:.4f}")
fig_rls = rls.plot()
