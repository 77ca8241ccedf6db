# ecotraj: the targets below are the one source of truth for building, testing and the demo.
# Needs Rust (cargo) and Python >= 3.9 with pip; maturin is fetched by pip if absent.

PYTHON ?= python3
PIP    ?= $(PYTHON) -m pip
CARGO  ?= cargo
MATURIN ?= maturin
# With maturin installed, build in the current environment (faster, no download).
BUILD_ISOLATION := $(if $(shell $(PYTHON) -c "import maturin" 2>/dev/null && echo yes),--no-build-isolation,)

.DEFAULT_GOAL := help
.PHONY: help install demo test test-rust test-python typecheck test-examples test-c test-dist dist docs bench lint fmt

help: ## Show this help
	@awk 'BEGIN {FS = ":.*?## "} /^[a-zA-Z_-]+:.*?## / {printf "  \033[36m%-12s\033[0m %s\n", $$1, $$2}' $(MAKEFILE_LIST)

# maturin builds in its own target folder: sharing target/ with cargo test (other features,
# another PYO3 environment) made every install rebuild from scratch.
install: ## Build the Rust extension (release) and install ecotraj editable with every extra and the dev tools
	CARGO_TARGET_DIR=target/maturin $(PIP) install $(BUILD_ISOLATION) -e '.[dev,all]'

# The demo compares the three planners on the first 300 s of HWFET's paper window (12..750 s):
# the NLP (IPOPT, about 10 ms a step) over the whole window would take the demo past two minutes
# on a 2-core machine. It installs first unless the installed extension is newer than every Rust
# source and the build files (an unchanged tree then skips a rebuild of about a minute).
demo: ## Install (if the sources changed), then compare qp, sqp and nlp on HWFET steep (figure in out/demo.png)
	@if [ -f python/ecotraj/_core.abi3.so ] && $(PYTHON) -c "import ecotraj._core, casadi" 2>/dev/null \
	   && [ -z "$$(find crates Cargo.toml Cargo.lock pyproject.toml -type f -newer python/ecotraj/_core.abi3.so 2>/dev/null | head -n 1)" ]; then \
	   echo "ecotraj is installed and newer than its sources (make install rebuilds it)"; \
	 else $(MAKE) --no-print-directory install; fi
	@mkdir -p out
	@echo "demo: qp, sqp and nlp on the first 300 s of HWFET's paper window (12..750 s), so that it finishes within two minutes"
	ecotraj compare --vehicle truck --cycle HWFET --road steep --planners qp,sqp,nlp --start 12 --end 312 --plot out/demo.png

test: install test-rust test-python typecheck test-examples test-c docs test-dist ## Install what the tests need, run every check below


test-rust: ## cargo test over the workspace
	$(CARGO) test --workspace

test-python: ## pytest through the installed package
	$(PYTHON) -m pytest tests/python -q

typecheck: ## stubtest of ecotraj._core against _core.pyi, and mypy over the package
	$(PYTHON) -m mypy.stubtest ecotraj._core
	$(PYTHON) -m mypy -p ecotraj

test-examples: ## Run every Python example of examples/ (figures and files go to a temporary folder)
	@set -e; out=$$(mktemp -d); for f in examples/*.py; do case $$f in */_*) continue;; esac; echo "example $$f"; ECOTRAJ_EXAMPLE_OUT=$$out $(PYTHON) $$f > $$out/log.txt || { cat $$out/log.txt; exit 1; }; done; rm -rf $$out

# The C example links eco-c's static library and plans recorded problems; check_plan.py
# compares its plans with the Rust planner's (through the installed Python package).
C_EXAMPLE := target/debug/eco_plan_example
test-c: ## Build eco-c, compile examples/c/plan.c with cc and compare its plans with the Rust planner's
	$(CARGO) build -p eco-c
	cc -std=c99 -Wall -Wextra -Werror -O1 -Icrates/eco-c/include -o $(C_EXAMPLE) examples/c/plan.c target/debug/libeco_c.a -lm -lpthread -ldl
	$(PYTHON) examples/c/check_plan.py $(C_EXAMPLE) tests/fixtures/horizon_problems.json

# Release artefacts: the sdist, and a manylinux wheel built with zig as the linker (so that
# the glibc the tag names is the one linked against), stripped, audited by maturin.
MANYLINUX ?= manylinux_2_17
# zig from the ziglang package (the dev extra) of $(PYTHON), on PATH for maturin.
ZIG_PATH = $(shell $(PYTHON) -c "import os, ziglang; print(os.path.dirname(ziglang.__file__))"):$$PATH
dist: ## Build the sdist and a manylinux abi3 wheel into dist/
	$(MATURIN) sdist -o dist
	PATH="$(ZIG_PATH)" $(MATURIN) build --release --strip --zig --compatibility $(MANYLINUX) -o dist

# What CI checks of a release: a wheel built from the unpacked sdist in a clean folder with a
# fresh target folder (nothing cached can hide a file the sdist lacks), installed without
# extras in a fresh venv, then a smoke run.
test-dist: ## Build the sdist, a wheel from it in a clean folder, install it in a fresh venv and smoke-test it
	@set -e; tmp=$$(mktemp -d); trap 'rm -rf $$tmp' EXIT; \
	$(MATURIN) sdist -o $$tmp/sdist; \
	tar -xzf $$tmp/sdist/*.tar.gz -C $$tmp; src=$$(ls -d $$tmp/ecotraj-*/); \
	(cd $$src && PATH="$(ZIG_PATH)" CARGO_TARGET_DIR=$$tmp/target $(MATURIN) build --release --strip --zig --compatibility $(MANYLINUX) -o $$tmp/wheels); \
	$(PYTHON) -m venv $$tmp/venv; \
	$$tmp/venv/bin/pip install -q $$tmp/wheels/*.whl; \
	$$tmp/venv/bin/python tests/dist_smoke.py $$tmp/wheels/*.whl
	$(CARGO) package -p eco-core --allow-dirty --quiet
	@echo "cargo package -p eco-core: the crate builds from its package alone"

docs: ## The HTML API reference of the Python package (pdoc) into target/docs, and rustdoc of eco-core
	$(PYTHON) -m pdoc -o target/docs/python ecotraj ecotraj._core $(addprefix ecotraj.,simulation compare fit optimum sweep tables journal bench plots nlp extras safety sumo)
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc -p eco-core -p eco-c --no-deps
	@echo "API reference: target/docs/python/index.html, target/doc/eco_core/index.html"

bench: ## Solve-latency benchmarks (criterion)
	$(CARGO) bench

lint: ## cargo fmt --check and clippy with warnings as errors
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

fmt: ## Format the Rust code
	$(CARGO) fmt --all
