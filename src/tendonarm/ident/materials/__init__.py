"""Identify a material, not a run: hysteretic contact laws fitted to one or several trials.

- :mod:`.models`: the laws (a standard linear solid; Hunt-Crossley with a separate
  unloading law), their physical bounds and references;
- :mod:`.fit`: :func:`fit_material`, the bounded fit of one law with per-segment
  surface angles, sandwich intervals and the list of what is not determined;
- :mod:`.intervals`: the sandwich covariance for coloured residuals;
- :mod:`.joint`: :func:`fit_runs`, several trials of one material fitted together,
  leave-one-run-out spread and a consistency test;
- :mod:`.data`: the contact samples of a log or of a ``ContactIdentification``;
- :mod:`.bound`: :func:`~.bound.two_branch_bound`, what a law of the penetration with a
  loading and an unloading branch could explain (the "data limit" note of ``identify``);
- :mod:`.inloop`: :func:`~.inloop.judge_inloop`, the controller's on-line estimate judged;
- :mod:`.synthetic`: seeded logs of each law with the TU/e lever's noise.

Not yet behind ``tendonarm identify`` (docs/develop.md, "The identification's layout").
"""

from tendonarm.ident.materials.fit import MaterialFit, fit_material
from tendonarm.ident.materials.joint import JointFit, fit_runs, identify_runs
from tendonarm.ident.materials.models import MATERIAL_MODELS, material_force, stiffness_at

__all__ = [
    "MATERIAL_MODELS",
    "JointFit",
    "MaterialFit",
    "fit_material",
    "fit_runs",
    "identify_runs",
    "material_force",
    "stiffness_at",
]
