# Shared rules of every shot. A shot folder holds scene.toml, view.toml, shader.toml and a
# Makefile that sets what it needs and includes this file:
#
#   OUT ?= out
#   include ../common.mk
#
# Stages and what reruns them (Make compares file times):
#   $(OUT)/sim/bubbles.parquet (+ .mcap)   scene.toml      one target: the sim writes every frame
#   $(OUT)/geom/NNNN.parquet               + view.toml     per-frame pattern rule (cached: .SECONDARY)
#   $(OUT)/frames/NNNN.png (+ .exr)        + shader.toml   per-frame pattern rule
#                                          (+ the environment map, when view.toml names one)
#   $(OUT)/contact-sheet.png, $(OUT)/shot.mp4 (when ffmpeg is installed)
# So `touch shader.toml` re-renders only; editing view.toml redoes geometry and frames; a
# new environment map re-renders only.
#
# Render variants on the same cached geometry: `make SHADER=shader-physical.toml
# SAMPLES=16` renders with another shader file (here the physically based model) into
# $(OUT)/frames/shader-physical/ (the shader file's stem), with 16 samples per pixel in
# place of view.toml's image.samples. The default shader.toml renders into $(OUT)/frames.
#
# `make -j N` is safe: every stage process gets THREADS worker threads (default 1 under
# -j, else 2), so N processes never oversubscribe the cores.
#
# LAUNCH prefixes every stage command (foam-sim, foam-geom, foam-render, foam-sheet), so
# make can stay in charge while another program runs the stages: `make -j64 LAUNCH="srun
# -n1 -c1"` hands each recipe to Slurm (the nodes must see the shot, OUT and BIN at the
# same paths). Empty by default: the stages run here.

.DELETE_ON_ERROR:
.SECONDARY:

ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/..)
BIN ?= $(or $(CARGO_TARGET_DIR),$(ROOT)/target)/release
OUT ?= out
THREADS ?= $(if $(filter -j%,$(MAKEFLAGS)),1,2)
LAUNCH ?=

# The shot's frame count and rate, read from scene.toml ([time] frames, fps).
FRAMES := $(shell sed -n 's/^[[:space:]]*frames[[:space:]]*=[[:space:]]*\([0-9][0-9]*\).*/\1/p' scene.toml | head -n 1)
FPS := $(shell sed -n 's/^[[:space:]]*fps[[:space:]]*=[[:space:]]*\([0-9.][0-9.]*\).*/\1/p' scene.toml | head -n 1)
FRAMES := $(or $(FRAMES),50)
FPS := $(or $(FPS),25)
IDS := $(shell i=0; while [ $$i -lt $(FRAMES) ]; do printf '%04d ' $$i; i=$$((i+1)); done)

# The view's environment map: the path of a line `map = "FILE"` in view.toml's
# [environment] table (relative to the shot folder, as foam-render takes it, or absolute;
# make cannot take a path with spaces); empty when the view has none.
ENV_MAP := $(shell sed -n '/^[[:space:]]*\[environment\]/,/^[[:space:]]*\[/s/^[[:space:]]*map[[:space:]]*=[[:space:]]*"\([^"]*\)".*/\1/p' view.toml 2>/dev/null | head -n 1)

# The shader of the frames, and where they go (see above).
SHADER ?= shader.toml
SAMPLES ?=
VARIANT := $(if $(filter shader.toml,$(SHADER)),,$(basename $(notdir $(SHADER))))
FRAMES_DIR := $(OUT)/frames$(if $(VARIANT),/$(VARIANT))

SIM := $(OUT)/sim/bubbles.parquet
GEOMS := $(IDS:%=$(OUT)/geom/%.parquet)
PNGS := $(IDS:%=$(FRAMES_DIR)/%.png)
SHEET := $(OUT)/contact-sheet$(if $(VARIANT),-$(VARIANT)).png
MP4 := $(if $(shell command -v ffmpeg 2>/dev/null),$(OUT)/shot$(if $(VARIANT),-$(VARIANT)).mp4)

.PHONY: all sim geom frames sheet clean-shot
all: $(SHEET) $(MP4)
	@echo "shot done: frames in $(abspath $(FRAMES_DIR)), contact sheet $(abspath $(SHEET))$(if $(MP4), and $(abspath $(MP4)))"

sim: $(SIM)
geom: $(GEOMS)
frames: $(PNGS)
sheet: $(SHEET)

$(SIM): scene.toml $(BIN)/foam-sim
	$(LAUNCH) $(BIN)/foam-sim --scene scene.toml --out $(OUT)/sim --threads $(THREADS)

$(OUT)/geom/%.parquet: $(SIM) view.toml $(BIN)/foam-geom
	$(LAUNCH) $(BIN)/foam-geom --sim $(SIM) --view view.toml --frame $$(expr $* + 0) --out $@ --threads $(THREADS) --quiet

$(FRAMES_DIR)/%.png: $(OUT)/geom/%.parquet view.toml $(ENV_MAP) $(SHADER) $(BIN)/foam-render
	@mkdir -p $(FRAMES_DIR)
	$(LAUNCH) $(BIN)/foam-render --geom $< --view view.toml --shader $(SHADER) $(if $(SAMPLES),--samples $(SAMPLES)) --out $@ --exr $(FRAMES_DIR)/$*.exr --threads $(THREADS) --quiet

$(SHEET): $(PNGS) $(BIN)/foam-sheet
	$(LAUNCH) $(BIN)/foam-sheet --out $@ $(PNGS)

$(OUT)/shot$(if $(VARIANT),-$(VARIANT)).mp4: $(PNGS)
	ffmpeg -loglevel error -y -framerate $(FPS) -i $(FRAMES_DIR)/%04d.png -pix_fmt yuv420p -vf "pad=ceil(iw/2)*2:ceil(ih/2)*2" $@

clean-shot:
	rm -rf $(OUT)
