"""The kernels' on-disk cache: in tendonarm's folder, without touching numba's configuration.

Each check runs in a fresh interpreter (the cache is per process) on one small
kernel, ``sat_force``, so that compiling it takes a fraction of a second.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tendonarm._jit import is_compiled

pytestmark = pytest.mark.skipif(not is_compiled(), reason="caching needs compiled kernels")

# prints numba's CACHE_DIR before and after the import, the kernel's cache folder and
# its hit and miss counts after one call; also compiles a numba function of another
# module with cache=True, which must keep numba's own locator (__pycache__ beside it)
_PROBE = textwrap.dedent(
    """
    import json, sys
    import numba
    before = numba.config.CACHE_DIR
    import tendonarm.sim
    from tendonarm.model.spring import sat_force
    sat_force(0.01, 5.0, 187.0, -5.0)
    sys.path.insert(0, sys.argv[1])
    import other_numba_user
    other_numba_user.twice(1.0)
    print(json.dumps({
        "before": before,
        "after": numba.config.CACHE_DIR,
        "cache_path": sat_force.stats.cache_path,
        "hits": sum(sat_force.stats.cache_hits.values()),
        "misses": sum(sat_force.stats.cache_misses.values()),
        "other_cache_path": other_numba_user.twice.stats.cache_path,
    }))
    """
)


def _run(tmp_path: Path, env_extra: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(env_extra)
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(tmp_path / "other")],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture()
def other_module(tmp_path):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "other_numba_user.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n"
    )
    return tmp_path


def test_import_leaves_numba_config_and_a_second_process_loads_from_the_cache(other_module):
    cache = other_module / "kernel-cache"
    first = _run(other_module, {"NUMBA_CACHE_DIR": str(cache)})
    second = _run(other_module, {"NUMBA_CACHE_DIR": str(cache)})
    for run in (first, second):
        # NUMBA_CACHE_DIR is read by numba itself at its import; tendonarm changes nothing
        assert run["after"] == run["before"] == str(cache)
        assert Path(run["cache_path"]).parent.parent == cache  # <cache>/<source hash>/<folder>
    assert (first["misses"], first["hits"]) == (1, 0)  # compiled, then saved
    assert (second["misses"], second["hits"]) == (0, 1)  # loaded, not compiled
    assert list(Path(first["cache_path"]).glob("spring.sat_force-*.nbi"))


def test_without_numba_cache_dir_kernels_cache_under_xdg_and_numba_keeps_its_default(
    other_module,
):
    xdg = other_module / "xdg"
    run = _run(other_module, {"XDG_CACHE_HOME": str(xdg)})
    assert run["before"] == run["after"] == ""  # numba's default: no CACHE_DIR
    assert Path(run["cache_path"]).is_relative_to(xdg / "tendonarm" / "numba")
    # the other module's function caches where numba puts it by default, not in ours
    assert Path(run["other_cache_path"]) == other_module / "other" / "__pycache__"


def test_an_unwritable_cache_folder_warns_once_and_the_kernels_still_run(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    probe = textwrap.dedent(
        """
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            from tendonarm.model.spring import sat_force
        print(sat_force(0.01, 5.0, 187.0, -5.0), sat_force.stats.cache_path)
        print(sum("cannot write its kernel cache" in str(w.message) for w in caught))
        """
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(blocker)}
    out = subprocess.run(
        [sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    value, path, warned = out.stdout.split()
    assert float(value) == pytest.approx(5.0 * (math.exp(187.0 * 0.01) - 1.0), rel=1e-12)
    assert path == "None" and warned == "1"  # one warning for all the module's kernels


def test_the_cache_key_covers_every_module_a_kernel_reads_globals_from():
    """Layout constants live in modules without kernels (control/spec.py, _layout.py): a
    change there must start a fresh cache, since a kernel freezes the globals it reads."""
    from tendonarm import _jit

    names = {p.relative_to(_jit._PACKAGE).as_posix() for p in _jit._kernel_sources()}
    assert {"control/stack.py", "sim/kernel.py", "_jit.py"} <= names  # kernels and this one
    assert {"_layout.py", "control/spec.py", "model/params.py"} <= names  # imported by them
    assert not {"cli/simulate.py", "report/html.py", "__init__.py"} & names  # no kernel reads


@pytest.mark.skipif(not is_compiled(), reason="compiles in a subprocess")
def test_a_kernel_compiled_not_loaded_says_so_on_stderr_with_its_time(tmp_path):
    """One line when a kernel starts compiling and one with its time; nothing when it is
    loaded from the cache, nothing with TENDONARM_COMPILE_NOTICE=0."""
    code = "from tendonarm.ident import RecursiveLeastSquares as R; R(2).update([1.0, 0.5], 1.0)"

    def run(flag: str) -> str:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "TENDONARM_COMPILE_NOTICE": flag}
        env.pop("NUMBA_DISABLE_JIT", None)
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return r.stderr

    first = run("1").splitlines()
    assert first[0].startswith("tendonarm: compiling rls2_update (ident.recursive.rls_kernels)")
    assert str(tmp_path) in first[0]
    assert len(first) == 2
    assert re.fullmatch(r"tendonarm: compiled rls2_update in \d+\.\d s", first[1])
    assert run("1") == ""  # from the cache
    for f in tmp_path.rglob("*rls2_update*"):
        f.unlink()
    assert run("0") == ""


def test_call_at_calls_through_the_address_without_linking_the_callee():
    """``call_at`` equals a direct call; the caller's machine code does not hold the callee."""
    import numba
    import numpy as np
    from numba.core.errors import TypingError

    from tendonarm._jit import call_at, native_address

    @numba.njit(_nrt=False)
    def scaled_sum(k, x):
        s = 0.0
        for i in range(x.shape[0]):
            s += k * x[i]
        return s

    @numba.njit(_nrt=False)
    def through(address, x):
        return call_at(scaled_sum, address, 3.0, x) + call_at(scaled_sum, address, -1.0, x)

    x = np.array([0.5, 1.5, 4.0])
    address = native_address(scaled_sum, (1.0, x))
    assert address > 0
    assert through(address, x) == scaled_sum(3.0, x) + scaled_sum(-1.0, x) == 12.0
    (caller,) = through.overloads.values()
    defined = [ln for ln in caller.library.get_llvm_str().splitlines() if ln.startswith("define")]
    assert not any("scaled_sum" in ln for ln in defined) and len(defined) >= 1
    with pytest.raises(TypingError, match="C-contiguous writable aligned"):
        through(address, np.arange(6.0)[::2])
