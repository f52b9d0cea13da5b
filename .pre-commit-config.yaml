# pre-commit install  -- then ruff runs on every commit, as pyproject's [tool.ruff] says
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff
