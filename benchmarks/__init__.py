"""The developers' benchmark lab of tendonarm; not installed with the package.

Run from the root of a checkout:

- ``python -m benchmarks.external``: tendonarm against MuJoCo and padasip,
  measured in the same run (``pip install mujoco padasip``);
- ``python -m benchmarks.profile_loop``: the breakdown of a control period
  (plant derivative, controller step, heap layouts, sub-step accuracy, the RLS
  kernels, OpenBLAS threads) that the README's Speed section quotes;
- :mod:`benchmarks.mujoco_model`: the MJCF of a tendonarm plant for MuJoCo;
- ``python benchmarks/compare.py``: a base revision (default 29cb5e4) against HEAD in one
  run, alternating fresh processes (:mod:`benchmarks.compare_probe`), wall and CPU times,
  cold compile, peak RSS and instructions per control period under callgrind
  (docs/develop.md, "Comparing against main").

What a user measures on their own machine is ``tendonarm bench``
(:mod:`tendonarm.bench`).
"""
