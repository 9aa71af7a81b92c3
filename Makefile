# Both targets work as the first command on a fresh machine: they create .venv with the
# python3 on PATH and install the project (editable, with its test extras) when needed.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEMO_IMU := flight_logs/broad/21_undisturbed_fast_combined.imu.csv.gz
DEMO_REF := flight_logs/broad/21_undisturbed_fast_combined.reference.csv.gz

.PHONY: demo test bench bench-sim lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/gyrovert replay $(DEMO_IMU) -o demo_estimate.csv --reference $(DEMO_REF)

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,bench]'
	$(PY) benchmarks/broad.py

bench-sim: $(STAMP)
	$(PY) benchmarks/sim_suite.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) demo_estimate.csv .pytest_cache
