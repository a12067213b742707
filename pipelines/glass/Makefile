# A head of foam in a glass, fed from below while films burst: `make` here.
OUT ?= out
include ../common.mk
