"""Fingerprint what tendonarm computes, to show that a refactoring changed nothing.

Usage (from the repository root, with the package installed)::

    python scripts/fingerprint.py --real ../shared/real --out fp-before.json
    # ... change the code ...
    python scripts/fingerprint.py --real ../shared/real --out fp-after.json
    python scripts/fingerprint.py --compare fp-before.json fp-after.json

It records, each through the real command line in a subprocess:

- ``simulate``: the SHA-256 of every channel of ``log.parquet`` written with
  ``--precision double`` (float64, bit-exact) for both presets, the preset with
  on-line estimation and ``examples/press_object.toml``, beside the log's
  ``meta`` block without its wall times and versions;
- ``reproduce --quick``: ``results.json`` without wall times;
- ``identify --json``: the JSON of every log of ``../shared/real`` under the
  options of ``scripts/real_data_report.py``, and the exit code and stderr of
  every log of the bad-input corpus ``tests/data/bad/logs``.

``--compare`` prints each entry that differs and exits 1 if any does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Keys whose values are measurements of the machine, not results.
_VOLATILE = {
    "wall_time_s",
    "versions",
    "created",
    "elapsed_s",
    "python",
    "platform",
    "timing",
    "cpu_time_s",
    "wall_s",
    "hostname",
    "date",
}

#: family -> (folder, glob, (time, angle, torque), extra identify options)
_REAL = {
    "haptic": ("tue-1dof-haptic", "m2_*.csv", ("t_s", "theta_s_rad", "F_e_Nm"),
               ["--force-filter", "40"]),
    "damper": ("brfd-friction-damper", "brfd_*.csv", ("time_s", "position_m", "force_N"), []),
    "ankle": ("desr-prosthetic-ankle", "desr_*.csv", ("time_s", "angle_rad", "torque_Nm"), []),
    "sea": ("sea-torsion-spring", "kt-*.csv", ("time", "displacement", "torque_out"),
            ["--degrees", "--resample"]),
}  # fmt: skip

_SIMULATIONS = {
    "arm1x2": ["arm1x2"],
    "arm2x6": ["arm2x6"],
    "arm1x2_online": None,  # written into the temporary folder: the preset, estimating on-line
    "press_object": [str(ROOT / "examples" / "press_object.toml")],
}


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in _VOLATILE}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tendonarm", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        check=False,
    )


def _simulations(tmp: Path) -> dict:
    import pyarrow.parquet as pq

    out = {}
    online = tmp / "arm1x2_online.toml"
    online.write_text('preset = "arm1x2"\n[controller]\nenv_compensation = "online"\n')
    for name, args in _SIMULATIONS.items():
        args = args or [str(online)]
        folder = tmp / f"sim-{name}"
        proc = _cli(
            "simulate",
            *args,
            "--out",
            str(folder),
            "--precision",
            "double",
            "--no-figures",
            cwd=tmp,
        )
        if proc.returncode != 0:
            out[name] = {"returncode": proc.returncode, "stderr": proc.stderr.strip()}
            continue
        table = pq.read_table(folder / "log.parquet")
        channels = {
            col: hashlib.sha256(table.column(col).to_numpy().tobytes()).hexdigest()
            for col in table.column_names
        }
        meta = json.loads((folder / "log.json").read_text())
        out[name] = {"channels": channels, "log_json": _strip(meta)}
        print(f"simulate {name}: {len(channels)} channels", file=sys.stderr)
    return out


def _reproduce(tmp: Path) -> dict:
    proc = _cli("reproduce", "--quick", "--out", str(tmp / "report"), cwd=tmp)
    if proc.returncode != 0:
        return {"returncode": proc.returncode, "stderr": proc.stderr.strip()}
    print("reproduce --quick", file=sys.stderr)
    return _strip(json.loads((tmp / "report" / "results.json").read_text()))


def _identify(real: Path, tmp: Path) -> dict:
    out = {}
    for family, (folder, pattern, (t, q, tau), extra) in _REAL.items():
        for path in sorted((real / folder).glob(pattern)):
            for model in ("kv", "auto"):
                proc = _cli(
                    "identify",
                    str(path),
                    "--time",
                    t,
                    "--angle",
                    q,
                    "--torque",
                    tau,
                    "--offset",
                    "--model",
                    model,
                    "--json",
                    *extra,
                    cwd=tmp,
                )
                key = f"{family}/{path.name}/{model}"
                if proc.returncode == 0:
                    out[key] = _strip(json.loads(proc.stdout))
                else:
                    out[key] = {"returncode": proc.returncode, "stderr": proc.stderr.strip()}
        print(f"identify {family}", file=sys.stderr)
    for path in sorted((ROOT / "tests" / "data" / "bad" / "logs").glob("*.csv")):
        proc = _cli("identify", str(path), "--json", cwd=tmp)
        out[f"bad/{path.name}"] = {
            "returncode": proc.returncode,
            "stderr": proc.stderr.strip(),
            "stdout_sha256": hashlib.sha256(proc.stdout.encode()).hexdigest(),
        }
    return out


def _flatten(obj, prefix=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _flatten(v, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def compare(before: Path, after: Path) -> int:
    """Print every leaf that differs between two fingerprints; return 1 if any does."""
    a = dict(_flatten(json.loads(before.read_text())))
    b = dict(_flatten(json.loads(after.read_text())))
    differ = sorted(k for k in a.keys() | b.keys() if a.get(k, "<absent>") != b.get(k, "<absent>"))
    for k in differ:
        print(f"{k}: {a.get(k, '<absent>')!r} -> {b.get(k, '<absent>')!r}")
    print(f"{len(differ)} of {len(a.keys() | b.keys())} entries differ")
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real", type=Path, default=ROOT.parent / "shared" / "real")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--only", default="simulate,reproduce,identify")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    args = parser.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if args.out is None:
        parser.error("--out is required (or --compare BEFORE AFTER)")
    parts = set(args.only.split(","))
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        result = {}
        if "simulate" in parts:
            result["simulate"] = _simulations(tmp)
        if "reproduce" in parts:
            result["reproduce"] = _reproduce(tmp)
        if "identify" in parts:
            result["identify"] = _identify(args.real.resolve(), tmp)
    args.out.write_text(json.dumps(result, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
