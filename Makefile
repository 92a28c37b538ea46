# laseralign — build, run and test. Only python3 and make are needed on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test lint bench lock clean browser-deps compose-deps db-deps openapi

$(STAMP): requirements.lock pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.lock
	$(BIN)/python -m pip install -q --no-deps -e .
	touch $(STAMP)

## setup: create .venv and install exactly what requirements.lock pins (idempotent)
setup: $(STAMP)

## run: start the service on the embedded default (simulated transmitter, SQLite file)
run: setup
	$(BIN)/laseralign serve

## lint: ruff and the import-linter layer contracts of STYLE.md
lint: setup
	$(BIN)/ruff check .
	$(BIN)/lint-imports

## browser-deps: Debian's chromium for the Playwright browser tests (no browser download; we run as root)
browser-deps:
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)

## compose-deps: a client that can validate docker-compose.yml (no Docker engine is needed)
compose-deps:
	docker compose version >/dev/null 2>&1 || command -v docker-compose >/dev/null || \
		(apt-get update && apt-get install -y docker-compose)

## db-deps: Debian's PostgreSQL server, for the storage test on PostgreSQL (started by the test itself)
db-deps:
	ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || (apt-get update && apt-get install -y postgresql)

## trace-deps: Debian's strace, for the durability test (each point commit fsynced)
trace-deps:
	command -v strace >/dev/null || (apt-get update && apt-get install -y strace)

## test: lint, then the whole test suite on TEST_WORKERS processes (pytest-xdist; a file stays on one worker)
TEST_WORKERS ?= 2
test: lint browser-deps compose-deps db-deps trace-deps
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile

## openapi: export the service's OpenAPI document into api_schema/
openapi: setup
	$(BIN)/laseralign openapi

## bench: every speed benchmark, each against a baseline measured in the same run
bench: setup
	$(BIN)/laseralign bench sim
	$(BIN)/laseralign bench controllers --quick
	$(BIN)/laseralign bench localize --distance-m 40 --prior grid --trials 50
	$(BIN)/laseralign bench api

## lock: re-resolve requirements.lock from pyproject.toml (needs uv)
lock:
	uv pip compile pyproject.toml --extra dev -o requirements.lock --python-version 3.11

clean:
	rm -rf $(VENV) .pytest_cache
