# The two commands a new user needs: `make demo` and `make test`.
# Both create .venv and install what they need on first use.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
ARGS   ?=

.PHONY: demo test lint bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

## demo: the simulated fleet, end to end (Ctrl-C to stop; ARGS=--headless-for=30s to bound it)
demo: $(VENV)/.installed
	$(VENV)/bin/wingman demo $(ARGS)

## lint: ruff (rules and formatting), then mypy (strict on shared/; pyproject.toml)
lint: $(VENV)/.installed
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

## test: lint, then every test, two at a time (the live page's tests need chromium:
## installed with apt when missing and run as root; otherwise they fail saying so)
test: lint
	@command -v chromium >/dev/null || [ "$$(id -u)" != 0 ] || \
		{ apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } || \
		echo "make test: chromium could not be installed; the live page's tests will fail"
	$(PY) -m pytest -n 2 --dist loadgroup -q $(ARGS)

## bench: every benchmark; results go to docs/benchmarks.md
bench: $(VENV)/.installed
	$(PY) -m bench $(ARGS)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache .hypothesis
