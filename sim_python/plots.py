"""Fig. 2-style plots (matplotlib, Agg backend): every controller overlaid on one time axis;
and the campaign figures (write_campaign_plots).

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


CAMPAIGN_PANELS = (
    ("rotor_speed_std_rpm", "rotor speed std [rpm]"),
    ("platform_pitch_std_deg", "platform pitch std [deg]"),
    ("blade_pitch_travel_deg", "blade-pitch travel [deg]"),
    ("actuator_duty_cycle", "actuator duty cycle [-]"),
    ("thrust_del_kn", "rotor thrust DEL, m = 4 [kN]"),
    ("gen_power_std_mw", "power std [MW]"),
)
_MARKERS = "osD^vP*Xh<>"


def tradeoff_points(tab: dict) -> dict[str, tuple[float, float]]:
    """Each controller's point of the trade-off figure: (blade-pitch travel [deg], rotor-speed
    std [rpm]), each the mean over the wind speeds of the per-wind means over the seeds."""
    pts: dict[str, tuple[float, float]] = {}
    for n in dict.fromkeys(r["controller"] for r in tab["rows"]):
        rs = [r for r in tab["rows"] if r["controller"] == n
              and r.get("blade_pitch_travel_deg") and r.get("rotor_speed_std_rpm")]
        if rs:
            pts[n] = (sum(r["blade_pitch_travel_deg"]["mean"] for r in rs) / len(rs),
                      sum(r["rotor_speed_std_rpm"]["mean"] for r in rs) / len(rs))
    return pts


def write_campaign_plots(tab: dict, out_dir: Path) -> list[Path]:
    """``campaign_stats.png`` (a panel per statistic against the wind speed, a line per
    controller, bars the seeds' min..max) and ``tradeoff.png`` (rotor-speed std against
    blade-pitch travel: a colour per controller, a marker per wind speed, and each controller's
    mean over the wind speeds as one large named point, :func:`tradeoff_points`) from a campaign
    table (sim_python.campaign.aggregate)."""
    rows = tab["rows"]
    names = list(dict.fromkeys(r["controller"] for r in rows))
    winds = sorted({r["wind_speed_m_s"] for r in rows})
    colors = {n: f"C{i % 10}" for i, n in enumerate(names)}
    paths: list[Path] = []
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    for ax, (col, label) in zip(axes.ravel(), CAMPAIGN_PANELS):
        for n in names:
            pts = [(r["wind_speed_m_s"], r[col]) for r in rows if r["controller"] == n and r.get(col)]
            if not pts:
                continue
            x = [p[0] for p in pts]
            y = [p[1]["mean"] for p in pts]
            err = [[p[1]["mean"] - p[1]["min"] for p in pts], [p[1]["max"] - p[1]["mean"] for p in pts]]
            ax.errorbar(x, y, yerr=err, marker="o", ms=4, lw=1, capsize=3, color=colors[n], label=n)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("mean wind speed [m/s]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    paths.append(out_dir / "campaign_stats.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 6))
    for r in rows:
        sx, sy = r.get("blade_pitch_travel_deg"), r.get("rotor_speed_std_rpm")
        if not sx or not sy:
            continue
        ax.scatter(sx["mean"], sy["mean"], color=colors[r["controller"]],
                   marker=_MARKERS[winds.index(r["wind_speed_m_s"]) % len(_MARKERS)], s=55)
    from matplotlib.lines import Line2D

    # every controller as one point: its mean over the wind speeds (large, ringed, named)
    for i, (n, (tx, sy)) in enumerate(tradeoff_points(tab).items()):
        ax.scatter(tx, sy, color=colors[n], marker="o", s=180, edgecolors="k", linewidths=1.5, zorder=3)
        ax.annotate(n, (tx, sy), textcoords="offset points", xytext=(8, 6 if i % 2 == 0 else -14), fontsize=8)
    handles = [Line2D([], [], color=colors[n], marker="o", ls="", label=n) for n in names]
    handles += [Line2D([], [], color="0.4", marker=_MARKERS[i % len(_MARKERS)], ls="", label=f"{v:g} m/s")
                for i, v in enumerate(winds)]
    handles.append(Line2D([], [], color="w", marker="o", markeredgecolor="k", ms=11, ls="",
                          label="mean over the wind speeds"))
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_xscale("log")
    ax.set_xlabel("blade-pitch travel [deg] (mean over seeds)")
    ax.set_ylabel("rotor-speed std [rpm] (mean over seeds)")
    ax.set_title("regulation against actuator use: lower left is better")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    paths.append(out_dir / "tradeoff.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
