# The two commands of the README: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= results

.PHONY: demo test venv lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip >/dev/null

$(VENV)/.demo-installed: $(BIN)/python pyproject.toml Makefile
	$(BIN)/python -m pip install -e '.[plots,progress,bench]'
	touch $@

$(VENV)/.test-installed: $(BIN)/python pyproject.toml Makefile
	$(BIN)/python -m pip install -e '.[plots,progress,test,dev,bench]'
	touch $@

demo: $(VENV)/.demo-installed
	OPENBLAS_NUM_THREADS=1 $(BIN)/adpkit reproduce --quick --force --engine processes --workers 2 --out $(OUT)
	@echo "Results: $(abspath $(OUT))/"
	@echo "Report:  $(abspath $(OUT))/report.html  (summary: $(abspath $(OUT))/summary.md)"

test: $(VENV)/.test-installed
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q

lint: $(VENV)/.test-installed
	$(BIN)/ruff check adpkit tests benchmarks examples
	$(BIN)/mypy adpkit

bench: $(VENV)/.test-installed  ## every benchmark table (bench extra is in the test install)
	for b in benchmarks/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) $(OUT) build dist *.egg-info
