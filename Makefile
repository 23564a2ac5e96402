# aero — build and test.
#   make            build the release library, header-compatible artefacts and the CLI
#   make test       every test: Rust unit + integration (C ABI, sanitizers, valgrind, ONNX
#                   Runtime), Python bindings; Mono and Blender when present (required under
#                   AERO_TEST_ALL=1)
#   make bench      criterion benches (figures go to BENCHMARKS.md by hand)

CARGO  ?= cargo
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python

.PHONY: all build test lint venv bench clean

all: build

build:
	$(CARGO) build --release

# Test-time Python packages: ONNX Runtime (its shared library serves the Rust tests too),
# onnx's checker, numpy, pytest.
venv: $(VENV)/.stamp
$(VENV)/.stamp: tests/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r tests/requirements.txt
	touch $@

ORT_LIB = $$($(PY) tests/ort_path.py)

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --release --all-targets -- -D warnings

test: build venv lint
	ORT_DYLIB_PATH=$(ORT_LIB) AERO_PYTHON=$(abspath $(PY)) $(CARGO) nextest run --release --no-fail-fast
	ORT_DYLIB_PATH=$(ORT_LIB) $(CARGO) test --release --doc

# Binding tests: gymnasium for the Python suite (part of `make test`). Blender as a Python module
# (bpy 4.5, a large wheel that needs numpy < 2, which the main venv's onnx cannot use) goes once
# into its own venv with `make venv-blender`; the Blender suite is skipped without it, except
# under AERO_TEST_ALL=1.
BLENDER_VENV := .venv-blender
.PHONY: venv-bindings venv-blender
test: venv-bindings
venv-bindings: $(VENV)/.stamp-bindings
$(VENV)/.stamp-bindings: $(VENV)/.stamp tests/requirements-bindings.txt
	$(PY) -m pip install --quiet -r tests/requirements-bindings.txt
	touch $@
venv-blender: $(BLENDER_VENV)/.stamp
$(BLENDER_VENV)/.stamp: tests/requirements-blender.txt
	$(PYTHON) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(BLENDER_VENV)/bin/python -m pip install --quiet -r tests/requirements-blender.txt
	touch $@

bench:
	ORT_DYLIB_PATH=$(ORT_LIB) $(CARGO) bench

clean:
	$(CARGO) clean
	rm -rf $(VENV)

# Rewrite include/aero.h from src/ffi with the pinned cbindgen (tests/c_header.rs checks it).
.PHONY: header
header:
	AERO_UPDATE_HEADER=1 $(CARGO) test --release --test c_header committed_header_matches_the_sources

# pkg-config file for linking from this build tree: target/release/aero.pc
# (PKG_CONFIG_PATH=target/release pkg-config --cflags --libs aero).
AERO_VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
build: target/release/aero.pc
target/release/aero.pc: aero.pc.in Cargo.toml
	@mkdir -p $(@D)
	sed -e 's|@PREFIX@|$(abspath .)|' -e 's|@VERSION@|$(AERO_VERSION)|' aero.pc.in > $@
