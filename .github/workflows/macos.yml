# macOS build and smoke tests on a GitHub-hosted runner (see docs/macos.md). Not run by the
# project's CI (.ci/run, Linux); committed so that a macOS runner can pick it up.
name: macos

on:
  workflow_dispatch:
  push:
    tags: ["v*"]

jobs:
  build:
    strategy:
      matrix:
        runner: [macos-14, macos-13]   # arm64, x86_64
    runs-on: ${{ matrix.runner }}
    steps:
      - uses: actions/checkout@v4
      - name: Rust toolchain
        run: rustup toolchain install stable --profile minimal && rustup default stable
      - name: Build
        run: cargo build --release
      - name: Unit tests
        run: cargo test --release --lib
      - name: Install name
        run: |
          install_name_tool -id @rpath/libaero.0.dylib target/release/libaero.dylib
          otool -D target/release/libaero.dylib
      - name: C example
        run: |
          cc -std=c99 -Wall -Wextra -Wpedantic -Werror -Iinclude examples_c/evaluate.c \
             -Ltarget/release -Wl,-rpath,"$PWD/target/release" -laero -o evaluate
          ./evaluate f1 48 3000 2
      - name: Python bindings
        run: |
          python3 -m venv .venv
          .venv/bin/pip install numpy pytest gymnasium onnx onnxruntime
          cd bindings/python
          AERO_LIBRARY="$PWD/../../target/release/libaero.dylib" AERO_HEADER="$PWD/../../include/aero.h" \
            ../../.venv/bin/python -m pytest -q tests
      - name: Wheel
        run: |
          .venv/bin/pip install build delocate
          mkdir -p stage/aero
          cp bindings/python/pyproject.toml bindings/python/setup.py bindings/python/README.md LICENSE stage/
          cp bindings/python/aero/*.py bindings/python/aero/py.typed stage/aero/
          cp target/release/libaero.dylib target/release/aero stage/aero/
          .venv/bin/python -m build --wheel --outdir wheel stage
          .venv/bin/delocate-wheel -w dist wheel/*.whl
      - uses: actions/upload-artifact@v4
        with:
          name: aero-${{ matrix.runner }}
          path: dist/
