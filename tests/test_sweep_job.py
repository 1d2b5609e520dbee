"""The issue-11 campaign (hosmc.sweep_job, make sweep / make ablation): the metrics of item 5 in
metrics.json and the campaign table, with the right values on synthetic series; a small real
campaign with every controller of the list and the ablation on the mis-modelled plants, and the
report's content; the ablation table by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hosmc import sweep_job
from sim_python.campaign import CAMPAIGN_METRICS
from sim_python.metrics import ROTOR_SPEED_LIMIT_RPM, compute_metrics
from sim_python.plots import tradeoff_points
from sim_python.runner import SimResult

ITEM5 = {  # issue 11 item 5: campaign column -> its path in a controller's metrics.json
    "blade_pitch_travel_deg": ("blade_pitch_travel_deg",),
    "pitch_rate_rms_deg_s": ("blade_pitch_rate_rms_deg_s",),
    "actuator_duty_cycle": ("actuator_duty_cycle",),
    "pitch_reversals_per_min": ("pitch_reversals_per_min",),
    "rotor_speed_std_rpm": ("rotor_speed_rpm", "std"),
    "rotor_speed_max_rpm": ("rotor_speed_rpm", "max"),
    "overspeed_s": ("overspeed_s",),
    "overspeed_ratio": ("overspeed_ratio",),
    "platform_pitch_std_deg": ("platform_pitch_deg", "std"),
    "gen_power_mean_mw": ("gen_power_w", "mean"),
    "gen_power_std_mw": ("gen_power_w", "std"),
    "thrust_del_kn": ("rotor_thrust_kn", "del_1hz"),
    "rbfnn_share": ("rbfnn_share",),
}


def _synthetic(n: int = 7001, ts: float = 0.01) -> SimResult:
    """70 s: speed 12 + 0.5 sin (0.1 Hz) with 1 s above the limit, pitch a +-2 deg/s triangle,
    power 5 MW + 0.2 MW square wave, platform pitch 2 + cos, uNN = 0.25 u0."""
    t = np.arange(n) * ts
    speed = 12.0 + 0.5 * np.sin(2 * math.pi * 0.1 * t)
    speed[(t >= 40.0) & (t < 41.0)] = ROTOR_SPEED_LIMIT_RPM + 0.2
    tri = 2.0 * np.abs(((t % 4.0) - 2.0))  # 0..4 deg, +-2 deg/s
    power = 5e6 + 2e5 * np.sign(np.sin(2 * math.pi * 0.5 * t + 0.1))
    ch = {"t": t, "rotor_speed_rpm": speed, "blade_pitch_deg": 10.0 + tri, "pitch_cmd_deg": 10.0 + tri,
          "elec_power_w": power, "platform_pitch_deg": 2.0 + np.cos(2 * math.pi * 0.04 * t),
          "platform_pitch_rate_deg_s": np.zeros(n), "platform_surge_m": np.zeros(n),
          "rotor_thrust_n": 7e5 + 1e5 * np.cos(2 * math.pi * 0.5 * (t - 10.0))}
    u0 = np.sin(2 * math.pi * 1.3 * t) * 3.0
    return SimResult("synthetic", ts, ch, 1.0, n * ts, diag={"u0": u0, "uNN": 0.25 * u0})


def test_item5_metrics_have_the_right_values_on_synthetic_series() -> None:
    r = _synthetic()
    m = compute_metrics(r, skip=10.0, pitch_rate_limit_deg_s=8.0)
    w = r["t"] >= 10.0
    assert m["blade_pitch_travel_deg"] == pytest.approx(2.0 * 60.0, rel=1e-3)  # 2 deg/s for 60 s
    assert m["blade_pitch_rate_rms_deg_s"] == pytest.approx(2.0, rel=1e-3)
    assert m["actuator_duty_cycle"] == pytest.approx(2.0 / 8.0, rel=1e-3)
    assert m["pitch_reversals_per_min"] == pytest.approx(30.0, abs=1.0)  # every 2 s
    assert m["rotor_speed_rpm"]["std"] == pytest.approx(float(np.std(r["rotor_speed_rpm"][w])), rel=1e-12)
    assert m["rotor_speed_rpm"]["max"] == pytest.approx(ROTOR_SPEED_LIMIT_RPM + 0.2)
    assert m["overspeed_s"] == pytest.approx(1.0, abs=0.011)
    assert m["overspeed_ratio"] == pytest.approx((ROTOR_SPEED_LIMIT_RPM + 0.2) / ROTOR_SPEED_LIMIT_RPM)
    assert m["platform_pitch_deg"]["std"] == pytest.approx(1 / math.sqrt(2), rel=1e-2)
    assert m["gen_power_w"]["mean"] == pytest.approx(5e6, rel=1e-3)
    assert m["gen_power_w"]["std"] == pytest.approx(2e5, rel=1e-3)
    assert m["rotor_thrust_kn"]["del_1hz"] == pytest.approx(2 * 100.0 * 0.5 ** 0.25, rel=1e-9)  # 2 A f^(1/m)
    assert m["rbfnn_share"] == pytest.approx(0.25, rel=1e-12)
    r.diag["uNN"] = np.zeros_like(r.diag["u0"])
    assert compute_metrics(r, skip=10.0)["rbfnn_share"] == 0.0
    del r.diag["uNN"]
    assert compute_metrics(r, skip=10.0)["rbfnn_share"] is None  # a controller that has no network


def test_the_campaign_table_has_every_item5_metric_from_its_metrics_json_path() -> None:
    cols = {c: (label, path) for c, label, path, _f in CAMPAIGN_METRICS}
    for col, path in ITEM5.items():
        assert col in cols, col
        assert cols[col][1] == path, col
    assert f"{ROTOR_SPEED_LIMIT_RPM:.2f} rpm" in cols["overspeed_s"][0]


def _tab(rows: dict[tuple[float, str], tuple[float, float, float]]) -> dict:
    s = {"duration_s": 300.0, "seeds": [1], "wind_speeds_m_s": sorted({w for w, _ in rows}),
         "metrics_window_start_s": 60.0, "plant": []}
    return {"settings": s, "rows": [
        {"wind_speed_m_s": w, "controller": c, "rotor_speed_std_rpm": {"mean": sd},
         "blade_pitch_travel_deg": {"mean": tr}, "rbfnn_share": {"mean": sh}}
        for (w, c), (sd, tr, sh) in rows.items()]}


def test_ablation_table_by_hand() -> None:
    on, off = sweep_job.DESIGN
    nominal = _tab({(13.0, on): (0.55, 600, 0.3), (13.0, off): (0.5, 500, 0.0),
                    (18.0, on): (0.44, 700, 0.2), (18.0, off): (0.4, 600, 0.0)})
    weak = _tab({(13.0, on): (0.40, 600, 0.5), (13.0, off): (0.5, 500, 0.0),
                 (18.0, on): (0.32, 700, 0.4), (18.0, off): (0.4, 600, 0.0)})
    ab = sweep_job.ablation_table({"nominal": nominal, "weak": weak})
    n, w = ab["cases"]
    assert n["winds"][0]["change"] == pytest.approx(0.1) and "goal_met" not in n
    assert w["all"]["std_on"] == pytest.approx(0.36) and w["all"]["std_off"] == pytest.approx(0.45)
    assert w["all"]["change"] == pytest.approx(-0.2) and w["goal_met"] is True
    md = sweep_job.ablation_markdown(ab)
    assert "| weak | all | 0.450 | 0.360 | -20.0 % | 550 | 650 | 0.450 |" in md
    assert "weak: -20.0 % (met)" in md and "does not earn its place" not in md
    worse = sweep_job.ablation_table({"nominal": nominal, "weak": nominal})
    assert worse["cases"][1]["goal_met"] is False
    assert "The network does not earn its place here: it lowers the speed std in no case" in \
        sweep_job.ablation_markdown(worse)


def test_small_campaign_every_controller_and_the_ablation_switches(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    common = ["--out", str(out), "--wind-speeds", "18", "--seeds", "1", "--duration", "30", "--jobs", "2"]
    assert sweep_job.main(["campaign", *common]) == 0
    tab = json.loads((out / "campaign.json").read_text())
    rows = {r["controller"]: r for r in tab["rows"]}
    assert list(rows) == list(sweep_job.CONTROLLERS)
    for c, r in rows.items():
        for col in ITEM5:
            if col == "rbfnn_share" and c in ("baseline", "rosco"):
                assert r[col] is None, c  # no network to report
                continue
            assert r[col] is not None and math.isfinite(r[col]["mean"]), (c, col)
    on = sweep_job.DESIGN[0]
    assert rows[on]["rbfnn_share"]["mean"] > 0.01 and rows[sweep_job.DEFAULT_LAW]["rbfnn_share"]["mean"] == 0.0
    # every controller is a point of the trade-off figure and a row of the report
    assert set(tradeoff_points(tab)) == set(sweep_job.CONTROLLERS)
    assert (out / "tradeoff.png").stat().st_size > 5000
    rep = (out / "report.md").read_text()
    assert "![rotor-speed std against blade-pitch travel](tradeoff.png)" in rep
    assert "hosmc sweep --wind-speeds 18 --seeds 1 --duration 30" in rep
    for c in sweep_job.CONTROLLERS:
        assert f"| `{c}` |" in rep and f"| 18 | {c} | 1 |" in rep

    assert sweep_job.main(["ablation", *common]) == 0
    ab = json.loads((out / "ablation" / "ablation.json").read_text())
    cases = {c["case"]: c for c in ab["cases"]}
    assert list(cases) == ["nominal"] + [lab for lab, _p in sweep_job.MISMODELLED]
    assert cases["input gain -30 %"]["plant"] == ["aero_pitch_gain=0.7"]
    # the switches switch: each mis-modelled plant changes the network-off law's speed std
    nom = cases["nominal"]["all"]["std_off"]
    for lab, _p in sweep_job.MISMODELLED:
        assert abs(cases[lab]["all"]["std_off"] / nom - 1.0) > 0.005, lab
        assert cases[lab]["all"]["share"] > 0.01
    assert "### Does the network earn its place?" in (out / "report.md").read_text()
