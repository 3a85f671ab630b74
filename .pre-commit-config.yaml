# pre-commit install   (then these run on every commit; `pre-commit run --all-files` runs them all)
# The hooks use the tools of the development environment (pip install -e ".[dev]"), so that
# the versions match those CI runs.
repos:
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v5.0.0
    hooks:
      - id: trailing-whitespace
      - id: end-of-file-fixer
      - id: check-toml
      - id: check-yaml
      - id: check-added-large-files
        args: ["--maxkb=3000"]   # bundled data stays small (the demo recording is the largest file)
      - id: check-merge-conflict
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (public API)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
