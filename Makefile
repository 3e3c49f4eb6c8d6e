# coretray: `make test` and `make full-pipeline` set everything up on a fresh clone.
#
#   make test            the test suite (creates .venv and installs coretray first)
#   make full-pipeline   every stage on the bundled sample runs; figures in sample_runs/out/figures
#   make sample-data     regenerate the bundled sample runs with `coretray synth`
#   make check-sample-data  regenerate them in a temporary folder and compare with sample_runs/
#   make hostile-runs    render, track and score the hostile-footage run (not committed)
#   make bench           the benchmarks (benchmarks/*.py)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# exact versions of the libraries that compute the sample data (see the file)
CONSTRAINTS := constraints.txt
CT     := $(BIN)/coretray
PYTEST_ARGS ?=

SR      := sample_runs
OUT     := $(SR)/out
RUNS    := end_to_end reversing release
CAMERA  := configs/camera/kinect_v1.yaml
TRAY    := configs/trays/hardware.yaml
BIPED   := configs/biped/paper.yaml
DESIGNS := fig3b_constant fig3b_cosine_30 fig3b_cosine_60 fig3b_large_radius
TL      := 0.01,0.05,0.1,0.15,0.2,0.25,0.3,0.35,0.4,0.45

# the code each stage runs: an artifact is remade when its stage's code changes too
CODE_BASE   := $(wildcard coretray_cli/*.py coretray_cli/config/*.py coretray_cli/io/*.py) \
               coretray_cli/commands/common.py
CODE_TRAY   := $(CODE_BASE) $(wildcard coretray_cli/tray/*.py) coretray_cli/commands/simulate_tray.py
CODE_TRACK  := $(CODE_BASE) $(wildcard coretray_cli/vision/*.py) coretray_cli/commands/track.py
CODE_DAMP   := $(CODE_TRAY) coretray_cli/identify/damping.py coretray_cli/commands/fit_damping.py
CODE_PS     := $(CODE_BASE) coretray_cli/identify/ps.py coretray_cli/commands/fit_ps.py
CODE_GAIT   := $(CODE_BASE) $(wildcard coretray_cli/gait/*.py) coretray_cli/commands/solve_gait.py
CODE_REPORT := $(CODE_BASE) $(wildcard coretray_cli/report/*.py) coretray_cli/commands/report.py

DAMPING := $(SR)/release/out/damping.h5
PS      := $(SR)/end_to_end/out/ps.h5
GAIT    := $(OUT)/gait.h5
GAIT_PAPER := $(OUT)/gait_paper.h5
SIMS    := $(SR)/end_to_end/out/sim.h5 $(SR)/reversing/out/sim.h5
TRACKS  := $(SR)/end_to_end/out/track.h5 $(SR)/reversing/out/track.h5
DESIGN_SIMS := $(DESIGNS:%=$(OUT)/designs/%.h5)
REPORT  := $(OUT)/figures/report.yaml

.PHONY: install test full-pipeline sample-data check-sample-data hostile-runs bench clean
.DELETE_ON_ERROR:

install: $(STAMP)

$(STAMP): pyproject.toml $(CONSTRAINTS)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c $(CONSTRAINTS) -e '.[test]'
	touch $@

test: $(STAMP)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# --- the pipeline on the sample runs (make reruns what changed inputs or code) ------------
full-pipeline: $(REPORT)
	@echo "pipeline done: artifacts under $(SR)/<run>/out and $(OUT), figures in $(OUT)/figures"

# track: video + hall log -> theta(t)
$(SR)/%/out/track.h5: $(SR)/%/video.mp4 $(SR)/%/hall.csv $(SR)/%/run.yaml $(SR)/%/tray.yaml $(SR)/%/camera.yaml \
                      $(CODE_TRACK) | $(STAMP)
	$(CT) track $< -o $@

# fit-damping: rolling resistance c from the constant-tilt release
$(DAMPING): $(SR)/release/out/track.h5 $(SR)/release/tray.yaml $(CODE_DAMP)
	$(CT) fit-damping $< --tray $(SR)/release/tray.yaml -o $@

# simulate-tray: the logged tilt with the fitted c, started from the tracked ball
$(SR)/%/out/sim.h5: $(SR)/%/out/track.h5 $(SR)/%/hall.csv $(SR)/%/tray.yaml $(DAMPING) $(CODE_TRAY)
	$(CT) simulate-tray --tray $(SR)/$*/tray.yaml --tilt $(SR)/$*/hall.csv --initial $< \
	    --damping $(DAMPING) -o $@

# Fig. 3b: the four designs under the reversing run's tilt, from rest at -70 deg
$(OUT)/designs/%.h5: configs/trays/%.yaml $(SR)/reversing/hall.csv $(CODE_TRAY) | $(STAMP)
	$(CT) simulate-tray --tray $< --tilt $(SR)/reversing/hall.csv --theta0-deg -70 --rate 100 -o $@

# fit-ps: one round trip of the ball's sagittal x -> periodic 5th-order PS
$(PS): $(SR)/end_to_end/out/track.h5 $(CODE_PS)
	$(CT) fit-ps $< -o $@

# solve-gait: the TL sweep, warm-started. The physical default (the bisecting pelvis holds the
# rail, the ball keeps its own clock: t_f = the PS's round trip, its phase free), with the
# elastic answer ps_deviation_needed where a step length has no gait; then the paper's variant
# (the level rail, held by an external support, and the path re-timed) beside it
$(GAIT): $(PS) $(BIPED) $(CODE_GAIT)
	$(CT) solve-gait --tl $(TL) --ps $(PS) --biped $(BIPED) -o $@

$(GAIT_PAPER): $(PS) $(BIPED) $(CODE_GAIT)
	$(CT) solve-gait --tl $(TL) --ps $(PS) --biped $(BIPED) --pelvis level --step-time free -o $@

$(REPORT): $(DESIGN_SIMS) $(SIMS) $(TRACKS) $(PS) $(GAIT) $(GAIT_PAPER) $(CODE_REPORT)
	$(CT) report -o $(OUT)/figures $(DESIGN_SIMS:%=--designs %) \
	    --compare $(SR)/end_to_end/out/sim.h5 --track $(SR)/end_to_end/out/track.h5 \
	    --compare $(SR)/reversing/out/sim.h5 --track $(SR)/reversing/out/track.h5 \
	    --ps $(PS) --ps-source $(SR)/end_to_end/out/track.h5 \
	    --gait $(GAIT) --gait-compare $(GAIT_PAPER) --tl 0.3 --max-rms-deg 1

# --- regenerate the bundled sample runs (fixed seeds: the same files every time) ----------
# SAMPLE_OUT: where to write them (default the committed sample_runs/); make -j2 runs the
# three synth runs side by side
SAMPLE_OUT ?= $(SR)
SAMPLE_SYNTH := $(RUNS:%=sample-synth-%)
.PHONY: $(SAMPLE_SYNTH)
$(SAMPLE_SYNTH): sample-synth-%: $(STAMP)
	$(CT) synth --tray $(TRAY) --camera $(CAMERA) --tilt configs/tilt/$*.yaml -o $(SAMPLE_OUT)/$*

sample-data: $(SAMPLE_SYNTH)
	$(CT) track $(SAMPLE_OUT)/end_to_end/video.mp4 -o $(SAMPLE_OUT)/end_to_end/out/track.h5
	$(CT) fit-ps $(SAMPLE_OUT)/end_to_end/out/track.h5 -o $(SAMPLE_OUT)/end_to_end/ps.h5

# regenerate into a temporary folder and compare with the committed runs: artifacts'
# datasets and attributes within 1e-12 (1 + max|x|) (wall-clock times, command lines, input
# paths and library versions aside), decoded video frames pixel for pixel, hall logs,
# run.yaml and config copies line for line (coretray_cli/io/compare.py)
check-sample-data: $(STAMP)
	@tmp=$$(mktemp -d "$${TMPDIR:-/tmp}/coretray-sample-data.XXXXXX") && \
	trap 'rm -rf "$$tmp"' EXIT && \
	$(MAKE) --no-print-directory -j2 sample-data SAMPLE_OUT="$$tmp" && \
	$(BIN)/python -m coretray_cli.io.compare $(SR) "$$tmp"

# --- hostile footage: rendered on demand (not committed), tracked, scored against the truth
HOSTILE := $(SR)/hostile/end_to_end
hostile-runs: $(STAMP)
	$(CT) synth --tray $(TRAY) --camera configs/camera/webcam_hostile.yaml \
	    --tilt configs/tilt/hostile_end_to_end.yaml -o $(HOSTILE)
	$(CT) track $(HOSTILE)/video.mp4 -o $(HOSTILE)/track.h5
	$(BIN)/python benchmarks/eval_hostile.py $(HOSTILE) $(HOSTILE)/track.h5

clean:
	rm -rf $(OUT) $(RUNS:%=$(SR)/%/out) $(SR)/hostile benchmarks/out
