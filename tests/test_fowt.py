"""The FOWT adapter in the op list: equal to the float64 design prototype in closed loop, and
the generated C equal to the reference bit for bit on the same closed loop."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from can_bridge.signals import ContractError, bus_map
from codegen.controller import build, shipped
from codegen.spec import SpecError, parse, shipped_spec
from sim_python.controller import ControllerContext
from sim_python.registry import make_controller
from sim_python.plant import Plant
from sim_python.runner import simulate
from sim_python.scenario import build_inputs, get_scenario, initial_state

D = 30.0


@pytest.fixture(scope="module")
def paper_inputs():
    sc = get_scenario("paper")
    return sc, build_inputs(sc, D, 0.005, 1)


def run(name, paper_inputs):
    sc, inp = paper_inputs
    return simulate(make_controller(name, ControllerContext(ts=0.01)), inp, D, initial_state(sc, Plant()))


@pytest.mark.parametrize("proto_name,spec", [("rbfnn-hosmc", "fowt_r3.toml"), ("hosmc-design", "fowt_r2_implicit.toml")],
                         ids=["paper-law", "default-law"])
def test_op_list_f64_equals_prototype_in_closed_loop(paper_inputs, proto_name, spec):
    """The op list in f64 against its float64 twin: the paper's law (sim_python.hosmc_prototype)
    and the default region-3 law (sim_python.hosmc_design)."""
    if proto_name == "hosmc-design":  # the twin with the spec's own parameters
        from sim_python.hosmc_design import HosmcDesign, params_from_spec

        sc, inp = paper_inputs
        proto = simulate(HosmcDesign(params_from_spec(shipped(spec).spec), ts=0.01), inp, D, initial_state(sc, Plant()))
    else:
        proto = run(proto_name, paper_inputs)
    ref = run(f"rbfnn-hosmc-ref:f64,spec={shipped_spec(spec)}", paper_inputs)
    # the command 1e-8: where the reference lands on a stop, the actuator inverse passes it on
    # with k_acc / Ts^2 = 253 (the rate drops to 0 within one sample), so the twins' 1e-11 deg
    # of rounding-level difference after 30 s shows as 2e-9 deg there (the paper's law)
    for ch, tol in (("pitch_cmd_deg", 1e-8), ("rotor_speed_rpm", 1e-9), ("platform_pitch_deg", 1e-9)):
        assert np.max(np.abs(ref[ch] - proto[ch])) < tol, ch
    assert np.ptp(proto["pitch_cmd_deg"]) > 1.0  # the law was active


@pytest.mark.parametrize("fmt", ["f64", "f32", "q"])
def test_generated_c_equals_reference_in_closed_loop(fmt, paper_inputs):
    c = run(f"rbfnn-hosmc-c:{fmt}", paper_inputs)
    ref = run(f"rbfnn-hosmc-ref:{fmt}", paper_inputs)
    for ch in ("pitch_cmd_deg", "rotor_speed_rpm", "platform_pitch_rate_deg_s"):
        assert np.array_equal(c[ch], ref[ch]), ch
    assert np.all(np.isfinite(c["pitch_cmd_deg"])) and c["pitch_cmd_deg"].min() >= 0 and c["pitch_cmd_deg"].max() <= 90


def test_q_inputs_use_the_dbc_scaling():
    import cantools

    from importlib.resources import files

    ctrl = shipped("fowt_r3.toml")
    db = cantools.database.load_file(str(files("can_bridge") / "fowt.dbc"))
    sig = {s.name: s for m in db.messages for s in m.signals}
    for row in ctrl.inputs:  # the spec's contract, the DBC's scales and the q program agree
        assert sig[row.signal.split(".")[1]].scale == 2.0 ** -row.frac
        assert ctrl.q.plan.var_frac[row.name] == row.frac
    assert [i.frac for i in bus_map(ctrl).inputs] == [16, 14, 12]


@pytest.mark.parametrize("key, value, rule", [
    ("frac", 15, r"scaled 2\^-16"),
    ("max", 31.0, "differs from SENSORS_A.ROTOR_SPEED"),
    ("signal", "SENSORS_A.NOPE", "not in fowt.dbc"),
    ("measurement", "gen_speed_rpm", "carries 'rotor_speed_rpm'"),
])
def test_io_contract_checked_against_the_dbc(key, value, rule):
    data = tomllib.loads(shipped_spec("fowt_r3.toml").read_text())
    data["io"]["input"][0][key] = value
    with pytest.raises(ContractError, match=rule):
        bus_map(build(parse(data, "f.toml")))


def test_fowt_section_rules():
    data = tomllib.loads(shipped_spec("fowt_r3.toml").read_text())
    data["fowt"]["input_gain"] = 0
    with pytest.raises(SpecError, match=r"fowt.input_gain: must be non-zero"):
        parse(data, "f.toml")
    data = tomllib.loads(shipped_spec("fowt_r3.toml").read_text())
    data["fowt"]["estimate_max"] = [1, 2]
    with pytest.raises(SpecError, match=r"fowt.estimate_max: must have 3 entries"):
        parse(data, "f.toml")
    data = tomllib.loads(shipped_spec("fowt_r3.toml").read_text())
    data["fowt"]["pitch_min"] = 95
    with pytest.raises(SpecError, match=r"fowt.pitch_min: must be < fowt.pitch_max"):
        parse(data, "f.toml")
