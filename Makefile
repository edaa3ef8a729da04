# Two commands do all set-up: `make demo` and `make test`. Both create .venv when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint venv clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,cluster]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/capture run --out runs/demo

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports --no-cache

# The unit tests are CPU-bound and independent: two workers. So are the lockstep multi-process runs (one seed,
# one report, however loaded the machine): two workers. The `alone` ones run one at a time, since they measure
# wall-clock time, time signals or flood the machine and must not share the two cores with other tests.
test: lint
	$(BIN)/python -m pytest -q -m "not slow" -n 2
	$(BIN)/python -m pytest -q -m "slow and not alone" -n 2
	$(BIN)/python -m pytest -q -m "slow and alone"

clean:
	rm -rf runs .pytest_cache
