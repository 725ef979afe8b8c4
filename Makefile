# Two commands for a new user: `make run` and `make test`. Both create .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: run test install install-test browser services bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(TEST_STAMP): pyproject.toml $(STAMP)
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

install: $(STAMP)
install-test: $(TEST_STAMP)

# Debian's Chromium for the browser tests (a test tool's own browser download does not work offline).
# A user without it gets the browser tests skipped, with the reason; under CI (CI set, e.g. CI=true) a missing
# browser fails here and in the tests, so a green CI always means the browser tests ran.
CI_STRICT := $(filter-out false False FALSE 0 no,$(CI))
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } \
	      || { echo "could not install chromium"; [ -z "$(CI_STRICT)" ] || exit 1; echo "the browser tests will be skipped"; }; \
	  else echo "chromium is missing: sudo apt-get install chromium"; [ -z "$(CI_STRICT)" ] || exit 1; \
	    echo "the browser tests will be skipped"; fi; }

# Debian's PostgreSQL and Redis for the tests that run against real servers (tests/servers.py starts a
# throw-away PostgreSQL cluster and redis-server in a temporary folder; nothing system-wide is started).
# initdb lives in /usr/lib/postgresql/<version>/bin, not on PATH. Both are installed in one apt-get. A user
# without them gets those tests skipped, with the reason; under CI a missing one fails here and in the tests.
services:
	@if ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 && command -v redis-server >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ]; then \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql redis-server >/dev/null; } \
	    || { echo "could not install postgresql and redis-server"; [ -z "$(CI_STRICT)" ] || exit 1; \
	         echo "the PostgreSQL and Redis tests will be skipped"; }; \
	else echo "postgresql or redis-server is missing: sudo apt-get install postgresql redis-server"; \
	  [ -z "$(CI_STRICT)" ] || exit 1; echo "the PostgreSQL and Redis tests will be skipped"; fi

run: $(STAMP)
	$(BIN)/vdlab demo
	$(BIN)/vdlab serve --host 127.0.0.1 --port 8000

test: $(TEST_STAMP) browser services
	$(BIN)/python -m pytest

# The benchmarks drive the app through Starlette's TestClient, which needs httpx2 (a test extra);
# bench_queue and bench_experiments start throw-away PostgreSQL and Redis servers (make services).
bench: $(TEST_STAMP) services
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
