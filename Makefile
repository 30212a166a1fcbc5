# Set-up and CI glue only. `make test` and `make report` work on a fresh machine with Python 3.11.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
SCENES ?= scenes
OUT    ?= out

# Debian packages the project needs at run time: a libLLVM >= 17 for Dr.Jit's LLVM backend,
# Chromium for the report's browser test, Mesa's EGL/llvmpipe for `phong-validate bench`, and
# PostgreSQL's server for the run history's tests (a throw-away server on a Unix socket).
APT_PACKAGES := libllvm19 chromium libegl1 libegl-mesa0 libgl1-mesa-dri postgresql
# And, without their recommends (fonts, dvisvgm, mupdf: 341 MB in all), the smallest TeX that compiles
# the LaTeX tables for their test: pdflatex (texlive-latex-base) and booktabs (texlive-latex-recommended,
# the only package the tables use): 48 MB to fetch, 151 MB installed (about 210 MB on disk with the
# formats it builds), 40 to 80 s on 2 shared cores.
APT_PACKAGES_NO_RECOMMENDS := texlive-latex-base texlive-latex-recommended

.PHONY: setup system-deps test lint render report bench clean

setup: system-deps $(STAMP)

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found; install Python 3.11" >&2; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,bench,lint]'
	@touch $@

system-deps:
	@missing=""; lean=""; \
	$(PYTHON) phong/backend.py --find-llvm >/dev/null 2>&1 || missing="$$missing libllvm19"; \
	command -v chromium >/dev/null 2>&1 || missing="$$missing chromium"; \
	ls /usr/lib/*/libEGL_mesa.so.0 >/dev/null 2>&1 || missing="$$missing libegl1 libegl-mesa0 libgl1-mesa-dri"; \
	ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || missing="$$missing postgresql"; \
	{ command -v pdflatex && kpsewhich booktabs.sty; } >/dev/null 2>&1 || lean=" $(APT_PACKAGES_NO_RECOMMENDS)"; \
	if [ -n "$$missing$$lean" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian packages:$$missing$$lean"; \
	    export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && \
	    { [ -z "$$missing" ] || apt-get install -y -qq $$missing >/dev/null; } && \
	    { [ -z "$$lean" ] || apt-get install -y -qq --no-install-recommends $$lean >/dev/null; }; \
	  else \
	    echo "error: missing system packages:$$missing$$lean" >&2; \
	    [ -z "$$missing" ] || echo "       install them with: sudo apt-get install$$missing" >&2; \
	    [ -z "$$lean" ] || echo "       install them with: sudo apt-get install --no-install-recommends$$lean" >&2; \
	    [ -z "$$missing" ] || echo "       (Dr.Jit needs a shared libLLVM >= 17; 15 and 16 crash, 14 is refused)" >&2; \
	    exit 2; \
	  fi; \
	fi

# the ten slowest tests and the suite's wall time at the end (README, "Tests and lint": how it stays fast)
test: setup
	@start=$$(date +%s); \
	  $(BIN)/python -m pytest -q --durations=10 tests; status=$$?; \
	  t=$$(( $$(date +%s) - start )); \
	  echo "make test: $$((t / 60))m$$((t % 60))s wall time (pytest exit status $$status)"; exit $$status

# ruff (pyflakes, pycodestyle, isort, bugbear) and import-linter (no cycles, function-local imports
# included; the renderer never imports the harness or Mitsuba): both configured in pyproject.toml
lint: setup
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache

render: setup
	$(BIN)/phong render $(SCENES) -o $(OUT)

# the sweeps and the materials atlas first: the run's pages include the sweeps and link the atlas
SWEEPS ?= scenes/showcase-facets.toml scenes/sphere-point.toml scenes/area-disk.toml
REPORT ?= reports/latest
# spectra against RGB: the ColorChecker under five lights and the metamer pair (the report's spectra section)
SPECTRA ?= scenes/colorchecker-illuminants scenes/metamers
# every report run is recorded: `phong-validate compare` judges one run against another, and the
# dashboard beside the report shows every run of the history over commits
HISTORY ?= reports/history.sqlite
DASHBOARD ?= reports/dashboard
# timing samples per native render: compare needs 7 a side to judge a timing (10 in CI)
TIMING_RUNS ?= 3
# where the sweeps and the scenes run: e.g. CLUSTER="--workers 2" or CLUSTER="--cluster tcp://HOST:8786"
CLUSTER ?=

# each step's wall time into $(PHASES), "STEP START END STATUS" (seconds since the epoch), its exit
# status kept; the report ends with the table of the steps and of the run's own phases (metrics.json)
PHASES = $(REPORT)/phases.txt
timed = echo '$(strip $(2))'; t0=$$(date +%s.%N); $(2); s=$$?; echo "$(1) $$t0 $$(date +%s.%N) $$s" >> $(PHASES); (exit $$s)

report: setup
	@mkdir -p $(REPORT) && rm -f $(PHASES)
	@$(call timed,sweeps,$(BIN)/phong-validate sweep $(SWEEPS) -o $(REPORT) --runs 3 $(CLUSTER))
	@$(call timed,atlas,$(BIN)/phong-validate atlas -o $(REPORT)/atlas)
	@$(call timed,run,$(BIN)/phong-validate run $(SCENES) $(SPECTRA) -o $(REPORT) --history $(HISTORY) --timing-runs $(TIMING_RUNS) $(CLUSTER)); \
	  status=$$?; \
	  $(call timed,dashboard,$(BIN)/phong-validate dashboard --history $(HISTORY) -o $(DASHBOARD)) || exit $$?; \
	  $(BIN)/phong-validate phases $(REPORT) || exit $$?; exit $$status

bench: setup
	$(BIN)/phong-validate bench

clean:
	rm -rf $(VENV) $(OUT) reports build *.egg-info
