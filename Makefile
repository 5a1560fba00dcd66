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

.PHONY: all build demo test lint rust-test bench fmt clean-cache

all: build

build:
	$(CARGO) build --release --locked -p quadzen

demo: build
	@echo "== Table I layout: circle and lemniscate under three drag conditions (simulated) =="
	$(BIN) eval
	@echo
	@echo "== Speed ramp on the circle, 0 to 5 m/s in 30 s (P Fig. 6) =="
	$(BIN) eval --scenario circle_ramp

test: lint rust-test

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --release --locked --workspace --all-targets -- -D warnings

rust-test:
	$(CARGO) test --release --locked --workspace

bench:
	$(CARGO) bench --locked -p quadzen-sim --bench control_step

fmt:
	$(CARGO) fmt --all

clean-cache:
	rm -rf "$(QUADZEN_CACHE)"
