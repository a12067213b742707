# The paper's Figure 9 shot. `make` here (or `make demo` at the top) simulates it into $(OUT).
OUT ?= out
include ../common.mk
