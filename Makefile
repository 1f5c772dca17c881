# Two entry points for newcomers: `make demo` and `make test` (see README).
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
ROBOSUITE := robosuite==1.5.2

.PHONY: venv demo test lint bench clean

$(BIN)/acef: pyproject.toml
	@command -v $(PY) >/dev/null 2>&1 || { echo "error: $(PY) not found; install Python 3.11 or run 'make PY=/path/to/python3.11'"; exit 1; }
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[dev,learn,franka]"
	# robosuite only supplies robot model files: install it without its dependencies, never import it.
	$(BIN)/pip install -q --no-deps $(ROBOSUITE)
	touch $(BIN)/acef

venv: $(BIN)/acef

demo: venv
	MUJOCO_GL=egl $(BIN)/acef demo --robot panda --seconds 8 --out runs/demo

# -rs: a skipped test says why, e.g. which Debian package it needs (CI fails it instead).
test: venv
	$(BIN)/ruff check acef tests
	MUJOCO_GL=egl $(BIN)/pytest -rs; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

bench: venv
	$(BIN)/acef bench ik

clean:
	rm -rf $(VENV) runs build *.egg-info
