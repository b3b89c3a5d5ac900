# Two entry points a newcomer needs: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: venv blender-venv browser demo test test-all lint bench clean

# Blender (the `bpy` wheel, Python 3.11, numpy < 2) in its own venv: the Blender
# tests (tests/test_blender.py) drive it as a subprocess, as a user's Blender runs the add-on.
PYTHON_BLENDER ?= python3.11
BPY_VERSION    := 5.0.1
BLENDER_VENV   := .venv-blender
BLENDER_STAMP  := $(BLENDER_VENV)/.installed

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,bench,compute]'
	# the bytecode a wheel install compiles (an editable install leaves it to the first
	# import, which writes nothing under PYTHONDONTWRITEBYTECODE): every command reads it
	$(BIN)/python -m compileall -q hdt_pipeline benchmarks
	touch $(STAMP)

venv: $(STAMP)

$(BLENDER_STAMP):
	$(PYTHON_BLENDER) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install --quiet 'bpy==$(BPY_VERSION)'
	touch $(BLENDER_STAMP)

blender-venv: $(BLENDER_STAMP)

# Headless Chromium from Debian's packages: the viewer's browser tests (tests/test_viewer.py)
# and `hdt bench view` load its pages with software WebGL (SwiftShader).
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
browser:
	@command -v chromium >/dev/null || { $(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq chromium; }

demo: $(STAMP)
	$(BIN)/hdt demo --out demo_out

# The suite runs on every core (pytest-xdist), a test file per worker so that a file's
# module fixtures are built once; most tests wait on a child process (the CLI, Blender, Chromium).
PYTEST_JOBS ?= auto
test: $(STAMP) $(BLENDER_STAMP) browser
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -m "not slow" -q -n $(PYTEST_JOBS) --dist loadfile

test-all: $(STAMP) $(BLENDER_STAMP) browser
	$(BIN)/python -m pytest -q -n $(PYTEST_JOBS) --dist loadfile

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP) $(BLENDER_STAMP) browser
	$(BIN)/hdt bench

clean:
	rm -rf $(VENV) $(BLENDER_VENV) demo_out .pytest_cache
