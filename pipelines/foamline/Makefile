# A foam layer on a liquid, the camera flying in from 300 bubble diameters to a close-up,
# in the physical model with level of detail: `make` here. NOTES.md says what it shows.
OUT ?= out
include ../common.mk
