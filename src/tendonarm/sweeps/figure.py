"""The summary figure of a sweep: lines over a 1-D grid, a heat map over a 2-D grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_sweep", "save_summary"]

_LABELS = {
    "rms_q_error": "RMS joint tracking error [rad]",
    "max_abs_tau_m": "largest |motor torque| [Nm]",
    "Ke_hat_final": "final on-line estimate of Ke",
}


def _numeric(values) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def plot_sweep(
    df, keys: list[str], *, metric: str = "rms_q_error", units: dict | None = None, fig=None
):
    """Summary of a sweep's rows ``df`` over its grid ``keys``; returns the Figure.

    One key: ``metric`` and the largest motor torque against it, one marker per
    seed and the mean over seeds as a line; two keys: a heat map of the mean of
    ``metric`` over the seeds (diverged cells marked); more keys: ``metric`` per
    run. Diverged runs are drawn as red crosses. ``units`` maps grid keys to
    their units, shown in the axis labels.
    """
    from matplotlib.figure import Figure

    units = units or {}

    def label(key: str) -> str:
        return f"{key} [{units[key]}]" if units.get(key) else key

    ok = ~df["diverged"].to_numpy(dtype=bool)
    if len(keys) == 1:
        key = keys[0]
        fig = fig or Figure(figsize=(9.0, 3.8), layout="constrained")
        axes = fig.subplots(1, 2)
        levels = list(dict.fromkeys(df[key]))
        xs = np.asarray(levels, dtype=float) if _numeric(levels) else np.arange(len(levels))
        where = {v: x for v, x in zip(levels, xs, strict=True)}
        x_run = np.array([where[v] for v in df[key]])
        for a, m in zip(axes, (metric, "max_abs_tau_m"), strict=True):
            y = df[m].to_numpy(dtype=float)
            a.plot(x_run[ok], y[ok], "o", ms=4, alpha=0.6, color="C0", label="one seed")
            mean = [
                np.nanmean(y[ok & (x_run == x)]) if np.any(ok & (x_run == x)) else np.nan
                for x in xs
            ]
            a.plot(xs, mean, "-", color="C0", lw=1.5, label="mean over seeds")
            if np.any(~ok):
                a.plot(x_run[~ok], np.zeros((~ok).sum()), "x", color="C3", label="diverged")
            a.set_xlabel(label(key))
            a.set_ylabel(_LABELS.get(m, m))
            if not _numeric(levels):
                a.set_xticks(xs, [str(v) for v in levels])
            a.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"sweep over {key}: {len(df)} runs")
        return fig
    fig = fig or Figure(figsize=(6.5, 5.0), layout="constrained")
    a = fig.subplots()
    if len(keys) == 2:
        kx, ky = keys
        lx, ly = list(dict.fromkeys(df[kx])), list(dict.fromkeys(df[ky]))
        z = np.full((len(ly), len(lx)), np.nan)
        bad = np.zeros_like(z, dtype=bool)
        for j, vy in enumerate(ly):
            for i, vx in enumerate(lx):
                sel = (df[kx] == vx).to_numpy() & (df[ky] == vy).to_numpy()
                if np.any(sel & ok):
                    z[j, i] = np.mean(df[metric].to_numpy(dtype=float)[sel & ok])
                bad[j, i] = bool(np.any(sel & ~ok))
        im = a.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        a.set_xticks(range(len(lx)), [f"{v:g}" if _numeric([v]) else str(v) for v in lx])
        a.set_yticks(range(len(ly)), [f"{v:g}" if _numeric([v]) else str(v) for v in ly])
        jj, ii = np.nonzero(bad)
        if jj.size:
            a.plot(ii, jj, "x", color="C3", ms=10, mew=2, label="a seed diverged")
            a.legend(fontsize=8, loc="upper right")
        a.set_xlabel(label(kx))
        a.set_ylabel(label(ky))
        fig.colorbar(im, ax=a, label=f"{_LABELS.get(metric, metric)}, mean over seeds")
        fig.suptitle(f"sweep over {kx} x {ky}: {len(df)} runs")
        return fig
    y = df[metric].to_numpy(dtype=float)
    n = np.arange(len(df))
    a.plot(n[ok], y[ok], "o", ms=3, label="run")
    if np.any(~ok):
        a.plot(n[~ok], np.zeros((~ok).sum()), "x", color="C3", label="diverged")
    a.set_xlabel(f"run (grid of {', '.join(keys)})")
    a.set_ylabel(_LABELS.get(metric, metric))
    a.grid(True, alpha=0.3)
    a.legend(fontsize=8)
    fig.suptitle(f"sweep: {len(df)} runs")
    return fig


def save_summary(fig, path: str | Path) -> Path:
    """Save the summary figure as PNG, atomically."""
    from tendonarm.plotting import save_figure

    return save_figure(fig, path)
