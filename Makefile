# quadzen: two commands on a fresh machine.
#   make demo   build what is needed and run the main job
#   make test   the whole test suite (what CI runs)
#
# Heavy caches live outside the clone so fresh CI clones reuse them; they are created when
# missing. Override QUADZEN_CACHE to move them.

QUADZEN_CACHE ?= $(if $(HOME),$(HOME)/.cache/quadzen,/tmp/quadzen-cache)
export CARGO_TARGET_DIR ?= $(QUADZEN_CACHE)/target
# One cargo profile (release) for binaries, tests and benches, so dependencies build once.
CARGO ?= cargo
BIN := $(CARGO_TARGET_DIR)/release/quadzen
# The Python venv (numpy, gymnasium, eclipse-zenoh; torch and SB3 for the `train` extra).
PYTHON ?= python3
VENV := $(QUADZEN_CACHE)/venv
VPY := $(VENV)/bin/python
# The client and the end-to-end tests use this build of the server.
export QUADZEN_SERVER ?= $(BIN)

.PHONY: all build demo test lint rust-test py-env py-lint py-test test-tools wheel bench bench-rotorpy bench-memory mutants fmt vectors clean-cache

all: build

build:
	$(CARGO) build --release --locked -p quadzen

# The comparison of docs/results.md: the flatness controller without and with drag
# compensation, the tuned controller (quadzen tune, training seeds only) and the residual
# trained on it, on held-out seeds of the training distribution and the paper's circle and
# lemniscate at 4 m/s on the training plant; "E_a vs" is against the tuned controller.
TUNED := docs/results/tuned/controller.toml
COMPARE_ARGS := --policy no-drag --policy drag-aware --policy tuned=$(TUNED) \
	--policy residual=docs/results/residual/model.zip --reference tuned \
	--scenario train_random --scenario circle_gusts --scenario lemniscate_gusts --seeds 1000-1019
# The training recipe of docs/results.md (without its seed, output and time budget).
TRAIN_ARGS := --controller $(TUNED) --history 4 --history-stride 3 --integral-tau 2.0 --fast-trajectories \
	--num-envs 128 --torch-threads 1 --hyperparameters '{"n_steps": 64}'
DEMO_OUT ?= out/demo

demo: build py-env
	@echo "== Table I layout: circle and lemniscate under three drag conditions (simulated) =="
	$(BIN) eval
	@echo
	@echo "== Speed ramp on the circle, 0 to 5 m/s in 30 s (P Fig. 6) =="
	$(BIN) eval --scenario circle_ramp
	@echo
	@echo "== A short residual training run on the tuned controller (PPO, 50k steps; docs/results.md trains 9 minutes) =="
	$(VPY) client_py/examples/train_residual.py --steps 50000 --seed 0 $(TRAIN_ARGS) --out $(DEMO_OUT)/residual_short
	@echo
	@echo "== The trained residual of docs/results.md against the flatness baselines, the tuned one included =="
	$(VPY) -m quadzen.compare $(COMPARE_ARGS) --out $(DEMO_OUT) --rerun $(DEMO_OUT)/compare.rrd
	@echo "Open the flights with: $(VENV)/bin/rerun $(DEMO_OUT)/compare.rrd"

test: lint rust-test py-lint py-test

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --release --locked --workspace --all-targets -- -D warnings

rust-test:
	$(CARGO) test --release --locked --workspace

$(VPY):
	$(PYTHON) -m venv "$(VENV)"
	$(VPY) -m pip install -q --upgrade pip setuptools wheel

# Re-run every time: CI clones afresh, and the editable install must point at this clone.
# With the dependencies already in the cached venv this takes seconds.
py-env: $(VPY)
	$(VPY) -m pip install -q --no-build-isolation -e "client_py[test,train,compare]"

py-lint: py-env
	cd client_py && $(VENV)/bin/ruff check . ../tests
	cd client_py && $(VENV)/bin/ruff format --check . ../tests
	cd client_py && $(VENV)/bin/mypy quadzen examples _quadzen_gymnasium.py

# tests/test_wheel.py installs the wheel `make wheel` just built into a fresh venv.
py-test: build py-env test-tools wheel
	QUADZEN_WHEEL_DIR="$(abspath $(DIST))" $(VPY) -m pytest -q -p no:cacheprovider client_py/tests tests

# The wheel (the Python package with the server binary inside; pyproject.toml) and the sdist,
# into dist/. maturin runs cargo with the same target dir, profile and flags as `make build`, so
# it compiles nothing; the binary is stripped in the packed wheel rather than by maturin, whose
# `strip` is a rustc flag that would compile the node crate a second time (docs/benchmarks.md).
DIST ?= dist
MATURIN := $(VENV)/bin/maturin
WHEEL_TMP := $(QUADZEN_CACHE)/wheel-build

$(MATURIN): $(VPY)
	$(VPY) -m pip install -q "maturin==1.16.0" wheel

wheel: build $(MATURIN)
	rm -rf $(DIST)/quadzen-*.whl $(DIST)/quadzen-*.tar.gz "$(WHEEL_TMP)"
	mkdir -p $(DIST)
	$(MATURIN) build --release --strip false --compression-method stored --quiet --out "$(WHEEL_TMP)"
	$(VPY) -m wheel unpack "$(WHEEL_TMP)"/quadzen-*.whl -d "$(WHEEL_TMP)/unpacked"
	strip "$(WHEEL_TMP)"/unpacked/quadzen-*/quadzen-*.data/scripts/quadzen
	$(VPY) -m wheel pack "$(WHEEL_TMP)"/unpacked/quadzen-* -d $(DIST)
	$(MATURIN) sdist --out $(DIST)

# The end-to-end tests make TLS certificates (openssl) and read listening sockets (ss).
test-tools:
	@command -v openssl >/dev/null && command -v ss >/dev/null || \
		(apt-get update -qq && apt-get install -y -qq openssl iproute2)

bench:
	$(CARGO) bench --locked -p quadzen-sim --bench control_step

# quadzen over Zenoh against rotorpy's batched env (docs/benchmarks.md, issue 15). rotorpy and
# torch go into a venv of their own, created when missing, never into $(VENV) nor `make test`.
# rotorpy's batched env also imports stable-baselines3 (its VecEnv base class).
# `make bench-rotorpy BENCH_ARGS="--rounds 3 --seconds 1"` passes options to the script.
ROTORPY_VENV := $(QUADZEN_CACHE)/venv-rotorpy
RPY := $(ROTORPY_VENV)/bin/python
BENCH_ARGS ?=

$(RPY):
	$(PYTHON) -m venv "$(ROTORPY_VENV)"
	$(RPY) -m pip install -q --upgrade pip setuptools wheel
	$(RPY) -m pip install -q "rotorpy[batched]==3.0.0" "stable-baselines3>=2.3"

bench-rotorpy: build $(RPY)
	$(RPY) -m pip install -q --no-build-isolation -e client_py
	$(RPY) client_py/benchmarks/rotorpy_compare.py $(BENCH_ARGS)

# Server memory per env at N = 1, 1024 and 16384 (docs/benchmarks.md, issue 15).
bench-memory: build py-env
	$(VPY) client_py/benchmarks/memory.py $(BENCH_ARGS)

# Removes or flips each physical effect of the plant in turn and checks that the sim suite fails
# (docs/checks.md#mutants). Slow, about two minutes a mutant, so not part of `make test`.
# `make mutants MUTANTS="gyro wind"` runs only the mutants whose names contain those words.
mutants:
	$(PYTHON) server/sim/mutants.py $(MUTANTS)

fmt:
	$(CARGO) fmt --all

# Rewrites the wire's committed description (client_py/quadzen/protocol.json) and golden
# vectors (tests/vectors/) from the Rust definitions; `make test` fails while they differ.
vectors:
	UPDATE_VECTORS=1 $(CARGO) test --release --locked -p quadzen-protocol --test schema --test golden_vectors

clean-cache:
	rm -rf "$(QUADZEN_CACHE)"
