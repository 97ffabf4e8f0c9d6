# gear_twin: `make demo` runs the live graph on the default FZG scenario, `make test` runs the suite.
# Both bootstrap .venv/ from PyPI (pinned in requirements.txt) when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PKGS := src/gear_msgs_py src/gear_twin_sim src/gear_encoders src/gear_diagnostics \
	src/gear_twin_bringup src/gear_twin_validation
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: demo test lint bench venv clean

venv: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation $(foreach p,$(PKGS),-e $(p))
	$(BIN)/python tools/ament_register.py $(VENV)
	$(BIN)/python -m gear_twin_bringup.warmup   # compile the numba kernels once, now
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m gear_twin_bringup.demo

# two pytest-xdist workers, one per core: the DDS tests take a domain per worker (tests/dds_domains.py)
test: $(STAMP)
	$(BIN)/python -m ruff check src tests benchmarks
	$(BIN)/python -m pytest -n 2

lint: $(STAMP)
	$(BIN)/python -m ruff check src tests benchmarks

bench: $(STAMP)
	for b in benchmarks/*.py; do echo "== $$b"; $(BIN)/python $$b; done

clean:
	rm -rf $(VENV) build install log
