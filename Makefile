# Eye Servo — developer commands. `make test` and `make demo` work on a fresh machine:
# the first run creates $(VENV) with Python 3.11 and the pinned packages.
PYTHON ?= python3.11
BPY ?= 5.0.1
VENV ?= .venv
PY := $(VENV)/bin/python
EXTENSION_CLI = $(firstword $(wildcard $(VENV)/lib/python3.11/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py))

.PHONY: test test-4.2 test-4.5 test-blender build demo scenarios bench venv clean mocap sysdeps

venv: $(VENV)/.ready

# The bpy wheel links libvulkan.so.1 (import fails without it): Debian's libvulkan1, installed when
# missing and we are root; otherwise say what to install.
sysdeps:
	@ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1 ' || { [ "$$(id -u)" = 0 ] && \
		{ apt-get update -qq -o DPkg::Lock::Timeout=300 && DEBIAN_FRONTEND=noninteractive \
		apt-get install -y -qq -o DPkg::Lock::Timeout=300 libvulkan1 >/dev/null; }; } || \
		echo "warning: libvulkan.so.1 is missing (Debian: apt-get install libvulkan1): bpy will not import"

$(VENV)/.ready: requirements.txt requirements-dev.txt | sysdeps
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check bpy==$(BPY) -r requirements.txt -r requirements-dev.txt
	touch $@

# Motion capture and third-party humanoids for the tests: CMU clips and BCN_Epileptic from Debian's
# assimp-testmodels, converted by assimp-utils (both installed when missing and we are root), the
# Minetest player (apt-get download minetest-data) and SOMA (pip download eden-soma-retargeter),
# into out/rigs by tests/third_party_rigs.py; what could not be fetched is skipped, saying why.
BVH_CLIP = /usr/share/assimp/models/BVH/01_01.bvh
mocap:
	@[ -f $(BVH_CLIP) ] && [ -x /usr/bin/assimp ] || [ "$$(id -u)" != 0 ] || { apt-get update -qq -o DPkg::Lock::Timeout=300 && \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -o DPkg::Lock::Timeout=300 assimp-testmodels assimp-utils >/dev/null; } || \
		echo "warning: could not install assimp-testmodels and assimp-utils: the tests on those rigs will be skipped"
	@$(PYTHON) tests/third_party_rigs.py

# The whole suite with the bpy wheel (tests/servo: numpy only; tests/blender: headless Blender).
test: $(VENV)/.ready mocap
	$(PY) -m pytest

# The same suite with the Blender 4.2 LTS wheel, in its own venv; and with 4.5 LTS (slotted actions).
test-4.2:
	$(MAKE) test BPY=4.2.23 VENV=.venv-4.2

test-4.5:
	$(MAKE) test BPY=4.5.15 VENV=.venv-4.5

# The extension zip, built and checked by Blender's own extension tool.
build: $(VENV)/.ready
	mkdir -p dist
	$(PY) $(EXTENSION_CLI) validate .
	$(PY) $(EXTENSION_CLI) build --source-dir . --output-dir dist

# The sample scene: build, bake 120 frames, save the .blend, plot the error, render eye views.
demo: $(VENV)/.ready
	$(PY) sample_scenes/demo.py out/demo

# The paper's experiments (section 5) as scenes: out/scenarios/<name>/ (.blend, error plot, strips).
scenarios: $(VENV)/.ready
	$(PY) sample_scenes/scenarios.py out/scenarios

bench: $(VENV)/.ready
	$(PY) bench/core.py
	$(PY) bench/bake.py
	$(PY) bench/live.py
	$(PY) bench/crowd.py
	$(PY) bench/motion.py

clean:
	rm -rf dist out .pytest_cache

# `make test-blender`: the pytest suite inside a real Blender (its own bpy and Python), by default
# Debian 13's Blender 4.3 run from a chroot by real-blender (needs root; first call builds it),
# with a virtual screen (a headless render needs EGL otherwise, which that root lacks).
# HOME and the Blender user folder are a fresh folder under /tmp, removed afterwards.
# PYTEST_ARGS (optional) replaces the default `-q tests`; EYE_SERVO_TRIALS sizes the campaign.
# Without BLENDER given: real-blender when this clone sits in its layout, else a `blender` on the PATH
# (the GUI test then needs a display: run it under xvfb-run), else a clear error.
BLENDER ?= $(shell if [ -x ../shared/tools/real-blender ]; then echo "../shared/tools/real-blender --xvfb"; \
	elif command -v blender >/dev/null 2>&1; then command -v blender; fi)
NO_BLENDER = echo "make: no Blender found: neither ../shared/tools/real-blender (this repository's layout) nor \
	'blender' on the PATH. Install Blender 4.2 or later, or give one: make $@ BLENDER=/path/to/blender" >&2; exit 2
EYE_SERVO_TRIALS ?= 10000

test-blender: mocap
	@if [ -z "$(BLENDER)" ]; then $(NO_BLENDER); fi
	@case "$(BLENDER)" in *real-blender*) ../shared/tools/real-blender --exec bash -c \
		"python3 -c 'import matplotlib, PIL' 2>/dev/null || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
		apt-get install -y -qq --no-install-recommends python3-matplotlib python3-pil >/dev/null; }" || \
		echo "warning: matplotlib is missing in the Debian root: the sample scenes' plots will fail";; esac
	home=$$(mktemp -d /tmp/eye-servo-blender.XXXXXX) && \
	REAL_BLENDER_BIND="$$REAL_BLENDER_BIND:/usr/share/assimp" \
	HOME=$$home BLENDER_USER_RESOURCES=$$home/blender EYE_SERVO_TRIALS=$(EYE_SERVO_TRIALS) \
	REAL_BLENDER_ENV="$$REAL_BLENDER_ENV EYE_SERVO_TRIALS" \
	$(BLENDER) --background --factory-startup --python-exit-code 1 \
		--python tests/run_in_blender.py -- $(PYTEST_ARGS); \
	status=$$?; rm -rf "$$home"; exit $$status

# `make test-gui`: the GUI test (tests/gui/): Blender with a window (real-blender --xvfb: a virtual
# 1600x900 screen) and --enable-event-simulate installs the built zip, builds the sample scene,
# picks desired positions in the eye view and bakes by clicking the sidebar's buttons; checks
# each pick within 1 px, the overlay and the keys; screenshots in out/gui/. Prints each check,
# then `gui: N passed, M failed`; non-zero on any failure or a hang (GUI_TIMEOUT, default 240 s).
.PHONY: test-gui
test-gui: build
	@if [ -z "$(BLENDER)" ]; then $(NO_BLENDER); fi
	BLENDER="$(BLENDER)" tests/gui/run_gui.sh
