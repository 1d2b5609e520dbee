# Single entry point: setup, gen, check-gen, build, test (test-property: the input property at 10^5), lint, sil, bench, bench-target, arm, run.
SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
HOSMC := $(VENV)/bin/hosmc
STAMP := $(VENV)/.setup-stamp
# Debian packages the tests and tools use: clang (second compiler), valgrind (bench),
# user-mode-linux + kmod + can-utils (real SocketCAN vcan on kernels without CAN),
# libclang-rt-14-dev (clang 14's sanitizer runtimes and libFuzzer: tests/fuzz, clang ASan).
APT_PKGS := gcc libc6-dev clang libclang-rt-14-dev valgrind user-mode-linux kmod can-utils
ARM_PKGS := gcc-arm-none-eabi libnewlib-arm-none-eabi
# the shipped specs (hosmc/make_gen.py SHIPPED); chain_r3_implicit.toml is a spec only: clang -O2 takes
# minutes on its 24 unrolled Illinois steps, tests/test_codegen.py proves it with gcc
SPECS := codegen/specs/chain_r3_paper.toml codegen/specs/chain_r3_stable.toml codegen/specs/fowt_r3.toml codegen/specs/fowt_r2_implicit.toml
OUT   ?= out/run

.PHONY: setup gen check-gen build discon openfast openfast-check test test-host test-bounds-full test-property test-vcan test-fuzz fuzz lint sil sil-vcan soak fault-table sweep ablation sweep-report bench bench-sil bench-sil-vcan bench-target arm run mutate check-numbers clean

# The Debian packages are checked on every setup (idempotent, a dpkg query per package), so a
# package added to APT_PKGS reaches machines whose venv is already set up.
setup: $(STAMP)
	@tools/apt_install.sh $(APT_PKGS)

$(STAMP): pyproject.toml tools/apt_install.sh tools/venv_install.sh
	@tools/apt_install.sh $(APT_PKGS)
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	@echo "setup: installing the project and its test tools into $(VENV)"
	@tools/venv_install.sh $(VENV) -e '.[test,lint]'
	@# ROSCO's libdiscon.so, the reference DISCON the tests and make run compare against
	@# (--no-deps: only the compiled controller and its example inputs are used)
	@tools/venv_install.sh $(VENV) --no-deps rosco==2.10.6
	@touch $(STAMP)

gen: setup
	$(PY) -m hosmc.make_gen generated_c

check-gen: setup
	@$(PY) -m hosmc.make_gen generated_c
	@if [ -n "$$(git status --porcelain -- generated_c)" ]; then \
	  echo "check-gen: generated_c/ differs from what the generator makes now:"; \
	  git status --porcelain -- generated_c; exit 1; fi
	@echo "check-gen: generated_c/ is up to date"

discon: setup
	$(HOSMC) discon --src generated_c/discon --out build/discon

# OpenFAST v5 and TurbSim from ../shared/vendor, cached outside the checkout by the tarball's
# sha256 (or $OPENFAST); the Debian packages it needs come through tools/apt_install.sh.
openfast:
	@tools/openfast_build.sh

# The generated DISCON (f64, f32, q), ROSCO and the baseline PI in OpenFAST, three wind cases.
openfast-check: discon openfast
	nice -n 10 $(PY) -m hosts.comparison --out out/openfast_check

test: check-gen test-host test-vcan test-fuzz

test-host: setup
	$(PY) -m pytest -q -m "not vcan and not full"

# Every output within its stated error bound on 10^5 random and 10^4 near-manifold points (4 specs: 20 min
# on the 2-core machine under load).
test-bounds-full: setup
	nice -n 10 $(PY) -m pytest -q -m full tests/test_qerror.py

# The input property of issue 12 item 1 on 10^5 hypothesis-drawn sequences per spec and format, the
# Python reference on 1000 of them (make test runs 2000 and 500: tests/test_input_property.py); about
# 10 min per spec and format on this 2-core machine under load (the default law's three: 30 min).
test-property: setup
	HOSMC_PROP_SEQUENCES=100000 HOSMC_PROP_REFERENCE=1000 nice -n 10 $(PY) -m pytest -q -s tests/test_input_property.py

test-vcan: setup
	@bash .ci/vcan-tests

# libFuzzer harnesses of tests/fuzz/ on the committed generated C (clang, ASan + UBSan), from the
# committed seed corpus; fails on a finding (the reproducer goes to build/fuzz/artifacts/)
test-fuzz: setup
	$(PY) -m tests.fuzz.run --seconds 15

fuzz: setup
	$(PY) -m tests.fuzz.run --seconds 60

# The mutation score (tools/mutations.py): each mutation in a scratch copy under $TMPDIR, regenerated
# where the generator is mutated, its named tests run; at most 2 at once; out/mutate/mutate.md.
# Fails when a mutation survives (or proves nothing: stale edit, collection error, timeout), or
# when a named test fails unmutated (--baseline: then a kill would mean nothing).
mutate: setup
	nice -n 10 $(PY) -m tools.mutate --jobs 2 --baseline

# The README's expensive figures (bench instructions and ratios to CasADi, SIL speed against the
# in-process loop) re-run and held to their bands in tests/data/readme_numbers.json; the cheap
# ones (Table I, seed 1) are tests/test_readme_numbers.py in make test.
check-numbers: setup
	nice -n 10 $(PY) -m tools.readme_numbers --check-expensive

lint: setup
	$(VENV)/bin/ruff check codegen sim_python can_bridge hosts hosmc tests bench tools
	$(VENV)/bin/mypy codegen sim_python can_bridge hosts hosmc

sil: setup
	$(HOSMC) sil --bus virtual --ecu python --format q --scenario paper --duration 600 --out out/sil

sil-vcan: setup
	$(PY) -m can_bridge.prebuild
	.ci/uml-vcan-run -t 1800 -- $(HOSMC) sil --bus socketcan:vcan0 --ecu c --format q --scenario paper --duration 600 --out out/sil-vcan

# The soak (can_bridge/soak.py): real-time SIL over vcan inside user-mode Linux with the C ECU
# for SOAK_REALTIME_S, then every fault type at once on the simulator's clock for SOAK_FAULTS_S;
# report out/soak/soak.md and soak.json. Both run, one after the other; it fails if a check does.
SOAK_REALTIME_S ?= 600
SOAK_FAULTS_S ?= 3600
soak: setup
	$(PY) -m can_bridge.prebuild
	@rc=0; \
	export SOAK_HOST_LOAD="$$(cut -d' ' -f1-3 /proc/loadavg)"; \
	.ci/uml-vcan-run -t $$(( $(SOAK_REALTIME_S) + 600 )) -- $(PY) -m can_bridge.soak realtime --duration $(SOAK_REALTIME_S) --out out/soak || rc=1; \
	nice -n 10 $(PY) -m can_bridge.soak faults --duration $(SOAK_FAULTS_S) --out out/soak || rc=1; \
	exit $$rc

# The issue-11 campaign (hosmc/sweep_job.py holds the one list of controllers it compares):
# every wind speed x seed x controller with hosmc sweep into out/sweep/ (campaign.md/.csv/.json,
# tradeoff.png, campaign_stats.png, report.md): the full campaign of issue 11, 75 cases of 600 s
# (10 min at load 5 on this machine; SWEEP_DURATION=300 halves it; docs/campaigns.md).
# make ablation, with the same settings after make sweep, adds the network ablation on the
# mis-modelled plants (out/sweep/ablation/, its section in report.md).
SWEEP_WINDS ?= 13,16,18,20,24
SWEEP_SEEDS ?= 1,2,3
SWEEP_DURATION ?= 600
SWEEP_JOBS ?= 2
SWEEP_ARGS = --out out/sweep --wind-speeds $(SWEEP_WINDS) --seeds $(SWEEP_SEEDS) --duration $(SWEEP_DURATION) --jobs $(SWEEP_JOBS)
sweep: setup
	nice -n 10 $(PY) -m hosmc.sweep_job campaign $(SWEEP_ARGS)

ablation: setup
	nice -n 10 $(PY) -m hosmc.sweep_job ablation $(SWEEP_ARGS)

sweep-report: setup
	$(PY) -m hosmc.sweep_job report --out out/sweep

fault-table: setup
	$(PY) -m can_bridge.fault_table --out out/fault_table

bench: setup
	$(PY) -m bench.run

bench-sil: setup
	$(PY) -m bench.sil_speed

# The same, plus the generated C ECU over a real vcan0 (inside user-mode Linux here)
bench-sil-vcan: setup
	$(PY) -m can_bridge.prebuild
	.ci/uml-vcan-run -t 1800 -- $(PY) -m bench.sil_speed --vcan --duration 20

arm: setup
	@tools/apt_install.sh $(ARM_PKGS)
	$(PY) -m bench.arm_sizes

# Cortex-M4F / Cortex-M3 cycles per step in an emulator, ours and the peers, bit-exact check
bench-target: setup
	@tools/apt_install.sh $(ARM_PKGS)
	nice -n 10 $(PY) -m bench.target

run: setup
	$(PY) -m hosmc.main_job --out $(OUT)

clean:
	rm -rf out build .pytest_cache
