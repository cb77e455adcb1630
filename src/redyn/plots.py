"""Figures of results (Matplotlib, no display needed): PNG and SVG beside the CSV tables."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from redyn.errors import refuse_existing  # noqa: E402
from redyn.io.files import save_figure  # noqa: E402


def save(fig, path: Path, overwrite: bool = False) -> list[Path]:
    """Write fig as path.png and path.svg; refuse to replace existing files."""
    out = [path.with_suffix(".png"), path.with_suffix(".svg")]
    refuse_existing(out, overwrite)
    try:
        for p in out:
            save_figure(fig, p, overwrite, dpi=130)
    finally:
        plt.close(fig)
    return out


def simulation_figure(result, title: str = ""):
    """Cylinder positions and velocities (as the paper's Fig. 8), chamber pressures, inputs."""
    names = result.actuators
    supply = getattr(result, "supply", {})
    rows = 5 if supply else 4
    fig, axes = plt.subplots(rows, len(names), figsize=(5.5 * len(names), 2.5 * rows),
                             sharex=True, squeeze=False)
    for i, name in enumerate(names):
        ax = axes[:, i]
        ax[0].plot(result.t, result.d[:, i], color="C0")
        ax[0].set_ylabel(f"d_{name} [m]")
        ax[0].set_title(f"cylinder '{name}'")
        ax[1].plot(result.t, result.ddot[:, i] * 1e3, color="C1")
        ax[1].set_ylabel("velocity [mm/s]")
        ax[2].plot(result.t, result.p_cap[:, i] / 1e6, label="cap side P1")
        ax[2].plot(result.t, result.p_rod[:, i] / 1e6, label="rod side P2")
        ax[2].set_ylabel("pressure [MPa]")
        ax[2].legend(loc="best", fontsize=8)
        ax[3].plot(result.t, result.u[:, i], color="C2")
        ax[3].set_ylabel("valve input u [V]")
        if supply:      # the supply line: its pressure (and p_LS), the flow this valve draws
            ax[4].plot(result.t, supply["p_supply"] / 1e6, label="supply p_s")
            if "p_ls" in supply:
                ax[4].plot(result.t, supply["p_ls"] / 1e6, "--", label="load sensing p_LS")
            ax[4].set_ylabel("supply [MPa]")
            twin = ax[4].twinx()
            twin.plot(result.t, supply["q_supply"][:, i] * 6e4, color="C3", lw=0.8,
                      label="drawn by this valve")
            twin.set_ylabel("drawn [L/min]")
            ax[4].legend(loc="best", fontsize=8)
        ax[-1].set_xlabel("t [s]")
        for a in ax:
            a.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
