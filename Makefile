# The two quick-start commands: `make demo` and `make test`. Each creates or updates .venv itself,
# with exactly the tested set of constraints.txt (refresh it with `make lock`).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := constraints.txt

.PHONY: demo test test-latest test-oldest lock bench clean

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -c $(LOCK) pip
	$(BIN)/python -m pip install -q -c $(LOCK) -e '.[dev]'
	$(BIN)/rerun analytics disable >/dev/null 2>&1 || true
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/axlebox demo --out demo-output

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/pytest -n 2 -q

# The suite on the newest releases pyproject.toml allows (a venv of its own); names what moved.
test-latest:
	PYTHON=$(PYTHON) .ci/versions latest

# The suite on the lowest versions pyproject.toml allows (constraints-oldest.txt).
test-oldest:
	PYTHON=$(PYTHON) .ci/versions oldest

# Rewrite constraints.txt from a fresh venv of the newest allowed releases; then run `make test`.
lock:
	PYTHON=$(PYTHON) .ci/versions lock

bench: $(STAMP)
	for b in sim ingest sysid invert reconstruct viz batch; do \
		$(BIN)/python -m bench.bench_$$b || exit 1; \
	done

clean:
	rm -rf $(VENV) .venv-latest .venv-oldest .venv-lock demo-output .pytest_cache .mypy_cache .ruff_cache
