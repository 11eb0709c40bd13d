# crowdscan — every target creates/refreshes .venv itself.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test fuzz bench lint venv clean browser

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	@echo "installing crowdscan into $(VENV)" >&2
	@$(BIN)/python -m pip install -q --upgrade pip >&2
	@$(BIN)/python -m pip install -q -e ".[dev,batch,parquet,live]" >&2
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/crowdscan demo --out demo_out

test: $(STAMP) browser
	$(BIN)/python -m pytest

# The fuzz tests of `make test` (a few hundred examples, derandomised) 20 times over,
# randomised: damaged bags and hostile LaserScan fields (tests/robustness/test_fuzz.py)
fuzz: $(STAMP)
	CROWDSCAN_FUZZ=$${CROWDSCAN_FUZZ:-20} $(BIN)/python -m pytest tests/robustness/test_fuzz.py

# The report test renders report.html in headless Chromium; install Debian's
# chromium only when it is absent and we may (root); otherwise that test skips.
browser:
	@command -v chromium >/dev/null 2>&1 || [ "$$(id -u)" != 0 ] || \
	  { (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) \
	    >/dev/null 2>&1 || echo "chromium could not be installed: the report render test will skip"; }

# stdout carries only the JSON report (progress goes to stderr)
bench: $(STAMP)
	@$(BIN)/python benchmarks/run_all.py

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) demo_out .pytest_cache .mypy_cache .ruff_cache
