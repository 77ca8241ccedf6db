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

install: ## Build the Rust extension (release) and install ecotraj with its deps (editable, with pytest)
	$(PIP) install $(BUILD_ISOLATION) -e '.[dev]'

demo: install ## Install, then run the main job on the bundled data (figure in out/demo.png)
	@mkdir -p out
	ecotraj simulate --vehicle truck --cycle HWFET --road steep --planner qp --plot out/demo.png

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
