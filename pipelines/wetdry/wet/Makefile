# wetdry/wet: one of the three sub-shots (see ../NOTES.md); `make` here builds it alone,
# `make` in ../ builds all three and the side-by-side frames.
OUT ?= out
include ../../common.mk
