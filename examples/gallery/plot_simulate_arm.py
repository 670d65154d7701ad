"""
Simulate the one-joint arm
==========================

A preset is a frozen :class:`tendonarm.SystemParams`: ``arm1x2`` is the thesis's
one-joint arm driven by two tendons through SAT springs, pressing a Kelvin-Voigt
environment. :func:`tendonarm.make` builds it with the keys that differ (dotted names of
the parameter tree), :func:`tendonarm.simulate` runs the layered controller on it at
1 kHz, and the :class:`tendonarm.SimulationResult` keeps every logged channel with its
unit.
"""

import tendonarm

params = tendonarm.make("arm1x2", duration=4.0)
print(params.environment)
result = tendonarm.simulate(params, rng=1)
print(f"{result.time.size} samples, q(end) = {result['q'][-1, 0]:.4f} rad")

# %%
# The overview figure: the joint angle against its reference, the tendon tensions, the
# joint stiffness and the torques. Like every plotting function of tendonarm it returns
# the figure (it draws into ``fig=`` when given one) and never calls pyplot.

fig = result.plot()

# %%
# The two-joint, six-tendon arm
# -----------------------------
#
# ``arm2x6`` is the arm of the thesis's appendix B. Channels of several joints or tendons
# are columns of one array, time-major: ``result["q"]`` has shape ``(n_steps, 2)``.

result2 = tendonarm.simulate(tendonarm.make("arm2x6", duration=2.0), rng=1)
print(result2["q"].shape, result2.unit("q"))
fig2 = result2.plot()
