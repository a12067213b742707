# Shared rules of every shot: include from a shot folder holding scene.toml.
# The simulation is one target (it writes all frames at once).
.DELETE_ON_ERROR:
.SECONDARY:

ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/..)
BIN ?= $(ROOT)/target/release
THREADS ?= 2
OUT ?= out
SIM := $(OUT)/sim/bubbles.parquet

.PHONY: all sim
all: sim
	@echo "shot done: $(abspath $(OUT))"

sim: $(SIM)

$(SIM): scene.toml $(BIN)/foam-sim
	$(BIN)/foam-sim --scene scene.toml --out $(OUT)/sim --threads $(THREADS)
