# The two set-up commands of the README: `make serve` (the dashboard on the simulator) and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
ARGS ?=
# Model files: the user cache (filled by `usvdash models fetch`), or the team's shared copy when present.
SHARED_MODELS := $(wildcard $(abspath ..)/shared/models)
export USVDASH_MODEL_DIR ?= $(SHARED_MODELS)

.PHONY: serve test install install-dev browser clean

$(BIN)/activate:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

install: $(BIN)/activate
	$(BIN)/pip install -q -e .

install-dev: $(BIN)/activate
	$(BIN)/pip install -q -e '.[dev]'

# Debian's chromium for the browser tests (Playwright drives it; no browser download).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium fonts-dejavu-core; }

serve: install
	$(BIN)/usvdash models fetch || echo "usvdash: could not fetch model files; trackers that need them are off"
	$(BIN)/usvdash serve $(ARGS)

test: install-dev browser
	$(BIN)/python -m pytest -q $(ARGS)

clean:
	rm -rf $(VENV) .pytest_cache
