# The paper's Figure 9 shot: `make` here, or `make demo` at the top level.
OUT ?= out
include ../common.mk
