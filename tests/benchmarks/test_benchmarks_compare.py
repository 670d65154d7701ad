"""benchmarks/compare.py: the callgrind count it relies on, and the revision export."""

import shutil
import subprocess
from pathlib import Path

import pytest

from benchmarks.compare import _dumps, alternate, build_callgrind_lib, export, stats

ROOT = Path(__file__).resolve().parents[2]

_WORK = r"""
#include <stdio.h>
void ta_start(void); void ta_stop(void); void ta_dump(const char *label);
volatile double x = 1.0;
int main(void) {
    /* the first run is a warm-up (lazy bindings, first use of snprintf's paths),
       as compare_probe.py runs a short simulation uncounted before it counts */
    int ns[4] = {1000, 1000, 2000, 3000};  /* labels of one length */
    char label[32];
    for (int k = 0; k < 4; k++) {
        ta_start();
        for (int i = 0; i < ns[k]; i++) x = x * 1.0000001 + 1.0;
        snprintf(label, sizeof label, k ? "work-%d" : "warm-up-%d", ns[k]);
        ta_dump(label);
        ta_stop();
    }
    return 0;
}
"""


@pytest.mark.skipif(
    shutil.which("valgrind") is None or shutil.which("gcc") is None,
    reason="needs valgrind and gcc (apt-get install valgrind gcc)",
)
def test_instructions_per_iteration_are_exact_and_start_up_cancels(tmp_path):
    """Two run lengths differenced: one count per iteration from either pair, in every process."""
    lib = build_callgrind_lib(tmp_path)
    (tmp_path / "work.c").write_text(_WORK)
    exe = tmp_path / "work"
    subprocess.run(
        [
            "gcc",
            "-O1",
            "-o",
            str(exe),
            str(tmp_path / "work.c"),
            str(lib),
            f"-Wl,-rpath,{tmp_path}",
        ],
        check=True,
    )
    per_iteration = []
    for run in range(2):
        out = tmp_path / f"run{run}"
        out.mkdir()
        subprocess.run(
            ["valgrind", "--tool=callgrind", "--instr-atstart=no",
             f"--callgrind-out-file={out}/callgrind.out", str(exe)],
            check=True, capture_output=True,
        )  # fmt: skip
        c = _dumps(out)
        assert set(c) == {"warm-up-1000", "work-1000", "work-2000", "work-3000"}
        first = (c["work-2000"] - c["work-1000"]) / 1000
        second = (c["work-3000"] - c["work-2000"]) / 1000
        assert first == second and 2 <= first < 50  # a handful of instructions per iteration
        assert c["work-1000"] > 1000 * first  # the fixed part that the difference removes
        per_iteration.append(first)
    assert per_iteration[0] == per_iteration[1]
    assert stats(per_iteration)["spread"] == 0.0


def test_export_writes_the_tree_of_a_revision(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    sha = export("29cb5e4", tmp_path / "base")
    assert sha.startswith("29cb5e4")
    assert (tmp_path / "base" / "src" / "tendonarm" / "sim" / "kernel.py").is_file()
    assert not (tmp_path / "base" / "benchmarks" / "compare.py").exists()  # it is younger


def test_rounds_alternate_which_revision_goes_first():
    order = [(r, rev) for r, rev in alternate(["base", "head"], 3)]
    assert order == [(0, "base"), (0, "head"), (1, "head"), (1, "base"), (2, "base"), (2, "head")]


def test_the_table_gives_head_against_every_base_and_skips_what_a_revision_lacks(capsys):
    """Two bases and HEAD: ratios against each base; figures a base cannot measure (the
    Python round before Controller existed) are a dash, not an error."""
    from types import SimpleNamespace

    from benchmarks.compare import print_table, summarise

    revs = [SimpleNamespace(label=x, sha=x[-1] * 7) for x in ("base0", "base1", "head")]
    per = {"base0": {"loop": [10.0, 12.0], "simulate": [20.0, 20.0]},
           "base1": {"loop": [8.0, 8.0], "simulate": [16.0, 16.0]},
           "head": {"loop": [5.0, 6.0], "simulate": [10.0, 10.0]}}  # fmt: skip
    per["base0"]["round"] = [100.0, 100.0]
    per["head"]["round"] = [50.0, 50.0]
    rows = summarise({"instr": {"arm1x2": per}}, revs)
    by = {r["figure"]: r for r in rows}
    loop = by["arm1x2 loop instructions"]
    assert loop["ratio_base0"] == 5.5 / 11.0 and loop["ratio_base1"] == 5.5 / 8.0
    rnd = by["arm1x2 round from Python"]
    assert rnd["ratio_base0"] == 0.5 and "ratio_base1" not in rnd and "base1" not in rnd
    print_table(rows, revs)
    out = capsys.readouterr().out.splitlines()
    assert "head/base0" in out[0] and "head/base1" in out[0]
    line = next(x for x in out if x.startswith("arm1x2 round from Python"))
    assert line.split()[-2:] == ["0.500", "-"]


def test_derived_rows_pair_each_round_with_mujoco_and_the_batch_with_its_loop():
    """The acceptance rows: 1000 / us per period, round r of MuJoCo against round r of each
    revision's loop (not medians of medians), the batch's speed-up per round."""
    from types import SimpleNamespace

    from benchmarks.compare import summarise

    revs = [SimpleNamespace(label=x, sha=x[0] * 7) for x in ("base", "head")]
    loop = {"base": [2.0, 4.0], "head": [1.0, 2.0]}
    wall = {"arm2x6": {k: {"loop": v, "simulate": v, "loop_cpu": v, "simulate_cpu": v}
                       for k, v in loop.items()}}  # fmt: skip
    extra = {
        "mujoco": {"mujoco_euler_us": [3.0, 8.0], "mujoco_rk4_us": [9.0, 20.0]},
        "batch": {"head": {"batch_s": [10.0, 20.0], "loop_s": [50.0, 60.0]}},
    }
    by = {r["figure"]: r for r in summarise({"wall": wall, "extra": extra}, revs)}
    assert by["arm2x6 realtime factor"]["head"]["values"] == [1000.0, 500.0]
    assert by["arm2x6 loop / MuJoCo Euler"]["head"]["values"] == [3.0, 4.0]
    assert by["arm2x6 loop / MuJoCo RK4"]["base"]["values"] == [4.5, 5.0]
    assert "base" not in by["MuJoCo Euler plant only"]
    assert by["batch: speed-up over the loop"]["head"]["values"] == [5.0, 3.0]
    assert "base" not in by["batch_seconds (1000 x 15 s)"]
