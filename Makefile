# All set-up is done here: a fresh machine needs nothing installed by hand.
PY      ?= python3.11
VENV    := .venv
VPY     := $(VENV)/bin/python
BPY_VER ?= 5.0.1
STAMP   := $(VENV)/.stamp-$(BPY_VER)
CORE_SRC := $(wildcard rayvolume_core/src/rayvolume_core/*.c rayvolume_core/src/rayvolume_core/*.h rayvolume_core/src/rayvolume_core/*.py rayvolume_core/src/rayvolume_core/*.pyi) rayvolume_core/pyproject.toml rayvolume_core/setup.py

.PHONY: venv core test test-core test-addon test-compat demo bench extension clean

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

test: core
	$(VPY) -m pytest -q tests

test-core: core
	$(VPY) -m pytest -q tests/core

test-addon: core
	$(VPY) -m pytest -q tests/addon

bench: core
	$(VPY) -m rayvolume_core.bench --out docs

demo: core
	$(VPY) tools/demo.py $(DEMO_ARGS)

extension: core
	$(VPY) tools/build_extension.py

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
	$(COMPAT)/bin/python -m pytest -q tests/addon

clean:
	rm -rf $(VENV) $(COMPAT) build out dist rayvolume_core/build
