# The two commands of the README: `make demo` (install, run a real scenario) and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN = $(VENV)/bin

.PHONY: install demo lint test test-all bench fmu

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml setup.py controllers/_codec.c  # (the C codec is built at the install)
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

# ruff over the whole tree; mypy on the SDK, the protocol and the bridge, through links that give
# the folders their installed names (frobot.bridge, ...; pyproject.toml's mypy_path)
MYPY_LINKS = .venv/mypy-path/frobot

lint: install
	@mkdir -p $(MYPY_LINKS) && touch $(MYPY_LINKS)/__init__.py
	@for d in bridge controllers plant bench; do ln -sfn "$(CURDIR)/$$d" $(MYPY_LINKS)/$$d; done
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy -p frobot.bridge -m frobot.controllers.sdk -m frobot.controllers.protocol

test: lint
	$(BIN)/pytest

test-all: install
	$(BIN)/pytest -m ''

bench: install
	$(BIN)/frobot bench
