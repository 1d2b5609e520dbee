"""`make sweep` and `make ablation`: the issue-11 campaign, the network ablation, the report.

    python -m hosmc.sweep_job campaign --out out/sweep [--wind-speeds ..] [--seeds ..] [--duration S] [--jobs N]
    python -m hosmc.sweep_job ablation --out out/sweep [same options]
    python -m hosmc.sweep_job report --out out/sweep

``campaign`` runs ``hosmc sweep`` (the command line is printed and written into the report)
with :data:`CONTROLLERS`, the one list of the controllers the campaign compares, on the
nominal plant. ``ablation`` runs the network-on / network-off pair :data:`DESIGN` on the plant
of each :data:`MISMODELLED` case (``hosmc sweep --plant ...``, one campaign per case, under
``ablation/``; the nominal rows are the campaign's when it ran with the same settings, else
the nominal case runs too) and writes ``ablation.md`` / ``ablation.json``: rotor-speed std
with and without the network, the change, the travel, and the network's share RMS(u_NN) /
RMS(u0). ``report`` writes ``report.md``, the section the main report or the README includes:
the command, the design against ROSCO per wind speed (the issue's goals), the trade-off figure,
the whole campaign table and, when it ran, the ablation. Both ``campaign`` and ``ablation``
end by writing the report.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from pathlib import Path
from typing import Any, Sequence

from sim_python.baseline import GeneratorTorqueLaw
from sim_python.plots import tradeoff_points

DESIGN = ("hosmc-design:nn", "hosmc-design:default")
"""the region-3 design with its network on, and off (the ablation pair): the float64 prototype
(sim_python.hosmc_design; the shipped spec has the network off and its generated C equals the
prototype to 1e-9 in closed loop)"""
PAPER_LAW = "rbfnn-hosmc-c:q,spec=fowt_r3.toml"
DEFAULT_LAW = "rbfnn-hosmc-c:q"
CONTROLLERS: tuple[str, ...] = ("baseline", "rosco", PAPER_LAW, DEFAULT_LAW, DESIGN[0])
"""what the campaign compares (registry texts, also the names in the tables)"""
BASELINE, ROSCO = "baseline", "rosco"
DESCRIPTIONS = {
    "baseline": "Jonkman's gain-scheduled PI (OC3 floating gains)",
    "rosco": "ROSCO 2.10.6's libdiscon.so with its NREL-5MW DISCON.IN (the rosco wheel)",
    PAPER_LAW: "the paper's law (explicit r = 3 RBFNN-HOSMC), the generated C in fixed point",
    DEFAULT_LAW: "the default law (fowt_r2_implicit.toml: implicit r = 2, schedule, filters, no network), "
                 "the generated C in fixed point",
    DESIGN[0]: "the region-3 design's float64 prototype with the network on ('nn' setting)",
    DESIGN[1]: "the same prototype, network off (the ablation's pair)",
}

RATED_GEN_TORQUE_NM = GeneratorTorqueLaw().rated_torque
MISMODELLED: tuple[tuple[str, str], ...] = (
    ("input gain -30 %", "aero_pitch_gain=0.7"),
    ("input gain +30 %", "aero_pitch_gain=1.3"),
    ("generator torque +10 %", f"gen_torque_offset={0.1 * RATED_GEN_TORQUE_NM:.1f}"),
)
"""(label, --plant setting): where the fixed law is wrong. The plant's aerodynamic pitch
sensitivity about the trim scaled by 0.7 / 1.3 (the law's gain schedule is then 43 % too high /
23 % too low), and a constant generator-torque offset of 10 % of the rated torque"""
NOMINAL = "nominal"
GOAL_REDUCTION = 0.15
"""issue 11: the network reduces the rotor-speed std by >= 15 % in the mis-modelled cases"""

DEFAULTS = {"wind_speeds": "13,16,18,20,24", "seeds": "1,2,3", "duration": "600", "jobs": "2"}
"""what make sweep runs: the full campaign of issue 11, 75 cases of 600 s (docs/campaigns.md:
its cost on this machine)"""


def sweep_argv(out: Path, controllers: Sequence[str], a: argparse.Namespace, plant: str | None = None) -> list[str]:
    argv = ["sweep", "--wind-speeds", a.wind_speeds, "--seeds", a.seeds, "--duration", a.duration,
            "--jobs", a.jobs]
    if plant:
        argv += ["--plant", plant]
    for c in controllers:
        argv += ["--controller", c]
    return argv + ["--out", str(out), "--no-progress"]


def _run_sweep(argv: list[str]) -> int:
    from hosmc import cli

    print("hosmc " + shlex.join(argv), file=sys.stderr, flush=True)
    return cli.main(argv)


def _load(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _cell(row: dict[str, Any] | None, col: str) -> float:
    v = None if row is None else row.get(col)
    return math.nan if v is None else float(v["mean"])


def _rows(tab: dict[str, Any]) -> dict[tuple[float, str], dict[str, Any]]:
    return {(r["wind_speed_m_s"], r["controller"]): r for r in tab["rows"]}


def _same_settings(a: dict[str, Any], b: dict[str, Any]) -> bool:
    keys = ("duration_s", "wind_speeds_m_s", "seeds", "scenario", "metrics_window_start_s")
    return all(a["settings"][k] == b["settings"][k] for k in keys)


# ---------------------------------------------------------------- the ablation table

def ablation_table(tabs: dict[str, dict[str, Any]], design: tuple[str, str] = DESIGN) -> dict[str, Any]:
    """Per plant case (nominal first) and wind speed, and over all wind speeds: rotor-speed
    std with the network (on) and without (off), change = on / off - 1, travel on and off, the
    network's share; ``goal_met`` per mis-modelled case (change <= -15 % over the winds)."""
    on, off = design
    cases = []
    for label, tab in tabs.items():
        rows = _rows(tab)
        winds = sorted({w for w, _ in rows})
        lines = []
        for w in winds:
            a, b = rows.get((w, on)), rows.get((w, off))
            lines.append({"wind_speed_m_s": w, "std_on": _cell(a, "rotor_speed_std_rpm"),
                          "std_off": _cell(b, "rotor_speed_std_rpm"),
                          "travel_on": _cell(a, "blade_pitch_travel_deg"),
                          "travel_off": _cell(b, "blade_pitch_travel_deg"),
                          "share": _cell(a, "rbfnn_share")})
        for ln in lines:
            ln["change"] = ln["std_on"] / ln["std_off"] - 1.0
        mean = {k: math.fsum(ln[k] for ln in lines) / len(lines)
                for k in ("std_on", "std_off", "travel_on", "travel_off", "share")}
        mean["change"] = mean["std_on"] / mean["std_off"] - 1.0
        case = {"case": label, "plant": tab["settings"]["plant"], "winds": lines, "all": mean}
        if label != NOMINAL:
            case["goal_met"] = bool(mean["change"] <= -GOAL_REDUCTION)
        cases.append(case)
    first = next(iter(tabs.values()))["settings"]
    return {"design": {"on": on, "off": off}, "goal_reduction": GOAL_REDUCTION, "cases": cases,
            "settings": {k: first[k] for k in ("duration_s", "seeds", "wind_speeds_m_s", "metrics_window_start_s")}}


def ablation_markdown(ab: dict[str, Any]) -> str:
    s = ab["settings"]
    on, off = ab["design"]["on"], ab["design"]["off"]
    lines = [f"Network on `{on}`, off `{off}`; {s['duration_s']:g} s, seeds "
             f"{', '.join(map(str, s['seeds']))}, metrics from {s['metrics_window_start_s']:g} s; cells: mean "
             "over the seeds (rows 'all': mean over the wind speeds). Change = std on / std off - 1; "
             f"goal: <= -{100 * ab['goal_reduction']:.0f} % in the mis-modelled cases.", "",
             "| plant | wind [m/s] | speed std, NN off [rpm] | speed std, NN on [rpm] | change | "
             "travel off [deg] | travel on [deg] | RMS(u_NN)/RMS(u0) |",
             "|---|---|---|---|---|---|---|---|"]
    for c in ab["cases"]:
        for ln in c["winds"] + [{"wind_speed_m_s": "all", **c["all"]}]:
            w = ln["wind_speed_m_s"]
            lines.append(f"| {c['case']} | {w if isinstance(w, str) else format(w, 'g')} | {ln['std_off']:.3f} | "
                         f"{ln['std_on']:.3f} | {100 * ln['change']:+.1f} % | {ln['travel_off']:.0f} | "
                         f"{ln['travel_on']:.0f} | {ln['share']:.3f} |")
    verdict = []
    for c in ab["cases"]:
        if "goal_met" in c:
            verdict.append(f"{c['case']}: {100 * c['all']['change']:+.1f} % "
                           f"({'met' if c['goal_met'] else 'not met'})")
    lines += ["", "Goal (>= 15 % less rotor-speed std with the network, mis-modelled cases): " + "; ".join(verdict) + "."]
    helps = [c for c in ab["cases"] if c["all"]["change"] < 0]
    if not any(c.get("goal_met") for c in ab["cases"]):
        lines.append("The network does not earn its place here: " + (
            "it lowers the speed std in no case" if not helps else
            "where it lowers the speed std (" + ", ".join(c["case"] for c in helps) + ") it is by less than the goal")
            + ", at " + ", ".join(f"{c['all']['travel_on'] / c['all']['travel_off']:.2f}x" for c in ab["cases"])
            + " the travel of the network-off law (" + ", ".join(c["case"] for c in ab["cases"]) + ").")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- the report section

def design_vs_rosco(tab: dict[str, Any], design: str = DESIGN[0]) -> list[dict[str, Any]]:
    """Per wind speed: the design's speed std, travel, platform-pitch std and thrust DEL over
    ROSCO's (the issue's goals: <= 0.5, <= 1, <= 1, <= 1)."""
    rows = _rows(tab)
    out = []
    for w in sorted({w for w, _ in rows}):
        d, r = rows.get((w, design)), rows.get((w, ROSCO))
        if d is None or r is None:
            continue
        out.append({"wind_speed_m_s": w, **{c: _cell(d, c) / _cell(r, c) for c in
                                            ("rotor_speed_std_rpm", "blade_pitch_travel_deg",
                                             "platform_pitch_std_deg", "thrust_del_kn")}})
    return out


def report_markdown(out: Path) -> str:
    tab = _load(out / "campaign.json")
    if tab is None:
        raise SystemExit(f"sweep_job report: {out}/campaign.json not found (run make sweep)")
    s = tab["settings"]
    run = _load(out / "campaign_run.json") or {}
    cmd = (out / "command.txt").read_text().strip() if (out / "command.txt").is_file() else "hosmc sweep ..."
    lines = ["## Load-case campaign (issue 11)", "",
             f"Scenario {s['scenario']}: {s['duration_s']:g} s per case, metrics from {s['metrics_window_start_s']:g} s, "
             f"Kaimal turbulence {s['turbulence_percent']:g} %, JONSWAP Hs {s['hs_m']:g} m, Tp {s['tp_s']:g} s, "
             f"wind speeds {', '.join(f'{v:g}' for v in s['wind_speeds_m_s'])} m/s, seeds "
             f"{', '.join(map(str, s['seeds']))}; {run.get('cases', '?')} cases in {run.get('wall_time_s', math.nan):.0f} s "
             f"on {run.get('workers', '?')} workers. Reproduce (what `make sweep` runs, with its "
             "SWEEP_WINDS, SWEEP_SEEDS, SWEEP_DURATION, SWEEP_JOBS):", "", "```", cmd, "```", "",
             "| controller | what it is |", "|---|---|"]
    for c in s["controllers"]:
        lines.append(f"| `{c}` | {DESCRIPTIONS.get(c, '')} |")
    pts = tradeoff_points(tab)
    lines += ["", "Every controller as one point (mean over the wind speeds of the mean over the seeds):", "",
              "| controller | rotor-speed std [rpm] | blade-pitch travel [deg] |", "|---|---|---|"]
    for c, (tx, sy) in pts.items():
        lines.append(f"| `{c}` | {sy:.3f} | {tx:.0f} |")
    for design in (DEFAULT_LAW, *DESIGN):
        vs = design_vs_rosco(tab, design)
        if not vs:
            continue
        lines += ["", f"`{design}` over ROSCO (the issue's goals: speed std <= 0.5, travel, platform pitch and "
                  "thrust DEL <= 1):", "",
                  "| wind [m/s] | speed std | travel | platform-pitch std | thrust DEL |", "|---|---|---|---|---|"]
        for v in vs:
            lines.append(f"| {v['wind_speed_m_s']:g} | {v['rotor_speed_std_rpm']:.2f} | {v['blade_pitch_travel_deg']:.2f} | "
                         f"{v['platform_pitch_std_deg']:.2f} | {v['thrust_del_kn']:.2f} |")
    lines += ["", "![rotor-speed std against blade-pitch travel](tradeoff.png)", "",
              "![statistics against the wind speed](campaign_stats.png)", "",
              "The whole campaign table (also `campaign.csv`, `campaign.json`; per case "
              "`cases/ws<V>_seed<S>/<controller>/metrics.json`):", ""]
    body = (out / "campaign.md").read_text().split("\n\n", 2)
    lines.append(body[2].strip() if len(body) == 3 else "")
    ab = out / "ablation" / "ablation.md"
    if ab.is_file():
        lines += ["", "### Does the network earn its place? (issue 11 item 6)", "", ab.read_text().strip()]
        cmd_ab = out / "ablation" / "command.txt"
        if cmd_ab.is_file():
            lines += ["", "Reproduce (one campaign per plant case):", "", "```", cmd_ab.read_text().strip(), "```"]
    return "\n".join(lines) + "\n"


def write_report(out: Path) -> Path:
    p = out / "report.md"
    p.write_text(report_markdown(out))
    print(f"sweep_job: wrote {p}", file=sys.stderr)
    return p


# ---------------------------------------------------------------- the commands

def cmd_campaign(a: argparse.Namespace) -> int:
    out = Path(a.out)
    argv = sweep_argv(out, CONTROLLERS, a)
    rc = _run_sweep(argv)
    if (out / "campaign.json").is_file():
        (out / "command.txt").write_text("hosmc " + shlex.join(argv) + "\n")
        write_report(out)
    return rc


def cmd_ablation(a: argparse.Namespace) -> int:
    out = Path(a.out)
    abl = out / "ablation"
    rc = 0
    cmds = []
    tabs: dict[str, dict[str, Any]] = {}
    nominal = _load(out / "campaign.json")
    cases = [(NOMINAL, None)] + [(lab, p) for lab, p in MISMODELLED]
    for label, plant in cases:
        folder = abl / label.replace(" ", "_").replace("%", "pct").replace("+", "p").replace("-", "m")
        if plant is None and nominal is not None and all(c in nominal["settings"]["controllers"] for c in DESIGN):
            tabs[label] = nominal  # checked against the first mis-modelled campaign's settings below
            cmds.append(f"# nominal: the campaign's own rows ({out / 'campaign.json'}, its command.txt)")
            continue
        argv = sweep_argv(folder, DESIGN, a, plant)
        cmds.append("hosmc " + shlex.join(argv))
        rc = max(rc, _run_sweep(argv))
        tab = _load(folder / "campaign.json")
        if tab is None:
            return rc or 1
        tabs[label] = tab
    ref = tabs[MISMODELLED[0][0]]
    if NOMINAL in tabs and not _same_settings(tabs[NOMINAL], ref):  # the campaign ran otherwise: run nominal here
        folder = abl / NOMINAL
        argv = sweep_argv(folder, DESIGN, a)
        cmds[0] = "hosmc " + shlex.join(argv)
        rc = max(rc, _run_sweep(argv))
        tabs[NOMINAL] = json.loads((folder / "campaign.json").read_text())
    ab = ablation_table(tabs)
    abl.mkdir(parents=True, exist_ok=True)
    (abl / "ablation.json").write_text(json.dumps(ab, indent=1, allow_nan=True) + "\n")
    (abl / "ablation.md").write_text(ablation_markdown(ab))
    (abl / "command.txt").write_text("\n".join(cmds) + "\n")
    print((abl / "ablation.md").read_text(), end="")
    if (out / "campaign.json").is_file():
        write_report(out)
    return rc


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hosmc.sweep_job")
    ap.add_argument("what", choices=("campaign", "ablation", "report"))
    ap.add_argument("--out", default="out/sweep")
    ap.add_argument("--wind-speeds", default=DEFAULTS["wind_speeds"])
    ap.add_argument("--seeds", default=DEFAULTS["seeds"])
    ap.add_argument("--duration", default=DEFAULTS["duration"])
    ap.add_argument("--jobs", default=DEFAULTS["jobs"])
    a = ap.parse_args(argv)
    if a.what == "report":
        write_report(Path(a.out))
        return 0
    return cmd_campaign(a) if a.what == "campaign" else cmd_ablation(a)


if __name__ == "__main__":
    sys.exit(main())
