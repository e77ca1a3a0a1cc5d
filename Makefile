# Two commands a newcomer needs: `make run` and `make test`. Both create .venv when it is missing
# (Python 3.11 and make are all a machine needs; numpy and pytest come from pyproject.toml).
PY      ?= python3.11
VENV    := .venv
PYTHON  := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
PGO     := $(VENV)/.pgo
# make bench: emulated seconds of the default trace per real-time-factor run (empty: the whole
# trace, the default run's length), and the run count; the Python core, the slow reference, runs
# the whole trace too (its first seconds are quieter than the rest, so a shorter run would
# flatter it), three times like the compiled one (about 2 minutes with and without the timing
# model: one run's figure moves 5-10 % with a virtual machine's noise); the long trace's folder
BENCH_SECONDS ?=
BENCH_RUNS    ?= 3
BENCH_PY_SECONDS ?=
BENCH_PY_RUNS ?= 3
# the static trace's emulated seconds on the Python core (the compiled one runs all 600)
BENCH_PY_STATIC_SECONDS ?= 20
BENCH_DIR     ?= .bench

.PHONY: run test bench bench-long firmware traces golden plot-extra navbench nav-extra clean

# rebuilt (with the compiled core) when the package's build inputs change
$(STAMP): pyproject.toml setup.py $(wildcard emulator/_ccore/*.c emulator/_ccore/*.h)
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH (or make PY=python3)"; exit 1; }
	$(PY) -m venv $(VENV)
	$(PYTHON) -m pip install --quiet --upgrade pip
	$(PYTHON) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

# The compiled core rebuilt with GCC's profile-guided optimisation (frontend/pgo.py: a training
# run, then the optimised module replaces the plain one only if its results are the same bytes;
# without GCC or on any failure it says so and the plain one stays). The commands that run the
# board for their figures or outputs use it; `make test` does not wait for it.
$(PGO): $(STAMP)
	$(PYTHON) -m frontend.pgo
	@touch $(PGO)

# The default board run: the paper's board, the firmware (built when stale), the default trace,
# results in out/ (see README.md "What make run shows").
run: $(PGO)
	$(PYTHON) -m emulator run

# on every core when pytest-xdist is there (the test extra brings it), a test file per worker
test: $(STAMP)
	$(PYTHON) -m pytest $$($(PYTHON) -c 'import xdist' 2>/dev/null && printf '%s' '-n auto --dist loadfile')

# For each core that runs here: M instructions/s on the CPU kernels, the firmware's real-time
# factor on the default trace with and without the timing model (emulated seconds per wall
# second, median of several runs), then the 10-minute static trace's factor and peak memory
# (the Python core: its first BENCH_PY_STATIC_SECONDS).
bench: $(PGO) $(BENCH_DIR)/static600.csv.gz
	@for core in $$($(PYTHON) -m emulator.core); do \
	  if [ $$core = c ]; then s=$(BENCH_SECONDS); r=$(BENCH_RUNS); st=600; \
	  else s=$(BENCH_PY_SECONDS); r=$(BENCH_PY_RUNS); st=$(BENCH_PY_STATIC_SECONDS); fi; \
	  $(PYTHON) -m emulator bench --core $$core || exit 1; \
	  $(PYTHON) -m emulator run --core $$core --bench $$r $${s:+--seconds $$s} || exit 1; \
	  $(PYTHON) -m emulator run --core $$core --bench $$r $${s:+--seconds $$s} --no-timing || exit 1; \
	  $(PYTHON) -m emulator run --core $$core --bench 1 --seconds $$st \
	    --trace $(BENCH_DIR)/static600.csv.gz || exit 1; \
	done

$(BENCH_DIR)/static600.csv.gz: $(STAMP)
	mkdir -p $(BENCH_DIR)
	$(PYTHON) -m traces generate static --seconds 600 -o $@

# The paper's drift experiment's length end to end: a 3-hour static trace read, run and its
# outputs written (wall time and peak memory; the trace, 190 MB, is made once: a few minutes)
bench-long: $(PGO) $(BENCH_DIR)/static10800.csv.gz
	$(PYTHON) -m emulator run --wall --trace $(BENCH_DIR)/static10800.csv.gz --out $(BENCH_DIR)/out-3h

$(BENCH_DIR)/static10800.csv.gz: $(STAMP)
	mkdir -p $(BENCH_DIR)
	$(PYTHON) -m traces generate static --seconds 10800 -o $@

firmware: $(STAMP)
	$(PYTHON) -m firmware build

traces: $(STAMP)
	$(PYTHON) -m traces standard

# compare the board's output with the golden files (traces/golden/)
golden: $(PGO)
	$(PYTHON) -m emulator golden check

# roll/pitch RMS of the firmware's two estimators (emulated) and of the nav extra's libraries
# (vqf, ahrs, imufusion: `make nav-extra`; without them the table says which are missing) on
# every standard trace, with each estimator's median and worst tick cycles
navbench: $(PGO)
	$(PYTHON) -m frontend.navbench

# vqf, ahrs and imufusion for `make navbench`
nav-extra: $(STAMP)
	$(PYTHON) -m pip install --quiet -e '.[nav]'

# matplotlib for `python -m emulator run --plot`
plot-extra: $(STAMP)
	$(PYTHON) -m pip install --quiet -e '.[plot]'

clean:
	rm -rf $(VENV) out build firmware/build $(BENCH_DIR)
