# The two commands of the README: `make demo` (install, run a real scenario) and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN = $(VENV)/bin

.PHONY: install demo test test-all bench fmu

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	@command -v cmake >/dev/null && command -v cc >/dev/null || \
		{ echo "cmake and a C compiler are needed: apt-get install cmake gcc" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

fmu: install
	$(BIN)/frobot plant build

demo: install
	$(BIN)/frobot run scenarios/land/constant_swing.yaml --out results/constant_swing

test: install
	$(BIN)/pytest

test-all: install
	$(BIN)/pytest -m ''

bench: install
	$(BIN)/frobot bench
