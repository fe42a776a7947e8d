# losavoid: every target creates the virtual environment itself.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# test workers (pytest-xdist): one per core, at most 4 (make test TEST_JOBS=0 runs in one process)
TEST_JOBS ?= auto

.PHONY: demo test bench lint clean venv interop

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	$(BIN)/losavoid warm-cache
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/losavoid demo --out out

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -n $(TEST_JOBS) --maxprocesses 4 --dist loadgroup

bench: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python bench/run_all.py

# Foxglove's own JavaScript client (@foxglove/ws-protocol, from npm, in a scratch folder of its
# own) reads a thesis run's live view over foxglove.websocket.v1. Needs Node and npm; not in test.
INTEROP := .interop
interop: $(STAMP)
	rm -rf $(INTEROP) && mkdir -p $(INTEROP)
	echo '{"name": "losavoid-interop", "private": true}' > $(INTEROP)/package.json
	cd $(INTEROP) && npm install --no-audit --no-fund --loglevel=error @foxglove/ws-protocol ws protobufjs
	MPLBACKEND=Agg $(BIN)/python interop/run_interop.py $(INTEROP)

lint: $(STAMP)
	$(BIN)/ruff check src tests bench firmware interop
	$(BIN)/ruff format --check src tests bench firmware interop

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis $(INTEROP)
