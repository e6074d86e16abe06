# The two commands of the README: `make demo` and `make test`.
# Each creates .venv (if absent) and installs the package with what it needs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint format bench docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python examples/softhand_demo.py
	@echo
	@echo "The handmodel command is $(BIN)/handmodel. To call it as handmodel, put it on PATH:"
	@echo "  source $(BIN)/activate    (or: export PATH=\"\$$PWD/$(BIN):\$$PATH\")"

test: lint
	$(BIN)/python -m pytest -q

# ruff, then mypy on the package (settings in pyproject.toml, cache in .mypy_cache).
lint: $(STAMP)
	$(BIN)/python -m ruff check .
	$(BIN)/python -m ruff format --check .
	@echo "mypy handmodel (type check)"
	@$(BIN)/python -m mypy --cache-dir .mypy_cache handmodel || { \
	  echo "mypy: the type errors above fail the lint; fix the annotations" \
	  "(a '# type: ignore[code]' only with its code and the reason)" >&2; exit 1; }

format: $(STAMP)
	$(BIN)/python -m ruff format .
	$(BIN)/python -m ruff check --fix .

# The API reference from the docstrings, warnings as errors (build/docs/index.html).
$(VENV)/.docs-installed: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[docs]"
	touch $@

docs: $(VENV)/.docs-installed
	$(BIN)/python -m mkdocs build --strict --quiet
	@echo "API reference written to build/docs/index.html"

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache .mypy_cache
