# Two commands do everything on a fresh machine:
#   make demo   set up, then run the main job on the default case
#   make test   set up, then run the tests
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: setup system-deps demo test slow bench bench-dem bench-diagnose bench-calibration paper-dem clean

setup: $(STAMP) system-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,docs]'
	touch $(STAMP)

# LIGGGHTS (the DEM engine), Chromium (the report's browser test) and EGL with Mesa's
# software rasteriser (VTK's off-screen rendering of the 3-D views, no display needed)
# come from Debian's packages; root installs them once.
EGL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri

system-deps:
	@missing=""; \
	command -v liggghts >/dev/null 2>&1 || missing="$$missing liggghts liggghts-doc"; \
	command -v chromium >/dev/null 2>&1 || missing="$$missing chromium"; \
	for p in $(EGL_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing from Debian's packages:$$missing (a few minutes, once)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

demo: setup
	$(BIN)/chute check cases/uow_hood_2mps_5tph.yaml
	$(BIN)/chute trajectory cases/uow_trajectory_5mps.yaml --out $(OUT)/trajectory_5mps --overwrite
	$(BIN)/chute flow cases/uow_hood_2mps_5tph.yaml --out $(OUT)/flow_2mps_5tph --overwrite
	$(BIN)/chute flow cases/uow_hood_2mps_28tph.yaml --out $(OUT)/flow_2mps_28tph --overwrite
	$(BIN)/chute dem render cases/uow_hood_2mps_5tph.yaml --out $(OUT)/dem_2mps_5tph --overwrite
	$(BIN)/chute compare cases/uow_hood_2mps_5tph.yaml cases/uow_hood_2mps_28tph.yaml --out $(OUT)/report --overwrite \
	    --mu-e 0.303 --mu-e 0.551 --dem cases/dem/results/uow_hood_table3_test2 --dem NONE
	@echo "demo outputs in $(OUT)/; the comparison report is $(OUT)/report/report.html"

test: setup
	$(BIN)/python -m pytest -q

slow: setup
	$(BIN)/python -m pytest -q -m slow

bench: setup
	$(BIN)/python benchmarks/run.py

# DEM figures alone (issue 11's "Must show"; about 10 min on an idle 2-core machine).
bench-dem: setup
	$(BIN)/python benchmarks/dem_bench.py

# chute diagnose alone (issue 10's "Must show"): the analytic screening on Table 2 (seconds) and
# --resolve on the two smoke operating points (4 DEM runs, then the resolve stage at its default
# --resolve-top 3 --resolve-points 2, --jobs 2; goal <= 15 min on 2 cores). Prints wall and CPU times.
bench-diagnose: setup
	$(BIN)/python benchmarks/diagnose_bench.py --only screening resolve

# One default calibration of the rolling friction, slump and hopper, on 2 cores (issue 14's
# "Must show"; nothing cached; 150 s of CPU: about 2-3 min on an idle 2-core machine, an estimate).
bench-calibration: setup
	$(BIN)/python benchmarks/calibration_recovery.py --bench

# The paper's DEM runs at full scale (tens of minutes each); tables land in cases/dem/results/.
paper-dem: setup
	$(BIN)/python benchmarks/paper_dem.py table3 --jobs 2

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .hypothesis
