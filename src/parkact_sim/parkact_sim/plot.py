"""The thesis's three plots of a run (figs 7.1-7.9): positions, applied voltage, current."""
from __future__ import annotations

from pathlib import Path


def write_plot(trace, log, path, title):
    """``trace``: columns ``t`` (s), ``cable``, ``runner`` (m), ``voltage`` (V), ``current`` (A);
    ``log``: ``(t_s, text)`` events, drawn as vertical lines. Writes a PNG to ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = trace["t"]
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    ax[0].plot(t, trace["cable"] * 1e3, label="cable")
    ax[0].plot(t, trace["runner"] * 1e3, label="drive runner", alpha=0.8)
    ax[0].set_ylabel("position [mm]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, trace["voltage"], color="tab:green")
    ax[1].set_ylabel("applied voltage [V]")
    ax[2].plot(t, trace["current"], color="tab:red")
    ax[2].set_ylabel("current [A]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        for te, _ in log:
            a.axvline(te, color="k", lw=0.5, alpha=0.4)
    ax[0].set_title(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_fit_plot(t, position_m, voltage_v, current_a, simulated: dict, path, title):
    """Identification and validation in the thesis's layout (figs 7.1-7.9): displacement,
    voltage, current, recorded against simulated. ``simulated``: label -> (position, current)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    ax[0].plot(t, position_m * 1e3, color="k", lw=1.0, label="recorded")
    ax[2].plot(t, current_a, color="k", lw=1.0, label="recorded")
    for label, (pos, cur) in simulated.items():
        ax[0].plot(t, pos * 1e3, lw=0.9, alpha=0.85, label=label)
        ax[2].plot(t, cur, lw=0.9, alpha=0.85, label=label)
    ax[0].set_ylabel("drive runner [mm]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, voltage_v, color="tab:green")
    ax[1].set_ylabel("commanded voltage [V]")
    ax[2].set_ylabel("current [A]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].set_title(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
