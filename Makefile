# ShaDDR Studio set-up. Two commands do everything on a fresh machine:
#   make run    install the Python packages into .venv and start the app
#   make test   also install the virtual screen (Xvfb + Mesa), then run the whole test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Debian packages for a real window under Xvfb with Mesa's software OpenGL (llvmpipe).
SYSTEM_PACKAGES := xvfb xauth xdotool x11-utils libgl1 libgl1-mesa-dri libglx-mesa0 libegl1 \
	libegl-mesa0 libgbm1 libx11-6 libxrandr2 libxinerama1 libxcursor1 libxi6 libxxf86vm1 \
	imagemagick
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: run test install install-test system-packages lint

run: install
	$(BIN)/shaddr-gui --category building

test: install-test system-packages
	$(BIN)/ruff check app shaddr_core tests
	xvfb-run -a -s "-screen 0 1920x1200x24" $(BIN)/python -m pytest -q

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# torch is pinned in pyproject.toml (torch==2.13.0, the CPU build these machines carry).
$(VENV)/.installed: pyproject.toml | $(VENV)/bin/python
	$(BIN)/pip install -q -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(VENV)/bin/python
	$(BIN)/pip install -q -e '.[test]'
	touch $@ $(VENV)/.installed

system-packages:
	@missing=$$(for p in $(SYSTEM_PACKAGES); do \
		dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		echo "installing Debian packages: $$missing"; \
		$(SUDO) apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $$missing; \
	fi

lint: install-test
	$(BIN)/ruff check app shaddr_core tests
