# Two commands a newcomer needs: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DATA ?= ../shared/data
OUT ?= demo-output
# Extras to install: .ci/run adds the optional back ends so their tests run.
EXTRAS ?= test

.PHONY: demo test lint bench clean docs check-report readme numbers

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml Makefile
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/condyle demo --data $(DATA) -o $(OUT)

# The type check (mypy, configured in pyproject.toml) runs before the tests. The suite runs
# in TEST_WORKERS processes (pytest-xdist, the test extra; the machines have two cores);
# TEST_WORKERS=0 runs it in this one.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(BIN)/python -m ruff check src tests benchmarks
	$(BIN)/python -m mypy
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

lint: $(STAMP)
	$(BIN)/python -m ruff check src tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/fk.py
	$(BIN)/python benchmarks/ik.py
	$(BIN)/python benchmarks/fit_planar.py
	$(BIN)/python benchmarks/io_read.py
	$(BIN)/python benchmarks/io_c3d.py

# The documentation site, into docs/_build/html; any Sphinx warning fails the build. The page
# "the paper reproduced" is made from RESULTS: by default the results.json `make demo` wrote
# ($(OUT)/results.json, or $$CONDYLE_RESULTS), so `make docs` after `make demo` does not run
# the reproduction again (it says which it uses); `make docs RESULTS=` makes the build run its
# own, kept until condyle's sources change. Every page is read afresh (-E): the CLI page
# follows the parser, and no warning hides in a cache. The pages are read and written in a
# process per core (-j auto: every extension the site uses is parallel-safe).
DOCS_STAMP := $(VENV)/.docs-installed
RESULTS ?= $(or $(CONDYLE_RESULTS),$(wildcard $(OUT)/results.json))

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS),docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	@if [ -n "$(RESULTS)" ]; then \
	  echo "docs: the reproduced page from $(RESULTS) (make demo's results; make docs RESULTS= runs a new reproduction)"; \
	else \
	  echo "docs: no $(OUT)/results.json (make demo writes it): the build runs its own reproduction first"; \
	fi
	CONDYLE_RESULTS=$(RESULTS) CONDYLE_DATA=$(DATA) $(BIN)/python -m sphinx -E -j auto -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: open docs/_build/html/index.html"

# The HTML report in headless Chromium (Debian's package): every image loads, nothing overflows,
# and a full-page screenshot beside it. REPORT=path/report.html checks an existing one; without
# it, `condyle demo` writes one first.
REPORT ?= $(OUT)/report.html
CHROMIUM ?= chromium

check-report: $(STAMP)
	@test -f $(REPORT) || $(BIN)/condyle demo --data $(DATA) -o $(dir $(REPORT))
	$(BIN)/python docs/check_report.py $(REPORT) --chromium $(CHROMIUM)

# The numbers the README and the guides quote, and the README's picture (docs/render_numbers.py).
# `make readme` renders them from the runs committed in docs/numbers/; `make numbers` records new
# runs first (the reproduction on $(DATA), then every benchmark).
readme: $(STAMP)
	$(BIN)/python docs/render_numbers.py render

# The benchmarks' peer libraries (roboticstoolbox-python, ezc3d): the `bench` extra.
BENCH_STAMP := $(VENV)/.bench-installed

$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS),bench]"
	touch $(BENCH_STAMP)

numbers: $(BENCH_STAMP)
	$(BIN)/python docs/render_numbers.py refresh --data $(DATA)

clean:
	rm -rf $(VENV) $(OUT) build src/*.egg-info docs/_build docs/_generated .mypy_cache
	# numba's on-disk caches (keyed on each kernel's source hash, so never stale) and their compile locks: removed to free space
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete -o -name '*.nbi.lock' -delete
