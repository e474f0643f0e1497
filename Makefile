# The two newcomer commands: `make demo` and `make test`. Each creates .venv when missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

# Debian's ROS 1 for the node and its tests; a venv sees it through a .pth file, after its own
# site-packages (so the venv's numpy wins), when its Python is the system's minor version.
ROS_DEBS := python3-rospy python3-rosmaster rosout python3-sensor-msgs python3-std-srvs \
	python3-geometry-msgs python3-visualization-msgs python3-rosbag python3-genpy \
	python3-roslaunch
ROS_DIST := /usr/lib/python3/dist-packages

.PHONY: demo test lint bench clean ros-deps ros-demo

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# Reinstall when the project's dependencies or its compiled kernels change: the install
# compiles the kernels (the .pyx beside their modules) with the system's C compiler.
KERNELS := $(wildcard src/skelgrasp/_*.pyx src/skelgrasp/*/_*.pyx src/skelgrasp/_*.pxd \
	src/skelgrasp/*/_*.pxd)
BUILD := pyproject.toml setup.py $(KERNELS)

# A C compiler for the kernels: Debian's gcc, installed when missing and root (CI).
$(VENV)/.cc: | $(BIN)/python
	@if ! command -v cc >/dev/null && ! command -v gcc >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian's gcc for the compiled kernels"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	      apt-get install -y -qq --no-install-recommends gcc libc6-dev >/dev/null; \
	  else echo "no C compiler: install gcc (Debian: sudo apt install build-essential)"; exit 1; fi; \
	fi; touch $@

$(VENV)/.core: $(BUILD) | $(BIN)/python $(VENV)/.cc
	$(BIN)/pip install --quiet -e .
	touch $@

$(VENV)/.full: $(BUILD) | $(BIN)/python $(VENV)/.cc
	$(BIN)/pip install --quiet -e ".[sim,dev,ray,ros,view,realsense]"
	touch $(VENV)/.core $@

# As root (CI), installs what is missing, quietly; elsewhere the ROS tests skip with the reason.
ros-deps: | $(BIN)/python
	@missing=$$(for p in $(ROS_DEBS); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ] && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing Debian's ROS 1:" $$missing; \
		{ apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
			--no-install-recommends $$missing >/dev/null; } \
		|| echo "could not install Debian's ROS 1: the ROS tests will skip"; \
	fi
	@if [ -d $(ROS_DIST)/rospy ] && [ "$$($(BIN)/python -c 'import sys; print(sys.version_info[:2])')" \
		= "$$(/usr/bin/python3 -c 'import sys; print(sys.version_info[:2])')" ]; then \
		echo $(ROS_DIST) > "$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/_debian_ros.pth"; \
	fi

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

# The suite on every core (pytest-xdist): the tests that must not run side by side share a
# worker (xdist_group marks, tests/conftest.py). TEST_WORKERS=1 runs them in one worker.
TEST_WORKERS ?= $(shell nproc 2>/dev/null || echo 2)
test: $(VENV)/.full ros-deps $(VENV)/.realsense-debs
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

# A master on a free loopback port, the sample frames as a bag played into the node once it is
# ready, its grasps; the node's log in ros_demo_out/.
ros-demo: $(VENV)/.full ros-deps
	$(BIN)/python -m skelgrasp.ros.demo

bench: $(VENV)/.full
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/speed.py

clean:
	rm -rf $(VENV) demo_out ros_demo_out .pytest_cache
