# snake_shape_ros: the two user commands are `make demo` and `make test`; both run `make setup`.
# ROS 2 Jazzy comes from the ros-jazzy-* wheels into .venv (no apt ROS on these machines).

PYTHON ?= python3.11
VENV := .venv
VENV_ABS := $(abspath $(VENV))
VPY := $(VENV)/bin/python
STAMPS := $(VENV)/.stamps
IFACE_BUILD := build/snake_shape_interfaces
IFACE_SOURCES := $(shell find snake_shape_interfaces -type f)
REQUIREMENTS := requirements/ros.txt requirements/runtime.txt requirements/dev.txt requirements/constraints.txt

# DDS stays on loopback; tests pick their own ROS_DOMAIN_ID per test from this base.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 17

.PHONY: setup test lint docs demo benchmark robustness report clean

setup: $(STAMPS)/editable

$(STAMPS)/requirements: $(REQUIREMENTS)
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -c requirements/constraints.txt \
		-r requirements/ros.txt -r requirements/runtime.txt -r requirements/dev.txt
	mkdir -p $(STAMPS) && touch $@

# The wheels' CMake defect is handled inside snake_shape_interfaces/CMakeLists.txt, so a
# failing configure step here is a real failure.
$(STAMPS)/interfaces: $(STAMPS)/requirements $(IFACE_SOURCES)
	mkdir -p build
	AMENT_PREFIX_PATH=$(VENV_ABS) cmake -S snake_shape_interfaces -B $(IFACE_BUILD) \
		-DCMAKE_PREFIX_PATH=$(VENV_ABS) -DPython3_EXECUTABLE=$(VENV_ABS)/bin/python \
		-DCMAKE_INSTALL_PREFIX=$(VENV_ABS) -DBUILD_TESTING=OFF > $(IFACE_BUILD).configure.log 2>&1 \
		|| { cat $(IFACE_BUILD).configure.log; exit 1; }
	AMENT_PREFIX_PATH=$(VENV_ABS) cmake --build $(IFACE_BUILD) -j2 > $(IFACE_BUILD).build.log 2>&1 \
		|| { tail -50 $(IFACE_BUILD).build.log; exit 1; }
	cmake --install $(IFACE_BUILD) > /dev/null
	touch $@

$(STAMPS)/editable: $(STAMPS)/interfaces setup.py setup.cfg package.xml
	$(VPY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $@

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# ../shared/ros-tools (ros2 CLI, launch, launch_ros) where the machine has it: the launch tests
# use it and skip, naming it, where it is absent.  The project never needs it otherwise.
ROS_TOOLS := ../shared/ros-tools/install

test: setup
	if test -x $(ROS_TOOLS); then $(ROS_TOOLS) $(VENV); fi
	$(VPY) -m pytest test

# The manual (Sphinx + MyST) into build/docs/html: warnings are errors and every reference is
# checked (-n), so a broken link, a missing page or a stale reference marker fails the build.
docs: setup
	$(VENV)/bin/sphinx-build -E -W --keep-going -n -q -b html -d build/docs/doctrees doc build/docs/html

demo: setup
	$(VPY) -m snake_shape_ros.apps.demo

benchmark: setup
	$(VPY) -m snake_shape_ros.apps.benchmark --trials 500 --seed 0 --jobs 2 --out results/benchmark.json

# The robustness matrix: the nodes under ideal, hardware and harsher conditions.
robustness: setup
	$(VPY) -m snake_shape_ros.apps.robustness --jobs 2 --out results/robustness.json

# The results page doc/results.md and the README's headline table, written from the artifacts in
# doc/results/ as doc/results/manifest.yaml lists them (REPORT_ARGS=--check: write nothing, fail
# when either would change).
report: setup
	$(VPY) -m snake_shape_ros.tools.report $(REPORT_ARGS)

clean:
	rm -rf $(VENV) build install log results
