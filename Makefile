# The two newcomer commands: `make demo` and `make test`. Each creates .venv when missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# Reinstall when the project's dependencies change.
$(VENV)/.core: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(VENV)/.full: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e ".[sim,dev,view,realsense]"
	touch $(VENV)/.core $@

# pyrealsense2 loads libusb-1.0 (Debian's libusb-1.0-0), installed here when missing and root.
$(VENV)/.realsense-debs: | $(BIN)/python
	@if ! ldconfig -p | grep -q 'libusb-1\.0\.so\.0'; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	      apt-get install -y -qq --no-install-recommends libusb-1.0-0 >/dev/null; \
	  else echo "libusb-1.0-0 is missing (not root): the RealSense tests will skip"; exit 0; fi; \
	fi; touch $@

demo: $(VENV)/.core
	$(BIN)/skelgrasp demo --out demo_out

test: $(VENV)/.full $(VENV)/.realsense-debs
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

bench: $(VENV)/.full
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/speed.py

clean:
	rm -rf $(VENV) demo_out .pytest_cache
