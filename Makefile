# The two commands of the README: `make run` and `make test`. Each creates .venv
# with the project and its dependencies when it is missing or out of date.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run solve-example test bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

# numba's on-disk cache misses changes in another file a kernel calls: drop the caches of the modules whose
# source, or the source of a module they import, changed (tools/numba_cache.py)
NUMBA_STAMP := $(VENV)/.numba-sources
$(NUMBA_STAMP): $(shell find steering maps planner -name '*.py' 2>/dev/null) tools/numba_cache.py | $(STAMP)
	$(PY) tools/numba_cache.py $(NUMBA_STAMP).json
	touch $(NUMBA_STAMP)

# the main job: the planning service, with the example lot the project ships already stored (make run PORT=8080)
PORT ?= 8000
run: $(STAMP) $(NUMBA_STAMP)
	$(VENV)/bin/wheelplan serve --example examples/parking_lot.yaml --port $(PORT)

# the command line on the same lot: the problem of make run's curl line, with its planner (the default) and limit
# (writes plan.json and plan.png)
solve-example: $(STAMP) $(NUMBA_STAMP)
	$(VENV)/bin/wheelplan solve examples/parking_lot.yaml --robot reeds-shepp --turning-radius 2.5 \
		--footprint box:3.6x1.6,0.7 --start 1.8,8.0,0 --goal 15.85,1.5,90 --degrees \
		--time-limit 2 --out plan.json --picture plan.png

test: $(STAMP) $(NUMBA_STAMP)
	$(PY) -m pytest -q

bench: $(STAMP) $(NUMBA_STAMP)
	$(PY) bench/steering.py

clean:
	rm -rf $(VENV) build *.egg-info
