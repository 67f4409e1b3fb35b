# tcement: the two commands of the README (`make demo`, `make test`) do every set-up step on a
# fresh Debian machine: the virtual environment, the package, Mesa's Vulkan (lavapipe) for
# offscreen rendering when no Vulkan loader is present, and a virtual X server (xvfb, xauth,
# xdotool) so the tests run `tcement view`'s window for real on a machine without a display, and the
# openssl command (the README's TLS cluster recipe, which a test runs).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tcement-installed
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test bench mutants vulkan display openssl venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,export]'
	touch $(STAMP)

# Install lavapipe (Mesa's CPU Vulkan) when the Vulkan loader or a driver is missing. A failure here
# is not fatal: runs still simulate and write metrics, and say how to get rendering.
vulkan:
	@if ldconfig -p | grep -q 'libvulkan.so.1' && ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1; then \
	  echo "vulkan: loader and driver present"; \
	else \
	  echo "vulkan: installing mesa-vulkan-drivers libvulkan1"; \
	  ( $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq \
	      mesa-vulkan-drivers libvulkan1 >/dev/null ) \
	  || echo "vulkan: could not install Mesa Vulkan; rendering will be skipped"; \
	fi

# Install a virtual X server (Xvfb, and xauth that xvfb-run needs) and xdotool (the viewer tests
# send it key presses) when missing. Not fatal either: without them the viewer tests are skipped
# with the reason, and `tcement view` needs a real display anyway.
display:
	@if command -v Xvfb >/dev/null && command -v xauth >/dev/null && command -v xdotool >/dev/null; then \
	  echo "display: Xvfb, xauth and xdotool present"; \
	else \
	  echo "display: installing xvfb xauth xdotool"; \
	  ( $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq \
	      xvfb xauth xdotool >/dev/null ) \
	  || echo "display: could not install xvfb/xauth/xdotool; the viewer tests will be skipped"; \
	fi

# The openssl command: the README's cluster recipe makes certificates with it, and its test runs that
# recipe. Debian has it with ca-certificates; minimal images may not.
openssl:
	@if command -v openssl >/dev/null 2>&1; then \
	  echo "openssl: present"; \
	else \
	  echo "openssl: installing openssl"; \
	  ( $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq openssl >/dev/null ) \
	  || echo "openssl: could not install it; the test of the README's TLS recipe will fail"; \
	fi

# Renders the paper's medium-cement column (fig. 7) to renders/column_breaks_in_three/:
# frames/, column_breaks_in_three.mp4, metrics.csv, summary.json, breaks.csv, plots/. --force:
# the demo re-renders its own folder on every call. Sampled at 100 fps and played at 25: the
# 0.9 s of the fracture last 3.6 s of video (4 times slower).
demo: $(STAMP) vulkan
	$(VENV)/bin/tcement run configs/column_breaks_in_three.yaml --force --set output.fps=100 --set output.playback_fps=25

test: $(STAMP) vulkan display openssl
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -n 2 --dist loadfile

bench: $(STAMP)
	$(PY) -m tcement.bench

# Deliberate bugs applied one at a time to a copy of the tree, each run against the test that must
# catch it (tests/mutants.py; not part of `make test`). MUTANTS="name ..." runs some of them.
mutants: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) tests/mutants.py $(MUTANTS)

clean:
	rm -rf $(VENV) build *.egg-info
