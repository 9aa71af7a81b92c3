# Both targets work as the first command on a fresh machine: they create .venv with the
# python3 on PATH and install the project (editable, with its test and fast extras) when needed.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEMO_IMU := flight_logs/broad/21_undisturbed_fast_combined.imu.csv.gz
DEMO_REF := flight_logs/broad/21_undisturbed_fast_combined.reference.csv.gz

.PHONY: demo test bench bench-sim lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,fast]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/gyrovert replay $(DEMO_IMU) -o demo_estimate.csv --reference $(DEMO_REF)

# The suite runs on the compiled kernel (numba, the fast extra); the BROAD and paper tests run again on
# the pure-Python kernel, which must give the same numbers.
test: $(STAMP)
	$(PY) -m pytest -q
	GYROVERT_PURE_PYTHON=1 $(PY) -m pytest -q tests/test_broad.py tests/test_theory.py

bench: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,bench,fast]'
	$(PY) benchmarks/broad.py
	$(PY) benchmarks/speed.py

bench-sim: $(STAMP)
	$(PY) benchmarks/sim_suite.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) demo_estimate.csv .pytest_cache
