# The two commands of the README: `make demo` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: demo test lint format bench fuzz screenshot venv clean native native-clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else "adaptive-autonomy needs Python 3.10 or newer; set PYTHON=python3.x")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,sim,fast,io,study,record,ros1,zenoh,console,view,ray]'
	@touch $(STAMP)

venv: $(STAMP)

# JavaScript the tests need (Meta's WebXR emulator for the headset page's tests), pinned
# in package-lock.json; without npm those tests skip (and fail in CI).
JS_STAMP := node_modules/.installed-stamp
$(JS_STAMP): package.json package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
	  npm ci --no-audit --no-fund --silent && touch $@; \
	else echo "npm not found: the headset page's tests will skip (apt-get install -y npm)"; fi

# The console on the simulated arm: open the printed URL; Ctrl-C stops it.
# (`make demo DEMO_ARGS="--seconds 60"` stops by itself; `aa demo` and `aa sim` are the
# terminal-only demos.)
demo: venv
	$(BIN)/aa console $(DEMO_ARGS)

test: venv lint $(JS_STAMP)
	$(BIN)/python -m pytest

# The per-sample modules compiled with mypyc beside their sources (the same numbers, whole
# simulated trials faster; docs/performance.md, "Compiled modules"). A source edited
# after it sets the build aside until it is rebuilt.
native: venv
	$(BIN)/aa native build

native-clean: venv
	$(BIN)/aa native clean

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: venv
	$(BIN)/python benchmarks/bench_inference.py
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_sample.py
	$(BIN)/python benchmarks/bench_study.py
	$(BIN)/python benchmarks/bench_transport.py
	$(BIN)/python benchmarks/bench_io.py
	$(BIN)/python benchmarks/bench_console.py
	$(BIN)/python benchmarks/bench_xr.py

# Coverage-guided fuzzing of the file readers (atheris), each target FUZZ_SECONDS long;
# `make test` runs the same targets briefly under hypothesis.
FUZZ_SECONDS ?= 60
fuzz: venv
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[fuzz]'
	for t in csv study toml bag; do \
	  $(BIN)/python fuzz/readers.py $$t -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=4096 || exit 1; \
	done

# The README's picture of the console (needs chromium: apt-get install -y chromium).
screenshot: venv
	$(BIN)/python benchmarks/console_screenshot.py docs/images/console.png

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis
	find src -name '*.so' -delete; rm -f src/adaptive_autonomy/_native.json
