# Two entry points that do all the set-up on a fresh machine (Python 3.11 + make):
#   make demo   - build the virtual environment, run the main example headless
#   make test   - build the virtual environment, run the whole test suite
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: demo test paper bench lint api clean franka-sim

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,viz,plots]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python examples/panda_admittance.py $(ARGS)

paper: $(STAMP)
	$(BIN)/python examples/paper_2dof.py $(ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest $(ARGS)

# a simulated FR3 (franky-sim) on 127.0.0.1 for sensorless-admittance franka; Ctrl-C stops it
franka-sim: $(STAMP)
	@$(BIN)/python -c "import franky_sim, pathlib; print('its URDF:', pathlib.Path(franky_sim.__file__).parent / 'assets' / 'fr3.urdf')"
	$(BIN)/python -m sensorless_admittance.hardware.franka_sim $(ARGS)

bench: $(STAMP)
	$(BIN)/python benchmarks/step_time.py $(ARGS)

lint: $(STAMP)
	$(BIN)/ruff check src tests examples benchmarks docs
	$(BIN)/ruff format --check src tests examples benchmarks docs

api: $(STAMP)
	$(BIN)/python docs/make_api.py

clean:
	rm -rf $(VENV) out
