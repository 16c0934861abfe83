# One gate for the README, pre-commit and CI: `make check` sets up and runs every check.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: setup check lint test demo serve

setup:
	bash .ci/setup

lint: setup
	$(BIN)/ruff check rfvol service tests bench meshes
	$(BIN)/mypy

test: setup
	$(BIN)/python -m pytest -q

check: lint test

demo: setup
	$(BIN)/rfvol demo

serve: setup
	$(BIN)/rfvol-service
