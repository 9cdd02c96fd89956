# The two set-up commands of the README: `make serve` (the dashboard on the simulator) and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
ARGS ?=
# What an install depends on: a change here (or a removed venv) reinstalls; code edits do not need
# it (the install is editable). The stamps live in the venv, so `make clean` resets them.
INSTALL_DEPS := pyproject.toml $(wildcard usvdash/models/*)
# The tests read every model file (NanoTrack v3 too) from the team's shared copy when it is there.
# `make serve` looks for model files exactly as `usvdash serve` does (docs/trackers.md): $USVDASH_MODEL_DIR
# if you set it, the user cache, then the files shipped in the package.
SHARED_MODELS := $(wildcard $(abspath ..)/shared/models)

.PHONY: serve test install install-dev browser smoke clean

$(BIN)/activate:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed: $(INSTALL_DEPS) | $(BIN)/activate
	$(BIN)/pip install -q -e .
	touch $@

# torch pinned first (the CPU build CI and the dev machines have), then the dev and train extras (usvdash train).
$(VENV)/.installed-dev: $(INSTALL_DEPS) | $(BIN)/activate
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev,train]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed

install-dev: $(VENV)/.installed-dev

# Debian's chromium for the browser tests (Playwright drives it; no browser download).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium fonts-dejavu-core; }

serve: install
	$(BIN)/usvdash models fetch || echo "usvdash: some model files could not be fetched (listed above); trackers that need them are off"
	$(BIN)/usvdash serve $(ARGS)

test: install-dev browser
	USVDASH_MODEL_DIR=$${USVDASH_MODEL_DIR:-$(SHARED_MODELS)} $(BIN)/python -m pytest -q $(ARGS)

# The README's first command on a fresh venv with only the base install (what CI runs first).
smoke:
	bash .ci/smoke

clean:
	rm -rf $(VENV) .pytest_cache
