# The same checks as `make check` (the Makefile is the one place they are written):
#   pre-commit install --hook-type pre-commit --hook-type pre-push
# runs the lint (ruff check, ruff format --check, mypy) before each commit and every test before a push.
repos:
  - repo: local
    hooks:
      - id: lint
        name: make lint (ruff check, ruff format --check, mypy)
        entry: make lint
        language: system
        pass_filenames: false
        always_run: true
        stages: [pre-commit]
      - id: check
        name: make check (the lint and every test, as CI)
        entry: make check
        language: system
        pass_filenames: false
        always_run: true
        stages: [pre-push]
