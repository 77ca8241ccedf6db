# ecotraj: the targets below are the one source of truth for building, testing and the demo.
# Needs Rust (cargo) and Python >= 3.9 with pip; maturin is fetched by pip if absent.

PYTHON ?= python3
PIP    ?= $(PYTHON) -m pip
CARGO  ?= cargo
# With maturin installed, build in the current environment (faster, no download).
BUILD_ISOLATION := $(if $(shell $(PYTHON) -c "import maturin" 2>/dev/null && echo yes),--no-build-isolation,)

.DEFAULT_GOAL := help
.PHONY: help install demo test test-rust test-python bench lint fmt

help: ## Show this help
	@awk 'BEGIN {FS = ":.*?## "} /^[a-zA-Z_-]+:.*?## / {printf "  \033[36m%-12s\033[0m %s\n", $$1, $$2}' $(MAKEFILE_LIST)

# maturin builds in its own target folder: sharing target/ with cargo test (other features,
# another PYO3 environment) made every install rebuild from scratch.
install: ## Build the Rust extension (release) and install ecotraj with its deps (editable, with pytest, Dask, FASTSim and SUMO)
	CARGO_TARGET_DIR=target/maturin $(PIP) install $(BUILD_ISOLATION) -e '.[dev,dask,fastsim,sumo]'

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

test: install test-rust test-python ## Install what the tests need, run cargo test and pytest

test-rust: ## cargo test over the workspace
	$(CARGO) test --workspace

test-python: ## pytest through the installed package
	$(PYTHON) -m pytest tests/python -q

bench: ## Solve-latency benchmarks (criterion)
	$(CARGO) bench

lint: ## cargo fmt --check and clippy with warnings as errors
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

fmt: ## Format the Rust code
	$(CARGO) fmt --all
