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
	$(CARGO) clippy --release --workspace --all-targets -- -D warnings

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

# Ray for the aero.ray tests (a two-node cluster on loopback; part of `make test`; skipped
# without it, except under AERO_TEST_ALL=1).
.PHONY: venv-ray
test: venv-ray
venv-ray: $(VENV)/.stamp-ray
$(VENV)/.stamp-ray: $(VENV)/.stamp tests/requirements-ray.txt
	$(PY) -m pip install --quiet -r tests/requirements-ray.txt
	touch $@

bench:
	ORT_DYLIB_PATH=$(ORT_LIB) $(CARGO) bench -p aero-benches

clean:
	$(CARGO) clean
	rm -rf $(VENV)

# Rewrite include/aero.h from src/ffi with the pinned cbindgen (tests/c_abi/header.rs checks it).
.PHONY: header
header:
	AERO_UPDATE_HEADER=1 $(CARGO) test --release --test c_abi header::committed_header_matches_the_sources

# pkg-config file for linking from this build tree: target/release/aero.pc
# (PKG_CONFIG_PATH=target/release pkg-config --cflags --libs aero). It sets an rpath to the
# build tree; the installed aero.pc does not.
AERO_VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
AERO_MAJOR   := $(word 1,$(subst ., ,$(AERO_VERSION)))
AERO_MINOR   := $(word 2,$(subst ., ,$(AERO_VERSION)))
AERO_SONAME  := libaero.so.$(AERO_MAJOR)
build: target/release/aero.pc
target/release/aero.pc: aero.pc.in Cargo.toml
	@mkdir -p $(@D)
	sed -e 's|@PREFIX@|$(abspath .)|' -e 's|@LIBDIR@|$${prefix}/target/release|' \
	    -e 's|@RPATH@|-Wl,-rpath,$${libdir} |' -e 's|@VERSION@|$(AERO_VERSION)|' aero.pc.in > $@

# Install the C library: make install PREFIX=/opt/aero (default /usr/local; DESTDIR stages).
#   include/aero.h, lib/libaero.so.X.Y.Z (SONAME libaero.so.X) with its two links,
#   lib/libaero.a, lib/pkgconfig/aero.pc, lib/cmake/aero/aeroConfig{,Version}.cmake
# aero.pc and the CMake files find the prefix from their own location, so an installed tree can
# be moved (make dist packs one). The SONAME is set on the installed copy (patchelf), so
# programs linked in the build tree
# keep finding target/release/libaero.so. `install-files` installs LIBSRC's libraries without
# building (the tests install the libraries built with them).
PREFIX  ?= /usr/local
LIBSRC  ?= target/release
DESTDIR ?=
prefix  := $(abspath $(PREFIX))
libdest := $(DESTDIR)$(prefix)/lib
.PHONY: install install-files
install: build
	$(MAKE) --no-print-directory install-files
install-files:
	install -d $(DESTDIR)$(prefix)/include $(libdest)/pkgconfig $(libdest)/cmake/aero
	install -m 644 include/aero.h $(DESTDIR)$(prefix)/include/aero.h
	install -m 755 $(LIBSRC)/libaero.so $(libdest)/libaero.so.$(AERO_VERSION)
	patchelf --set-soname $(AERO_SONAME) $(libdest)/libaero.so.$(AERO_VERSION)
	ln -sf libaero.so.$(AERO_VERSION) $(libdest)/$(AERO_SONAME)
	ln -sf $(AERO_SONAME) $(libdest)/libaero.so
	install -m 644 $(LIBSRC)/libaero.a $(libdest)/libaero.a
	strip --strip-debug $(libdest)/libaero.a
	sed -e 's|@PREFIX@|$${pcfiledir}/../..|' -e 's|@LIBDIR@|$${prefix}/lib|' -e 's|@RPATH@||' \
	    -e 's|@VERSION@|$(AERO_VERSION)|' aero.pc.in > $(libdest)/pkgconfig/aero.pc
	sed -e 's|@SHARED_FILE@|libaero.so.$(AERO_VERSION)|' -e 's|@SONAME@|$(AERO_SONAME)|' \
	    cmake/aeroConfig.cmake.in > $(libdest)/cmake/aero/aeroConfig.cmake
	sed -e 's|@VERSION@|$(AERO_VERSION)|' -e 's|@VERSION_MAJOR@|$(AERO_MAJOR)|' \
	    -e 's|@VERSION_MINOR@|$(AERO_MINOR)|' \
	    cmake/aeroConfigVersion.cmake.in > $(libdest)/cmake/aero/aeroConfigVersion.cmake

# Packaging tools (build, auditwheel, mypy) in the test venv.
.PHONY: venv-dist
test: venv-dist
venv-dist: $(VENV)/.stamp-dist
$(VENV)/.stamp-dist: $(VENV)/.stamp tests/requirements-dist.txt
	$(PY) -m pip install --quiet -r tests/requirements-dist.txt
	touch $@

# Python wheel with libaero.so and the aero CLI (aero/aero) inside the package, made manylinux by
# auditwheel: dist/aero-VERSION-py3-none-manylinux_*.whl. `wheel-files` packs LIBSRC's
# libraries (and BINSRC's CLI) without building; WHEEL_OUT is where the wheel goes.
BINSRC     ?= target/release
WHEEL_OUT  ?= dist
WHEEL_WORK ?= target/wheel
.PHONY: wheel wheel-files wheel-windows wheel-windows-files
wheel: build venv-dist
	$(MAKE) --no-print-directory wheel-files
wheel-files:
	$(call stage-python,$(WHEEL_WORK)/src,$(LIBSRC)/libaero.so,$(BINSRC)/aero)
	$(PY) -m build --wheel --outdir $(WHEEL_WORK)/linux $(WHEEL_WORK)/src
	PATH=$(abspath $(dir $(PY))):$$PATH $(PY) -m auditwheel repair --wheel-dir $(WHEEL_OUT) $(WHEEL_WORK)/linux/aero-*.whl

# The same package for Windows with aero.dll and aero.exe: aero-VERSION-py3-none-win_amd64.whl.
wheel-windows: windows venv-dist
	$(MAKE) --no-print-directory wheel-windows-files
wheel-windows-files:
	$(call stage-python,$(WHEEL_WORK)/src-windows,$(WINDOWS_DIR)/aero.dll,$(WINDOWS_DIR)/aero.exe)
	# The mingw build keeps its symbol tables (about 3 MB of aero.dll's 12 MB).
	x86_64-w64-mingw32-strip --strip-unneeded $(WHEEL_WORK)/src-windows/aero/aero.dll \
	    $(WHEEL_WORK)/src-windows/aero/aero.exe
	$(PY) -m build --wheel --outdir $(WHEEL_OUT) -C--build-option=--plat-name=win_amd64 \
	    $(WHEEL_WORK)/src-windows

# $(call stage-python,DIR,LIBRARY,CLI): the Python package in DIR, LIBRARY and CLI inside it.
define stage-python
rm -rf $(1) && mkdir -p $(1)/aero/ray $(WHEEL_OUT)
cp bindings/python/pyproject.toml bindings/python/setup.py bindings/python/README.md \
   LICENSE $(1)/
cp bindings/python/aero/*.py bindings/python/aero/py.typed $(1)/aero/
cp bindings/python/aero/ray/*.py $(1)/aero/ray/
cp $(2) $(1)/aero/
cp $(3) $(1)/aero/
endef

# Blender extension zips, one per platform (aero_tunnel-VERSION-{linux,windows}_x64.zip), built
# by Blender's own `extension build --split-platforms` from the Blender venv, with the wheels in
# BLENDER_WHEELS (default: the ones in dist/) inside.
BLENDER_PY     := $(BLENDER_VENV)/bin/python
BLENDER_WHEELS ?= $(wildcard dist/aero-$(AERO_VERSION)-*.whl)
BLENDER_OUT    ?= dist
.PHONY: blender-extension
blender-extension: venv-blender
	$(BLENDER_PY) scripts/build_blender_extension.py --out $(BLENDER_OUT) \
	    --work target/blender $(BLENDER_WHEELS)

# Windows, cross-built with mingw-w64 (rustup target add x86_64-pc-windows-gnu): aero.dll, its
# import library libaero.dll.a, libaero.a and aero.exe in target/x86_64-pc-windows-gnu/release.
# tests/c_abi/windows.rs runs the C examples built against it under Wine.
WINDOWS_TARGET := x86_64-pc-windows-gnu
WINDOWS_DIR    := target/$(WINDOWS_TARGET)/release
.PHONY: windows
windows:
	$(CARGO) build --release --lib --bin aero --target $(WINDOWS_TARGET)

# Unity package (UPM) as a folder and a tarball: dist/com.aero.bindings/ and
# dist/com.aero.bindings-VERSION.tgz (npm layout, top folder `package/`). It adds to
# bindings/csharp LICENSE.md, CHANGELOG.md and Plugins/x86_64/{libaero.so,aero.dll}, whose
# committed .meta files (importer settings per platform) come from bindings/csharp/Dist~.
UNITY_PACKAGE     := com.aero.bindings
UNITY_OUT         ?= dist
UNITY_LINUX_LIB   ?= $(LIBSRC)/libaero.so
UNITY_WINDOWS_LIB ?= $(WINDOWS_DIR)/aero.dll
unity_dir = $(UNITY_OUT)/$(UNITY_PACKAGE)
.PHONY: unity unity-files
unity: build windows
	$(MAKE) --no-print-directory unity-files
unity-files:
	rm -rf $(unity_dir) && mkdir -p $(unity_dir)
	tar -C bindings/csharp --exclude='./Tests~' --exclude='./Dist~' -cf - . | tar -C $(unity_dir) -xf -
	cp -r bindings/csharp/Dist~/. $(unity_dir)/
	cp LICENSE $(unity_dir)/LICENSE.md
	cp CHANGELOG.md $(unity_dir)/CHANGELOG.md
	cp $(UNITY_LINUX_LIB) $(unity_dir)/Plugins/x86_64/libaero.so
	cp $(UNITY_WINDOWS_LIB) $(unity_dir)/Plugins/x86_64/aero.dll
	x86_64-w64-mingw32-strip --strip-unneeded $(unity_dir)/Plugins/x86_64/aero.dll
	tar -C $(unity_dir) --sort=name --owner=0 --group=0 --numeric-owner --mtime=@0 \
	    --transform 's,^\.,package,' -czf $(UNITY_OUT)/$(UNITY_PACKAGE)-$(AERO_VERSION).tgz .

# Every artefact, versioned from Cargo.toml, into dist/:
#   aero-VERSION-linux-x86_64.tar.gz     the `make install` tree (header, libaero.so.VERSION with
#                                        its links, libaero.a, aero.pc, CMake package, CLI)
#   aero-VERSION-windows-x86_64.zip      aero.dll, libaero.dll.a, libaero.a, aero.exe, aero.h
#   aero-VERSION-py3-none-manylinux_*.whl, aero-VERSION-py3-none-win_amd64.whl
#   aero_tunnel-VERSION-{linux,windows}_x64.zip          Blender extensions
#   com.aero.bindings/, com.aero.bindings-VERSION.tgz    Unity package
#   SHA256SUMS
linux_tree   := aero-$(AERO_VERSION)-linux-x86_64
windows_tree := aero-$(AERO_VERSION)-windows-x86_64
.PHONY: dist
dist: build windows venv-dist venv-blender
	rm -rf dist target/dist && mkdir -p dist target/dist
	$(MAKE) --no-print-directory install-files PREFIX=target/dist/$(linux_tree)
	install -d target/dist/$(linux_tree)/bin target/dist/$(linux_tree)/share/doc/aero
	install -m 755 target/release/aero target/dist/$(linux_tree)/bin/aero
	install -m 644 LICENSE CHANGELOG.md README.md target/dist/$(linux_tree)/share/doc/aero/
	tar -C target/dist --sort=name --owner=0 --group=0 --numeric-owner \
	    -czf dist/$(linux_tree).tar.gz $(linux_tree)
	install -d target/dist/$(windows_tree)/bin target/dist/$(windows_tree)/lib \
	    target/dist/$(windows_tree)/include
	install -m 755 $(WINDOWS_DIR)/aero.dll $(WINDOWS_DIR)/aero.exe target/dist/$(windows_tree)/bin/
	x86_64-w64-mingw32-strip --strip-unneeded target/dist/$(windows_tree)/bin/aero.dll \
	    target/dist/$(windows_tree)/bin/aero.exe
	install -m 644 $(WINDOWS_DIR)/libaero.dll.a $(WINDOWS_DIR)/libaero.a \
	    target/dist/$(windows_tree)/lib/
	install -m 644 include/aero.h target/dist/$(windows_tree)/include/
	install -m 644 LICENSE CHANGELOG.md README.md target/dist/$(windows_tree)/
	cd target/dist && $(abspath $(PY)) -m zipfile -c $(abspath dist)/$(windows_tree).zip $(windows_tree)
	$(MAKE) --no-print-directory wheel-files wheel-windows-files
	$(MAKE) --no-print-directory blender-extension
	$(MAKE) --no-print-directory unity-files
	cd dist && sha256sum *.tar.gz *.zip *.whl *.tgz > SHA256SUMS
	@ls -l dist
