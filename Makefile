# Two commands do all the set-up on a fresh machine with only Python: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/skilllang run skills/screw.skill --record runs/screw.rrd

test: $(STAMP)
	$(BIN)/ruff check skilllang tests benchmarks
	$(BIN)/pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_controller.py
	$(BIN)/python benchmarks/bench_cell.py
	$(BIN)/python benchmarks/bench_run.py

clean:
	rm -rf $(VENV) build dist runs
