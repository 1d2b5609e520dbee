"""Fig. 2-style plots (matplotlib, Agg backend): every controller overlaid on one time axis.

Files written: ``wind_waves.png`` (hub wind and wave elevation), ``rotor_speed.png``,
``platform_pitch.png``, ``platform_pitch_rate.png``, ``blade_pitch.png``, and ``overview.png``
(all five panels stacked, like the paper's Fig. 2).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sim_python.runner import SimResult  # noqa: E402

PANELS = (
    ("rotor_speed.png", "rotor_speed_rpm", "rotor speed [rpm]"),
    ("platform_pitch.png", "platform_pitch_deg", "platform pitch [deg]"),
    ("platform_pitch_rate.png", "platform_pitch_rate_deg_s", "platform pitch rate [deg/s]"),
    ("blade_pitch.png", "blade_pitch_deg", "blade pitch [deg]"),
)


def _decim(r: SimResult, every: int):
    return r["t"][::every]


def write_plots(results: list[SimResult], out_dir: Path, every: int = 5) -> list[Path]:
    """Write the PNGs into ``out_dir``; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    first = results[0]
    t = _decim(first, every)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    a1.plot(t, first["wind_m_s"][::every], lw=0.7)
    a1.set_ylabel("hub wind [m/s]")
    a2.plot(t, first["wave_elev_m"][::every], lw=0.7)
    a2.set_ylabel("wave elevation [m]")
    a2.set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(out_dir / "wind_waves.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    for fname, key, label in PANELS:
        fig, ax = plt.subplots(figsize=(10, 3.2))
        for r in results:
            ax.plot(_decim(r, every), r[key][::every], lw=0.7, label=r.name)
        ax.set_ylabel(label)
        ax.set_xlabel("time [s]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        paths.append(out_dir / fname)
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    fig, axes = plt.subplots(5, 1, figsize=(10, 12), sharex=True)
    axes[0].plot(t, first["wind_m_s"][::every], lw=0.7, color="k")
    axes[0].set_ylabel("wind [m/s]")
    ax2 = axes[0].twinx()
    ax2.plot(t, first["wave_elev_m"][::every], lw=0.5, color="tab:cyan")
    ax2.set_ylabel("wave [m]")
    for ax, (_, key, label) in zip(axes[1:], PANELS):
        for r in results:
            ax.plot(_decim(r, every), r[key][::every], lw=0.7, label=r.name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(out_dir / "overview.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths
