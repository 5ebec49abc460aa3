# All set-up is done here: a fresh machine needs nothing installed by hand.
PY      ?= python3.11
VENV    := .venv
VPY     := $(VENV)/bin/python
BPY_VER ?= 5.0.1
STAMP   := $(VENV)/.stamp-$(BPY_VER)
CORE_SRC := $(wildcard rayvolume_core/src/rayvolume_core/*.c rayvolume_core/src/rayvolume_core/*.h rayvolume_core/src/rayvolume_core/*.py rayvolume_core/src/rayvolume_core/*.pyi) rayvolume_core/pyproject.toml rayvolume_core/setup.py rayvolume_core/build_config.py

.PHONY: venv sysdeps core test test-core test-logic test-addon test-compat demo bench extension wheels test-clang test-arm64 test-windows test-platforms clean

# System packages only (a C compiler, Mesa's software OpenGL, X client libraries): says what is
# missing and why, then installs it with apt-get. venv runs it first, so test and demo do too.
sysdeps:
	@bash tools/ensure_system_deps.sh

venv: $(STAMP)
$(STAMP):
	@bash tools/ensure_system_deps.sh
	test -x $(VPY) || $(PY) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q "bpy==$(BPY_VER)" numpy pytest hypothesis matplotlib setuptools wheel
	touch $@

core: $(VENV)/.stamp-core
$(VENV)/.stamp-core: $(STAMP) $(CORE_SRC)
	$(VPY) -m pip install -q --no-build-isolation --no-deps --force-reinstall ./rayvolume_core
	touch $@

# Tests marked heavy_shaders (pytest.ini) run in a second process with LLVM's optimisation passes
# off: Mesa's llvmpipe compiles their shaders in seconds instead of minutes there (docs/development.md).
HEAVY := GALLIVM_PERF=nopt

test: core test-clang
	$(VPY) -m pytest -q tests -m "not heavy_shaders"
	$(HEAVY) $(VPY) -m pytest -q tests -m heavy_shaders

test-core: core
	$(VPY) -m pytest -q tests/core

test-logic: core
	$(VPY) -m pytest -q tests/logic

test-addon: core
	$(VPY) -m pytest -q tests/addon -m "not heavy_shaders"
	$(HEAVY) $(VPY) -m pytest -q tests/addon -m heavy_shaders

bench: core
	$(VPY) -m rayvolume_core.bench --out docs

demo: core
	$(VPY) tools/demo.py $(DEMO_ARGS)

# zig's clang (pip package ziglang) cross-builds the core for every platform (docs/platforms.md)
ZIG_VER ?= 0.17.1
ZIG     := $(VENV)/.stamp-zig-$(ZIG_VER)
$(ZIG): $(STAMP)
	$(VPY) -m pip install -q "ziglang==$(ZIG_VER)"
	touch $@

# the core's abi3 wheel for linux-x64, linux-arm64, windows-x64, macos-arm64, macos-x64, checked
wheels: $(ZIG)
	$(VPY) tools/build_wheels.py --out dist/wheels

# one extension zip per platform (Blender's --split-platforms): dist/rayvolume-<version>-<platform>.zip
extension: wheels
	$(VPY) tools/build_extension.py --wheels dist/wheels

# The core built by clang (zig cc) through setup.py, in a copy of its sources, and its tests.
test-clang: $(ZIG)
	rm -rf build/clang && mkdir -p build/clang
	cp -r rayvolume_core build/clang/src && rm -rf build/clang/src/build
	ZIG_PYTHON=$(CURDIR)/$(VPY) CC=$(CURDIR)/tools/zig-cc $(VPY) -m pip wheel -q --no-deps --no-build-isolation build/clang/src -w build/clang/wheel
	$(VPY) -m zipfile -e build/clang/wheel/rayvolume_core-*.whl build/clang/site
	PYTHONPATH=$(CURDIR)/build/clang/site $(VPY) -c "import rayvolume_core as r, sys; sys.exit(0 if r.__file__.startswith('$(CURDIR)/build/clang/') else 'not the clang build: ' + r.__file__)"
	PYTHONPATH=$(CURDIR)/build/clang/site $(VPY) -m pytest -q -p no:cacheprovider tests/core

# The whole core test suite on linux-arm64 (the ISA of Apple Silicon too) under qemu-user, in an
# arm64 Debian root with its own Python 3.11 and numpy (tools/arm64_root.sh), after the platform
# cases compared with this machine's results (tools/platform_test.py --arm64).  About 30 minutes.
ARM64 := build/arm64
$(ARM64)/root/.complete:
	bash tools/arm64_root.sh $(ARM64)/root
test-arm64: $(ZIG) core $(ARM64)/root/.complete
	$(VPY) tools/build_wheels.py --target linux-arm64 --out $(ARM64)/wheel
	rm -rf $(ARM64)/site && $(VPY) -m zipfile -e $(ARM64)/wheel/rayvolume_core-*-manylinux_2_28_aarch64.whl $(ARM64)/site
	$(VPY) tools/platform_test.py --arm64 $(ARM64)/root $(ARM64)/site
	PYTHONPATH=$(CURDIR)/$(ARM64)/site qemu-aarch64-static -L $(CURDIR)/$(ARM64)/root $(CURDIR)/$(ARM64)/root/usr/bin/python3.11 \
	    -m pytest -q -p no:cacheprovider tests/core

# The kernels on windows-x64 under Wine (a C driver, tests/platform/driver.c: no Windows Python
# needed) against this machine's results, at every CPU level this machine has.
test-windows: $(ZIG) core
	bash tools/ensure_wine.sh
	$(VPY) tools/platform_test.py

# Everything that can run here; the macOS binaries (and all five wheels) are checked for format,
# architecture, exported init and imports when built.
test-platforms: test-clang test-arm64 test-windows wheels
	$(VPY) tools/check_binaries.py dist/wheels/*.whl

# The add-on's tests against Blender 4.2 LTS (bpy 4.2.x), in a venv of its own. That wheel ships
# no openvdb or OpenImageIO module: VDBs go through addon/logic/vdb_io.py, EXRs through Blender.
# Another LTS: make test-compat COMPAT_BPY=4.5.15 COMPAT=.venv-compat45
COMPAT_BPY ?= 4.2.23
COMPAT ?= .venv-compat
$(COMPAT)/.stamp-$(COMPAT_BPY):
	@bash tools/ensure_system_deps.sh
	test -x $(COMPAT)/bin/python || $(PY) -m venv $(COMPAT)
	$(COMPAT)/bin/python -m pip install -q --upgrade pip
	$(COMPAT)/bin/python -m pip install -q "bpy==$(COMPAT_BPY)" numpy pytest hypothesis setuptools wheel
	$(COMPAT)/bin/python -m pip install -q --no-build-isolation --no-deps ./rayvolume_core
	touch $@

test-compat: $(COMPAT)/.stamp-$(COMPAT_BPY)
	$(COMPAT)/bin/python -m pip install -q --no-build-isolation --no-deps --force-reinstall ./rayvolume_core
	$(COMPAT)/bin/python -m pytest -q tests/logic tests/addon -m "not heavy_shaders"
	$(HEAVY) $(COMPAT)/bin/python -m pytest -q tests/addon -m heavy_shaders

clean:
	rm -rf $(VENV) $(COMPAT) build out dist rayvolume_core/build
