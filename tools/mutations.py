"""The fixed set of mutations ``make mutate`` plants (issue 14, item 5), one plausible bug each.

Every mutation names the tests that must kill it: behavioural tests, never the golden
comparison with ``generated_c/`` (a generator mutation is regenerated in the copy first, so the
golden tests pass there by construction). The first six are the planted bugs of issue 14's
table; each was caught by nothing, or by the golden comparison only, before the semantic tests
``tests/test_q_semantics.py``, ``tests/test_hosmc_q_c.py``, ``tests/test_baseline_gains.py``,
``tests/test_readme_numbers.py`` and the stepper and ECU bound tests existed.

Edits are exact text: ``old`` must occur ``count`` times in the file (else the mutation is
stale, an error, and ``make mutate`` fails until it is brought up to date with the code).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Edit:
    path: str
    old: str
    new: str
    count: int = 1


@dataclass(frozen=True)
class Mutation:
    name: str
    kind: str  #: rounding, format, flag, watchdog, plant, gain, kernel, exponent, sign, crc, alive, discon
    what: str
    edits: tuple[Edit, ...]
    tests: tuple[str, ...]
    regen: bool = False  #: the generator is mutated: `make gen` in the copy before the tests


Q_SEM = "tests/test_q_semantics.py"
Q_C = "tests/test_hosmc_q_c.py"
ECU = "tests/test_ecu_core.py"
STEPPER = "tests/test_plant_stepper.py"
KERNELS = "tests/test_kernels.py"
README = "tests/test_readme_numbers.py"
DISCON = "tests/test_discon_lib.py"
CODEC = "tests/test_can_codec.py"

MUTATIONS: tuple[Mutation, ...] = (
    # ---- issue 14's planted bugs ------------------------------------------------------------
    Mutation(
        "q_round_floor", "rounding",
        "fixed-point rounding half up -> floor, in hosmc_q.h, the emitter, the bounds and the Python twin alike",
        (Edit("codegen/runtime/hosmc_q.h", "if (sh > 0) { return (v + ((int64_t)1 << (sh - 1))) >> sh; }",
              "if (sh > 0) { return v >> sh; }"),
         Edit("codegen/fixedpoint.py", "        return (v + (1 << (sh - 1))) >> sh\n", "        return v >> sh\n"),
         Edit("codegen/emit_c.py", "        h = 1 << (s - 1)\n", "        h = 0\n"),
         Edit("codegen/emit_c.py", 'return f"(({xx} + ((int64_t)1 << {s - 1})) >> {s})", True',
              'return f"({xx} >> {s})", True'),
         Edit("codegen/emit_c.py", "            h = 1 << (sh - 1)\n", "            h = 0\n"),
         Edit("codegen/emit_c.py", 'return f"((int32_t)({x} >> {s}) + (int32_t)(({x} >> {s - 1}) & 1))"',
              'return f"((int32_t)({x} >> {s}))"'),
         Edit("codegen/emit_c.py", " + (({a[0]} | {a[1]}) & 1))\"", ")\""),
         Edit("codegen/emit_c.py", " + ({a[0]} & ~{a[1]} & 1))\"", ")\""),
         Edit("codegen/qbounds.py", "        h = 1 << (s - 1)\n", "        h = 0\n")),
        (f"{Q_SEM}::test_reference_ops_round_half_up_to_the_exact_value", Q_C), regen=True),
    Mutation(
        "q_one_frac_bit_fewer", "format", "one fraction bit fewer in every Q format (codegen/ranges.py frac_for)",
        (Edit("codegen/ranges.py", "    f = total - 1 - math.floor(math.log2(mag))",
              "    f = total - 2 - math.floor(math.log2(mag))"),),
        (f"{Q_SEM}::test_q_formats_are_the_widest_that_fit",), regen=True),
    Mutation(
        "q_sat_flag_bit30", "flag", "the saturation flag written to bit 30 instead of 31 in hosmc_q.h",
        (Edit("codegen/runtime/hosmc_q.h", "#define HOSMC_Q_FLAG_SAT (1u << 31)", "#define HOSMC_Q_FLAG_SAT (1u << 30)"),),
        (Q_C,), regen=True),
    Mutation(
        "ecu_watchdog_2x", "watchdog", "the C ECU's watchdog fires at twice its timeout",
        (Edit("can_bridge/ecu_template/ecu_core.c", "t - e->last_good_ms > cfg->timeout_ms) {",
              "t - e->last_good_ms > 2 * cfg->timeout_ms) {"),),
        (f"{ECU}::test_timeout_hold_ramp_safe_recover",), regen=True),
    Mutation(
        "mooring_k15_dropped", "plant", "mooring surge-pitch coupling k15 dropped from the stepper",
        (Edit("sim_python/plant.py", " - k11 * x - k15 * th - (b11", " - k11 * x - (b11"),
         Edit("sim_python/plant.py", " + mgz * sth - k15 * x\n", " + mgz * sth\n")),
        (f"{STEPPER}::test_trim_is_an_equilibrium",)),
    Mutation(
        "baseline_theta_k_0140", "gain", "baseline PI gain-schedule constant theta_K 0.110 -> 0.140 rad",
        (Edit("sim_python/baseline.py", "theta_k: float = 0.1099965", "theta_k: float = 0.140"),),
        ("tests/test_baseline_gains.py", README)),
    # ---- fixed point and its emitter ----------------------------------------------------------
    Mutation(
        "q_root_round_floor", "rounding",
        "fixed-point square, cube and n-th roots truncated instead of rounded (C helpers, emitter and twin)",
        (Edit("codegen/runtime/hosmc_q.h", ")) + 1u) >> 1;", "))) >> 1;"),  # sqrt (saturated after)
         Edit("codegen/runtime/hosmc_q.h", ")) + 1u) >> 1);", "))) >> 1);"),  # cbrt
         Edit("codegen/runtime/hosmc_q.h", ", n) + 1u) >> 1);", ", n)) >> 1);"),  # n-th root
         Edit("codegen/fixedpoint.py", ", dtype=np.int64) + 1) >> 1", ", dtype=np.int64)) >> 1", count=3),
         Edit("codegen/emit_c.py", 'r = f"(int32_t)(({fn}({arg}{extra}) + 1u) >> 1)"',
              'r = f"(int32_t)(({fn}({arg}{extra})) >> 1)"'),
         Edit("codegen/qbounds.py", " + 1) >> 1", ") >> 1", count=2)),
        (f"{Q_SEM}::test_reference_ops_round_half_up_to_the_exact_value", Q_C), regen=True),
    Mutation(
        "q_sat_bound_off_by_one", "flag", "hosmc_q_sat lets INT32_MAX + 1 through (range check > becomes > +1)",
        (Edit("codegen/runtime/hosmc_q.h", "if (v > (int64_t)INT32_MAX) {", "if (v > (int64_t)INT32_MAX + 1) {"),),
        (Q_C,), regen=True),
    Mutation(
        "literal_round_floor", "rounding", "the one rounding rule for literals, inputs and CAN signals: half up -> floor",
        (Edit("codegen/rounding.py", "            return f + (t - f >= 0.5)  #", "            return f  #"),),
        ("tests/test_rounding.py",), regen=True),
    # ---- kernels: iteration counts, rounding --------------------------------------------------
    Mutation(
        "sqrt_f64_three_heron_steps", "kernel",
        "the portable sqrt_f64 with 3 Heron steps instead of 4 (too far for its integer rounding test)",
        (Edit("codegen/runtime/hosmc_rt.h", "    s = 0.5 * (s + x / s);\n    s = 0.5 * (s + x / s);\n"
              "    s = 0.5 * (s + x / s);\n    s = 0.5 * (s + x / s);\n",
              "    s = 0.5 * (s + x / s);\n    s = 0.5 * (s + x / s);\n    s = 0.5 * (s + x / s);\n"),),
        ("tests/test_target.py::test_sqrt_f64_correctly_rounded_on_every_path",), regen=True),
    Mutation(
        "root_f64_two_halley_steps", "kernel", "root_f64 with 2 Halley steps instead of 4 (C and twin)",
        (Edit("codegen/runtime/hosmc_rt.h", "    for (i = 0u; i < 4u; ++i) {\n        p = 1.0;",
              "    for (i = 0u; i < 2u; ++i) {\n        p = 1.0;"),
         Edit("codegen/kernels.py", "(23, 127, 3) if f32 else (52, 1023, 4)", "(23, 127, 3) if f32 else (52, 1023, 2)")),
        (f"{KERNELS}::test_accuracy_against_mpmath",), regen=True),
    Mutation(
        "isqrt32_one_heron_step", "kernel", "the integer square root's seed refined by one Heron step, not two (C)",
        (Edit("codegen/runtime/hosmc_rt.h", "    s = (s + t / s) >> 1;\n    s = (s + t / s) >> 1;\n",
              "    s = (s + t / s) >> 1;\n"),),
        (f"{KERNELS}::test_iroot_exact", Q_C), regen=True),
    Mutation(
        "exp_q_round_floor", "kernel", "the Q exp kernel's last shift truncates instead of rounding (C and twins)",
        (Edit("codegen/runtime/hosmc_rt.h", "return (int32_t)((e + ((uint32_t)1 << (sh - 1))) >> sh);",
              "return (int32_t)(e >> sh);"),
         Edit("codegen/runtime/hosmc_rt.h", "return (int32_t)(((uint64_t)e + ((uint64_t)1 << (sh - 1))) >> sh);",
              "return (int32_t)((uint64_t)e >> sh);"),
         Edit("codegen/kernels.py", "    return (e + (1 << (sh - 1))) >> sh\n", "    return e >> sh\n", count=2),
         Edit("codegen/kernels.py", "        y = (e + (np.int64(1) << (sh - 1))) >> sh\n", "        y = e >> sh\n")),
        (f"{KERNELS}::test_exp_q_accuracy_against_mpmath",), regen=True),
    # ---- the law: exponents and signs ---------------------------------------------------------
    Mutation(
        "exponent_beta_recursion", "exponent", "Hong's exponent recursion (beta_i + 1) p_(i+1) = beta_0 + 1 read with p_i",
        (Edit("codegen/derive.py", "[(beta0 + 1) / p[i] - 1 for i in range(1, r)]", "[(beta0 + 1) / p[i - 1] - 1 for i in range(1, r)]"),),
        ("tests/test_derive.py::test_r3_printed_example_exact", "tests/test_derive.py::test_homogeneous_degrees"), regen=True),
    Mutation(
        "exponent_kappa", "exponent", "homogeneity degree kappa = -1/r -> -1/(r + 1)",
        (Edit("codegen/derive.py", "    kappa = Rational(-1, r)\n", "    kappa = Rational(-1, r + 1)\n"),),
        ("tests/test_derive.py::test_r2_printed_example_exact", "tests/test_derive.py::test_r3_printed_example_exact"),
        regen=True),
    Mutation(
        "sign_input_map", "sign", "the FOWT input map's sign flipped (pitch acceleration per chain input)",
        (Edit("codegen/fowt.py", 'prm("rate_step_per_u", one_m(ts) / (cg', 'prm("rate_step_per_u", -one_m(ts) / (cg'),),
        (README,), regen=True),
    # ---- CAN: CRC, alive counter, E2E ---------------------------------------------------------
    Mutation(
        "crc_polynomial", "crc", "CRC-8 polynomial 0x1D (SAE J1850) -> 0x2F (the AUTOSAR one), Python and C alike",
        (Edit("can_bridge/crc8.py", "POLY = 0x1D\n", "POLY = 0x2F\n"),),
        (f"{CODEC}::test_crc8_check_value", f"{CODEC}::test_crc8_known_vectors"), regen=True),
    Mutation(
        "alive_step_two_c_ecu", "alive", "the C ECU advances its transmit alive counters by 2",
        (Edit("can_bridge/ecu_template/ecu_core.c", "*alive = (uint8_t)((*alive + 1u) & 0x0Fu);",
              "*alive = (uint8_t)((*alive + 2u) & 0x0Fu);"),),
        (f"{ECU}::test_lockstep",), regen=True),
    Mutation(
        "alive_wrap_15_python", "alive", "the Python transmitters' alive counter wraps at 15 instead of 16",
        (Edit("can_bridge/codec.py", "self._next[name] = (value + 1) % ALIVE_MOD", "self._next[name] = (value + 1) % (ALIVE_MOD - 1)"),),
        ("tests/test_e2e_sender.py",)),
    Mutation(
        "e2e_jump_tolerance", "alive", "the C E2E check accepts one skipped frame more than max_delta",
        (Edit("can_bridge/gen_codec.py", "return (delta > max_delta) ?", "return (delta > max_delta + 1u) ?"),),
        (f"{CODEC}::test_c_e2e_check_matches_python", f"{ECU}::test_e2e_faults"), regen=True),
    # ---- ECU timing -----------------------------------------------------------------------------
    Mutation(
        "ecu_hold_2x", "watchdog", "the C ECU holds the last command for twice hold_ms before the ramp",
        (Edit("can_bridge/ecu_template/ecu_core.c", "t - e->fault_ms >= cfg->hold_ms", "t - e->fault_ms >= 2 * cfg->hold_ms"),),
        (f"{ECU}::test_timeout_hold_ramp_safe_recover",), regen=True),
    # ---- DISCON records ---------------------------------------------------------------------------
    Mutation(
        "discon_torque_record", "discon", "the DISCON writes the generator torque to record 46 instead of 47",
        (Edit("codegen/templates/discon.c.jinja", "sw[46] = (float)in->torque; /* 47", "sw[45] = (float)in->torque; /* 47"),),
        (f"{DISCON}::test_servodyn_sequence_bit_exact_against_generated_c",), regen=True),
    Mutation(
        "discon_pitch_record", "discon", "the DISCON reads the blade pitch from record 5 instead of 4",
        (Edit("codegen/templates/discon.c.jinja", "double pitch = (double)sw[3] * DW_RAD2DEG;",
              "double pitch = (double)sw[4] * DW_RAD2DEG;"),),
        (f"{DISCON}::test_servodyn_sequence_bit_exact_against_generated_c",), regen=True),
    # ---- plant terms -----------------------------------------------------------------------------
    Mutation(
        "plant_weight_term_sign", "plant", "the weight term M g z_G sin(theta) in pitch with the wrong sign",
        (Edit("sim_python/plant.py", "myy = (thrust * hub - k55h * th + mgz * sth - k15 * x",
              "myy = (thrust * hub - k55h * th - mgz * sth - k15 * x"),),
        (f"{STEPPER}::test_trim_is_an_equilibrium",)),
    Mutation(
        "plant_heave_stiffness_half", "plant", "hydrostatic + mooring heave stiffness halved in the stepper",
        (Edit("sim_python/plant.py", " - k33c * z - (b33", " - 0.5 * k33c * z - (b33"),),
        (f"{STEPPER}::test_free_decay_periods", f"{STEPPER}::test_trim_is_an_equilibrium")),
    Mutation(
        "plant_thrust_lever", "plant", "the rotor thrust's pitch moment taken at half the hub height",
        (Edit("sim_python/plant.py", "myy = (thrust * hub - k55h", "myy = (thrust * 0.5 * hub - k55h"),),
        (f"{STEPPER}::test_trim_is_an_equilibrium",)),
    # ---- baseline gains -----------------------------------------------------------------------------
    Mutation(
        "baseline_kp_plus_20pc", "gain", "baseline PI proportional gain KP 20 % high",
        (Edit("sim_python/baseline.py", "kp: float = 0.006275604", "kp: float = 0.0075307248"),),
        ("tests/test_baseline_gains.py",)),
)
