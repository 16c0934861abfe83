# One gate for the README, pre-commit and CI: `make check` sets up and runs every check.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
PATHS  := rfvol service tests bench meshes

.PHONY: setup check lint test test-all test-postgresql demo serve

setup:
	bash .ci/setup

lint: setup
	$(BIN)/ruff check $(PATHS)
	$(BIN)/ruff format --check $(PATHS)
	$(BIN)/mypy

# the fast loop: everything but the end-to-end runs on OMPL.app's scenes (marked slow)
test: setup
	$(BIN)/python -m pytest -q -m "not slow"

test-all: setup
	$(BIN)/python -m pytest -q

# the service's tests again with PostgreSQL as their store (a throw-away server, a fresh database per test)
test-postgresql: setup
	RFVOL_TEST_DATABASE=postgresql $(BIN)/python -m pytest -q -m "not slow" tests/service

# what CI runs (.ci/run): the lint and every test, slow ones included, and the service's on PostgreSQL too
check: lint test-all test-postgresql

demo: setup
	$(BIN)/rfvol demo

serve: setup
	$(BIN)/rfvol-service
