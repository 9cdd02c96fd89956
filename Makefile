# The two set-up commands of the README: `make serve` (the dashboard on the simulator) and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
ARGS ?=
# What an install depends on: a change here (or a removed venv) reinstalls; code edits do not need
# it (the install is editable). The stamps live in the venv, so `make clean` resets them.
INSTALL_DEPS := pyproject.toml $(wildcard usvdash/models/*)
# Every model file ships in the package: `make serve` and `make test` need no download. Files are looked
# for as `usvdash serve` does (docs/trackers.md): $USVDASH_MODEL_DIR if set, the user cache, the package.
# The tests that need what cannot ship with the project (`make test-shared`): real sequences
# (OTB-layout folders in $USVDASH_SEQUENCES_DIR, default ../shared/data/sequences) and ArduPilot Rover
# SITL ($USVDASH_SITL_DIR, default ../shared/sitl). `make test` runs them too when those are found;
# `make test-shared` fails (not skips) when they are missing.
# setuptools' note on every editable install ("Editable installation. Please be careful...") is
# information, not a problem; it is silenced so that a warning that matters stands out.
PIP_ENV := PYTHONWARNINGS="ignore:Editable installation"

.PHONY: serve test test-shared coverage install install-dev browser foxglove-check smoke clean

$(BIN)/activate:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed: $(INSTALL_DEPS) | $(BIN)/activate
	$(PIP_ENV) $(BIN)/pip install -q -e .
	touch $@

# torch pinned first (the CPU build CI and the dev machines have), then the dev and train extras (usvdash train).
$(VENV)/.installed-dev: $(INSTALL_DEPS) | $(BIN)/activate
	$(BIN)/pip install -q torch==2.13.0
	$(PIP_ENV) $(BIN)/pip install -q -e '.[dev,train]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed

install-dev: $(VENV)/.installed-dev foxglove-check

# Foxglove's own readers (npm, versions pinned by tools/foxglove-check/package-lock.json) for the
# recording tests (tests/integration/test_foxglove_check.py): installed here, since the tests run with
# no network. Without npm the tests skip and say so.
FOXGLOVE_CHECK := tools/foxglove-check
$(FOXGLOVE_CHECK)/node_modules/.package-lock.json: $(FOXGLOVE_CHECK)/package-lock.json
	@if command -v npm >/dev/null 2>&1; then cd $(FOXGLOVE_CHECK) && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error; \
	else echo "foxglove-check: npm not found (apt-get install nodejs npm); the Foxglove reader tests will skip"; fi

foxglove-check: $(FOXGLOVE_CHECK)/node_modules/.package-lock.json

# Debian's chromium for the browser tests (Playwright drives it; no browser download).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium fonts-dejavu-core; }

serve: install
	$(BIN)/usvdash serve $(ARGS)

test: install-dev browser
	$(BIN)/python -m pytest -q --durations=20 $(ARGS)

# Only the tests on real water (UAV123 / OTB sequences) and against ArduPilot's own firmware (SITL).
test-shared: install-dev
	USVDASH_REQUIRE_SHARED=1 $(BIN)/python -m pytest -q -m "real_sequences or sitl" $(ARGS)

# The suite (without the shared-file tests) under coverage.py: the lines of usvdash/ it runs, the
# servers and loop processes it starts included; fails under [tool.coverage.report] fail_under.
coverage: install-dev browser
	rm -rf .coverage-data && mkdir -p .coverage-data
	$(BIN)/python -m coverage run -m pytest -q -p no:cacheprovider -m "not real_sequences and not sitl" $(ARGS)
	$(BIN)/python -m coverage combine -q
	$(BIN)/python -m coverage report --sort=cover > .coverage-data/report.txt; status=$$?; tail -40 .coverage-data/report.txt; exit $$status

# The README's first command on a fresh venv with only the base install (what CI runs first).
smoke:
	bash .ci/smoke

clean:
	rm -rf $(VENV) .pytest_cache .coverage-data
