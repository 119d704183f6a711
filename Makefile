# ONI Lab: `make run` (backend + dashboard on SQLite) and `make test` (the whole suite).
# Both install what is missing first and are safe to run again.

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
FRONTEND_SRC := $(shell find frontend/src frontend/index.html frontend/vite.config.ts frontend/tsconfig.json -type f 2>/dev/null)

export OMP_NUM_THREADS ?= 1

.PHONY: run test install lint format clean

run: install
	$(BIN)/oni serve

test: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	cd frontend && npm test
	$(BIN)/python -m pytest

install: $(VENV)/.installed frontend/dist/index.html

# pyproject.toml pins every version; the venv is rebuilt in place when it changes.
$(VENV)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

frontend/node_modules/.package-lock.json: frontend/package-lock.json
	cd frontend && npm ci --no-audit --no-fund
	touch $@

frontend/dist/index.html: frontend/node_modules/.package-lock.json $(FRONTEND_SRC)
	cd frontend && npm run build

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: install
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) frontend/node_modules frontend/dist
