# Two commands for a fresh machine: `make run` (the main job) and `make test`; `make docs`
# regenerates the generated pages and builds the documentation site into site/.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test docs docs-deps bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/trajtrack compare --seed-start 1000 --out runs/compare

test: $(STAMP)  # in parallel, a worker per core (pytest-xdist); a plain `pytest` runs serially
	$(PY) -m pytest -n auto --dist worksteal

DOCS_STAMP := $(VENV)/.docs-stamp
$(DOCS_STAMP): pyproject.toml | $(STAMP)
	$(PY) -m pip install -q -e ".[docs]"
	touch $(DOCS_STAMP)

docs-deps: $(DOCS_STAMP)

docs: $(DOCS_STAMP)  # the options and results pages from the code and benchmarks/results, then the site
	$(PY) docs/gen_options.py
	$(PY) docs/gen_results.py
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict -d site

bench: $(STAMP)  # writes the results files the README cites
	$(PY) benchmarks/bench_cec.py --out benchmarks/results/cec.md
	$(PY) benchmarks/bench_gpi.py --out benchmarks/results/gpi.md
	cd benchmarks && ../$(PY) bench_gpi_speed.py --out results/gpi_speed.md
	$(PY) benchmarks/bench_ray.py --out benchmarks/results/ray.md
	$(PY) benchmarks/bench_suite.py --out results/suite.md
	$(PY) benchmarks/bench_startup.py --out results/startup.md
	$(PY) benchmarks/bench_tests.py --out results/tests.md
	$(PY) benchmarks/bench_lookahead.py --out benchmarks/results/lookahead.md
	$(PY) benchmarks/bench_hybrid.py --scenarios default circle waypoints cluttered figure8_discs  # resumable
	$(PY) benchmarks/bench_hybrid.py --scenarios course2026 --seeds 50 --safety-seeds 0 --out benchmarks/results/hybrid_course2026.md
	$(PY) benchmarks/hybrid_study.py --out benchmarks/results/hybrid_risk.md  # tuning seeds 0-99
	$(PY) benchmarks/hybrid_study.py --option horizon --values 3 4 5 6 7 --out benchmarks/results/hybrid_horizon.md
	$(PY) benchmarks/hybrid_study.py --option slack_weight --values 1e4 3e4 1e5 3e5 --out benchmarks/results/hybrid_slack.md
	$(PY) benchmarks/hybrid_study.py --option value_weight --values 0.5 1 2 4 --out benchmarks/results/hybrid_value_weight.md
	$(PY) benchmarks/hybrid_study.py --option Q_scale --values 1 2 4 8 16 32 --out benchmarks/results/hybrid_q.md
	$(PY) benchmarks/hybrid_study.py --option cec_weights_T --values 3 5 7 --out benchmarks/results/hybrid_cec_weights.md
	$(PY) benchmarks/profile_hybrid.py --out benchmarks/results/hybrid_profile.md
	sh benchmarks/run_safety.sh  # long (about an hour on 2 cores); resumable, writes benchmarks/results/safety.md

clean:
	rm -rf $(VENV) runs .pytest_cache site
