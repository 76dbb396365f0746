# footms: set-up, main job, tests. `make demo` on a fresh machine installs and runs.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
FOOTMS := $(VENV)/bin/footms
OUT    ?= out
STUDY  ?= configs/demo_study.yaml

.PHONY: install demo test bench clean cohort report real-feet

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
	$(FOOTMS) demo $(OUT)/demo
	$(FOOTMS) study $(OUT)/demo/study.yaml -q

test: install
	$(PY) -m pytest -q -n auto --dist loadfile

bench: install
	$(PY) benchmarks/moment_arms.py
	$(PY) benchmarks/wrapping.py
	$(PY) benchmarks/rajagopal_ik.py
	$(PY) benchmarks/ik_id.py
	$(PY) benchmarks/so.py
	$(PY) benchmarks/sensitivity.py
	$(PY) benchmarks/simulate.py
	$(PY) benchmarks/gm26_ik.py
	$(PY) benchmarks/commands.py
	$(PY) benchmarks/demo_study.py

# Every subject of $(STUDY) through file targets (one stamp per subject, in the generated
# derivatives/footms/<study>/subjects.mk): `make cohort STUDY=configs/study.yaml -j4` runs the
# subjects in parallel and reruns only those whose inputs or configs changed.
cohort: install
	@mk=$$($(FOOTMS) study $(STUDY) --makefile) && \
	  $(MAKE) --no-print-directory -f "$$mk" FOOTMS=$(abspath $(FOOTMS)) cohort

# Group statistics, figures and the HTML report of $(STUDY) (after the cohort has run).
report: cohort
	$(FOOTMS) study $(STUDY) --no-run

# The demo study's pipeline on three real feet of ../shared/data (sub-R, sub-L: opensim-models; sub-BP:
# BodyParts3D with tibia and fibula; in out/real-feet, see configs/real_feet_study.yaml;
# FOOTMS_SHARED_DATA=/path/to/shared/data if elsewhere).
real-feet: install
	$(FOOTMS) study configs/real_feet_study.yaml -q

clean:
	rm -rf $(OUT)
