# A head of foam in a glass that drains, coarsens and collapses: `make` here.
OUT ?= out
include ../common.mk
