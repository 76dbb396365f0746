# footms: set-up, main job, tests. `make demo` on a fresh machine installs and runs.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
FOOTMS := $(VENV)/bin/footms
OUT    ?= out

.PHONY: install demo test bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(VENV)/.installed

# The main job on the embedded generic model (no ../shared needed).
demo: install
	$(FOOTMS) model info gait2392
	$(FOOTMS) moment-arms gait2392 --coordinate ankle_angle_r --out $(OUT)/gait2392
	$(FOOTMS) moment-arms gait2392 --coordinate subtalar_angle_r --out $(OUT)/gait2392
	@echo "results in $(OUT)/gait2392"

test: install
	$(PY) -m pytest -q

bench: install
	$(PY) benchmarks/moment_arms.py

clean:
	rm -rf $(OUT)
