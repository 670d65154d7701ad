"""Figures of simulated runs and of the SAT spring.

Every function takes ``ax=None`` or ``fig=None``, returns the Figure, never
calls ``plt.show()`` and never touches global rcParams: figures are made with
:class:`matplotlib.figure.Figure` directly, so plotting works headless and
in threads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tendonarm.io.atomic import atomic_file

__all__ = [
    "plot_dob_comparison",
    "plot_environment",
    "plot_hysteresis_loop",
    "plot_simulation",
    "plot_stiffness",
    "plot_tensions",
    "plot_tracking",
    "save_figure",
    "save_simulation_figures",
]


# Margins [in] around and between the axes of the figures made here, instead of a layout
# engine: constrained layout measures every tick label, legend and title in an extra draw
# before each save, a quarter of the figures' cost in `tendonarm simulate`. Only the y tick
# labels vary in width from run to run; they are measured (:func:`_ytick_label_width`) and
# the left margin and the gap between columns follow. Below the bottom row: x tick labels
# and one line of label (inner rows share x and show no tick labels); on top, a title.
_BOTTOM, _TOP, _RIGHT, _HGAP = 0.55, 0.45, 0.2, 0.25
_YLABEL = 0.4  # tick marks, pads, a one-line y label and the figure's edge beside it [in]
_OVERHANG = 0.1  # half of the x tick label at the right end of the column before [in]


def _ytick_label_width(fig: Figure) -> float:
    """Width of the widest y tick label among the figure's axes, as they will be drawn [in]."""
    import matplotlib
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    renderer = RendererAgg(1, 1, 72)  # at 72 dpi one pixel is one point
    prop = FontProperties(size=matplotlib.rcParams["ytick.labelsize"])
    widest = 0.0
    for a in fig.axes:
        lo, hi = sorted(a.yaxis.get_view_interval())
        tol = 1e-9 * (hi - lo)
        locs = [v for v in a.yaxis.get_majorticklocs() if lo - tol <= v <= hi + tol]
        for text in a.yaxis.get_major_formatter().format_ticks(locs):
            if text:
                w, _, _ = renderer.get_text_width_height_descent(text, prop, ismath=False)
                widest = max(widest, w / 72.0)
    return widest


def _place_axes(fig: Figure, nrows: int, ncols: int) -> None:
    """Position the figure's ``nrows x ncols`` grid of axes (call after plotting)."""
    W, H = fig.get_size_inches()
    left = _ytick_label_width(fig) + _YLABEL
    wgap = left + _OVERHANG
    aw = (W - left - _RIGHT - (ncols - 1) * wgap) / ncols  # one axes' width [in]
    ah = (H - _BOTTOM - _TOP - (nrows - 1) * _HGAP) / nrows
    fig.subplots_adjust(
        left=left / W,
        right=1.0 - _RIGHT / W,
        bottom=_BOTTOM / H,
        top=1.0 - _TOP / H,
        wspace=wgap / aw,
        hspace=_HGAP / ah,
    )


def _new_axes(ax, nrows=1, ncols=1, figsize=(7.0, 4.0), **kw):
    """``(fig, axes)``: the caller's axes, or a new Figure to be placed by :func:`_place_axes`."""
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize)
    axes = fig.subplots(nrows, ncols, **kw)
    return fig, axes


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG atomically (no half-written image on interrupt).

    zlib level 1 instead of PIL's 6: the files are about 15 % larger and written
    in two thirds of the time.
    """
    path = Path(path)
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    return path


_REF = {"linestyle": "--", "color": "k"}
_SUBSCRIPT = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _sub(k: int) -> str:
    """``k`` in subscript digits.

    The simulation figures write symbols in Unicode (DejaVu Sans has every
    glyph used), not mathtext: the first mathtext label of a process costs
    0.2 s of parser and font set-up, a tenth of ``tendonarm simulate``.
    """
    return str(k).translate(_SUBSCRIPT)


_SIM = {"color": "C0"}


def _channel_grid(
    res, ax, count, ncols, width, row_height, series, ylabel, title, legend_everywhere
):
    """One panel per numbered channel (joint, tendon, stiffness entry) against time.

    ``series`` is a list of ``(channel, style, label)``: ``channel`` and
    ``label`` are formatted with ``i`` (1-based), ``style`` goes to ``plot``.
    """
    nrows = int(np.ceil(count / ncols))
    fig, axes = _new_axes(
        ax, nrows, ncols, figsize=(width, row_height(nrows)), sharex=True, squeeze=False
    )
    axes = np.atleast_1d(axes).ravel() if ax is None else [ax] * count
    for k in range(count):
        a = axes[k]
        for channel, style, label in series:
            a.plot(res.time, res[channel.format(i=k + 1)], label=label.format(i=k + 1), **style)
        a.set_ylabel(ylabel.format(i=k + 1))
        a.grid(True, alpha=0.3)
        if legend_everywhere:
            a.legend(loc="best", fontsize=8)
    if not legend_everywhere:
        axes[0].legend(loc="best", fontsize=8)
    for a in axes[-ncols:]:
        a.set_xlabel("time [s]")
    fig.suptitle(f"{res.params.name}: {title}")
    if ax is None:
        _place_axes(fig, nrows, ncols)
    return fig


def plot_tracking(res, ax=None):
    """Joint angles: reference ``q^d`` against the simulated ``q`` [rad]."""
    series = [
        ("q_ref_{i}", {**_REF, "lw": 1.2}, "ref qᵈ"),
        ("q_{i}", {**_SIM, "lw": 1.2}, "sim q"),
    ]
    return _channel_grid(
        res,
        ax,
        res.params.n_joints,
        1,
        7.0,
        lambda n: 2.2 + 1.6 * n,
        series,
        "joint {i} angle [rad]",
        "joint angle, reference vs simulated",
        True,
    )


def plot_tensions(res, ax=None):
    """Tendon tensions: command ``f^d``, observer ``f_hat`` and the true ``f`` [N]."""
    series = [
        ("f_ref_{i}", {**_REF, "lw": 1.0}, "ref fᵈ"),
        ("f_{i}", {**_SIM, "lw": 1.0}, "sim f"),
        ("f_hat_{i}", {"linestyle": ":", "color": "C1", "lw": 1.0}, "RFOB f̂"),
    ]
    return _tendon_grid(res, ax, series, "tendon {i} [N]", "tendon tension")


def _tendon_grid(res, ax, series, ylabel, title):
    """:func:`_channel_grid` with one panel per tendon, two columns beyond two tendons."""
    M = res.params.n_tendons
    return _channel_grid(
        res, ax, M, 2 if M > 2 else 1, 8.0, lambda n: 1.8 + 1.5 * n, series, ylabel, title, False
    )


def plot_stiffness(res, ax=None, *, springs: bool = True):
    """Spring stiffness ``z`` (ref ``c f^d + d`` vs simulated) or joint stiffness ``s_j``."""
    if springs:
        series = [("z_ref_{i}", {**_REF, "lw": 1.0}, "ref"), ("z_{i}", {**_SIM, "lw": 1.0}, "sim")]
        title = "spring stiffness, reference vs simulated"
        return _tendon_grid(res, ax, series, "spring {i} [N/m]", title)
    S = res.params.n_joints * (res.params.n_joints + 1) // 2
    series = [
        ("s_ref_{i}", {**_REF, "lw": 1.0}, "ref sᵈ"),
        ("s_{i}", {**_SIM, "lw": 1.0}, "sim s"),
    ]
    return _channel_grid(
        res,
        ax,
        S,
        1,
        7.0,
        lambda n: 1.8 + 1.5 * n,
        series,
        "joint stiffness {i} [Nm/rad]",
        "joint stiffness",
        True,
    )


def plot_simulation(res, fig=None):
    """Four-panel overview: joint angles, tensions, joint stiffness, motor torques."""
    own = fig is None
    if own:
        fig = Figure(figsize=(10.0, 7.0))
    axes = fig.subplots(2, 2, sharex=True)
    N, M = res.params.n_joints, res.params.n_tendons
    a = axes[0, 0]
    for j in range(N):
        a.plot(
            res.time, res[f"q_ref_{j + 1}"], "--", color=f"C{j}", lw=1.0, label=f"qᵈ{_sub(j + 1)}"
        )
        a.plot(res.time, res[f"q_{j + 1}"], color=f"C{j}", lw=1.2, label=f"q{_sub(j + 1)}")
    a.set_ylabel("joint angle [rad]")
    a.legend(fontsize=8, ncols=2)
    a = axes[0, 1]
    for i in range(M):
        a.plot(res.time, res[f"f_{i + 1}"], color=f"C{i}", lw=1.0, label=f"f{_sub(i + 1)}")
        a.plot(res.time, res[f"f_ref_{i + 1}"], "--", color=f"C{i}", lw=0.8)
    a.set_ylabel("tension [N] (dashed: command)")
    a.legend(fontsize=7, ncols=3)
    a = axes[1, 0]
    S = N * (N + 1) // 2
    for k in range(S):
        a.plot(res.time, res[f"s_{k + 1}"], color=f"C{k}", lw=1.0, label=f"s{_sub(k + 1)}")
        a.plot(res.time, res[f"s_ref_{k + 1}"], "--", color=f"C{k}", lw=0.8)
    a.set_ylabel("joint stiffness [Nm/rad] (dashed: ref)")
    a.set_xlabel("time [s]")
    a.legend(fontsize=8)
    a = axes[1, 1]
    for i in range(M):
        a.plot(res.time, res[f"tau_m_{i + 1}"], color=f"C{i}", lw=0.8, label=f"τ{_sub(i + 1)}")
    a.set_ylabel("motor torque [Nm]")
    a.set_xlabel("time [s]")
    a.legend(fontsize=7, ncols=3)
    for a in axes.ravel():
        a.grid(True, alpha=0.3)
    fig.suptitle(f"{res.params.name}: closed-loop simulation")
    if own:
        _place_axes(fig, 2, 2)
    return fig


def plot_environment(res, ax=None):
    """External torque: true ``tau_ext`` and the force sensor's reading [Nm]."""
    fig, a = _new_axes(ax)
    j = res.params.environment.joint if res.params.environment.kind == "joint" else 0
    a.plot(res.time, res[f"tau_ext_meas_{j + 1}"], color="0.6", lw=0.6, label="measured")
    a.plot(res.time, res[f"tau_ext_{j + 1}"], color="C3", lw=1.2, label="true")
    a.set_xlabel("time [s]")
    a.set_ylabel(f"external torque, joint {j + 1} [Nm]")
    a.grid(True, alpha=0.3)
    a.legend()
    a.set_title(f"{res.params.name}: environment torque")
    if ax is None:
        _place_axes(fig, 1, 1)
    return fig


def save_simulation_figures(res, directory: str | Path) -> list[Path]:
    """Write the standard figures of a run as PNGs into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    figs = {
        "overview.png": plot_simulation,
        "joint_tracking.png": plot_tracking,
        "tensions.png": plot_tensions,
        "spring_stiffness.png": plot_stiffness,
        "joint_stiffness.png": lambda r: plot_stiffness(r, springs=False),
    }
    if res.params.environment.kind != "none":
        figs["environment.png"] = plot_environment
    if res.params.hysteresis.enabled:
        figs["spring_hysteresis.png"] = lambda r: plot_hysteresis_loop(r.params)
    import gc

    paths = []
    # a Figure is a web of reference cycles that only the collector frees: collect each one
    # (and its rendered canvas) once saved, so that the figures of a run never hold more
    # memory than one of them. Freezing what exists first (numba, matplotlib: a million
    # objects) makes each collection scan only the figure's objects (ms, not 0.2 s).
    gc.freeze()
    try:
        for name, draw in figs.items():
            paths.append(save_figure(draw(res), directory / name))
            gc.collect()
    finally:
        gc.unfreeze()
    return paths


def plot_hysteresis_loop(params, ax=None, *, tendon: int = 0, l_max: float | None = None):
    """The plant spring's hysteresis loop against the controller's approximation (Figure 2.4).

    Parameters
    ----------
    params : SystemParams
    tendon : int
        Which spring.
    l_max : float, optional
        Largest elongation [m]; default: where the approximation reaches f_max.
    """
    from tendonarm.model.spring import ExponentialSpring, HystereticSpring, hysteresis_loop

    approx = ExponentialSpring(params.controller.spring)
    plant = HystereticSpring(params.plant_spring, params.hysteresis)
    if l_max is None:
        l_max = float(approx.inverse(np.full(params.n_tendons, params.f_max))[tendon])
    l, f = hysteresis_loop(plant, np.full(params.n_tendons, l_max), n=600, cycles=1)
    n = l.shape[0] // 2
    fig, a = _new_axes(ax, figsize=(6.0, 4.5))
    mm = 1e3
    a.plot(l[:n, tendon] * mm, f[:n, tendon], color="C3", lw=1.5, label="plant, stretching")
    a.plot(l[n:, tendon] * mm, f[n:, tendon], color="C0", lw=1.5, label="plant, shrinking")
    grid = np.linspace(0, l_max, 200)
    fa = approx.force(np.tile(grid[:, None], (1, params.n_tendons)))[:, tendon]
    a.plot(grid * mm, fa, "--", color="k", lw=1.2, label="approximation fₐ(l)")
    a.set_xlabel("spring elongation l [mm]")
    a.set_ylabel("tension f [N]")
    a.set_title(f"SAT spring {tendon + 1}: characteristic and approximation")
    a.grid(True, alpha=0.3)
    a.legend()
    if ax is None:
        _place_axes(fig, 1, 1)
    return fig


def plot_dob_comparison(with_dob, without_dob, ax=None, *, tendon: int = 0):
    """Tension of one tendon with the disturbance observer on and off, against the command [N]."""
    fig, a = _new_axes(ax, figsize=(8.0, 4.2))
    t = with_dob.time
    a.plot(t, with_dob[f"f_ref_{tendon + 1}"], "--", color="k", lw=1.2, label="command $f^d$")
    a.plot(t, without_dob[f"f_{tendon + 1}"], color="C3", lw=1.0, label="DOB off")
    a.plot(t, with_dob[f"f_{tendon + 1}"], color="C0", lw=1.0, label="DOB on")
    a.set_xlabel("time [s]")
    a.set_ylabel(f"tendon {tendon + 1} tension [N]")
    a.set_title("Equivalent tension control: disturbance observer on vs off")
    a.grid(True, alpha=0.3)
    a.legend()
    if ax is None:
        _place_axes(fig, 1, 1)
    return fig
