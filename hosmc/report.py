"""The main job's report: Table I beside the paper's numbers, and the prose around the figures."""

from __future__ import annotations

from typing import Any

from sim_python.metrics import PAPER_TABLE1, ROTOR_SPEED_LIMIT_RPM, TABLE1_KEYS, overspeeds

LABELS = {"rotor_speed_rpm": "rotor speed [rpm]", "platform_pitch_deg": "platform pitch [deg]",
          "platform_pitch_rate_deg_s": "platform pitch rate [deg/s]"}


def table_one(sim: dict[str, Any], labels: list[str], sil: dict[str, Any], fmt: str) -> str:
    """Table I: every in-process controller and the default law's generated C over SIL (SIL runs
    the default FOWT spec), beside the paper."""
    paper = [PAPER_TABLE1["baseline"], PAPER_TABLE1["rbfnn-hosmc"]]
    cols = list(zip(labels, sim["controllers"].values()))
    cols.append((f"default law, generated C ({fmt}) over SIL", next(iter(sil["controllers"].values()))))
    rows = ["| quantity | " + " | ".join(c for c, _ in cols) + " | paper baseline | paper RBFNN-HOSMC |",
            "|---|" + "---|" * (len(cols) + 2)]
    for key in TABLE1_KEYS:
        for stat in ("mean", "std"):
            rows.append(f"| {stat} {LABELS[key]} | " + " | ".join(f"{m[key][stat]:.4g}" for _, m in cols)
                        + " | " + " | ".join(f"{p[key][stat]:.4g}" for p in paper) + " |")
    rows.append("| blade-pitch travel [deg] | " + " | ".join(f"{m['blade_pitch_travel_deg']:.4g}" for _, m in cols)
                + " | - | - |")
    rows.append(f"| rotor speed max [rpm] (overspeed limit {ROTOR_SPEED_LIMIT_RPM:.2f}) | "
                + " | ".join(f"{m['rotor_speed_rpm']['max']:.4g}" + (" OVERSPEED" if overspeeds(m) else "")
                             for _, m in cols) + " | - | - |")
    return "\n".join(rows)
