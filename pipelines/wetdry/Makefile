# wetdry: the same heap of foam at three dryness ratios k_a/k_r (wet/, medium/, dry/),
# side by side. `make` here builds the three sub-shots (each with ../common.mk, into
# $(OUT)/wet, $(OUT)/medium, $(OUT)/dry), then, per frame, a side-by-side image
# $(OUT)/side/NNNN.png (wet | medium | dry), a contact sheet $(OUT)/contact-sheet.png
# (one row per sampled time, one column per ratio) and $(OUT)/shot.mp4 when ffmpeg is
# installed.
#
# The sub-shots cache as every shot does (touch a shader.toml: only that column
# re-renders); the side-by-side frames are remade only when one of their three frames is
# newer. `make -j N` is safe: the sub-makes share the jobserver.

.DELETE_ON_ERROR:

ROOT := $(abspath ../..)
BIN ?= $(ROOT)/target/release
OUT ?= out
ABSOUT := $(abspath $(OUT))
SHOTS := wet medium dry
# A render variant for all three (see ../common.mk): `make SHADER=shader-physical.toml
# SAMPLES=16` composes from each sub-shot's frames/shader-physical into side-shader-physical.
SHADER ?= shader.toml
SAMPLES ?=
VARIANT := $(if $(filter shader.toml,$(SHADER)),,$(basename $(notdir $(SHADER))))
SUB := frames$(if $(VARIANT),/$(VARIANT))
SIDE := side$(if $(VARIANT),-$(VARIANT))

# The frame count and rate, from wet/scene.toml (the three scenes differ only in foam.k_a).
FRAMES := $(shell sed -n 's/^[[:space:]]*frames[[:space:]]*=[[:space:]]*\([0-9][0-9]*\).*/\1/p' wet/scene.toml | head -n 1)
FPS := $(shell sed -n 's/^[[:space:]]*fps[[:space:]]*=[[:space:]]*\([0-9.][0-9.]*\).*/\1/p' wet/scene.toml | head -n 1)
FRAMES := $(or $(FRAMES),50)
FPS := $(or $(FPS),25)
IDS := $(shell i=0; while [ $$i -lt $(FRAMES) ]; do printf '%04d ' $$i; i=$$((i+1)); done)
# Six times for the contact sheet: the first frame, four between, the last.
SHEET_IDS := $(shell n=$(FRAMES); for k in 0 1 2 3 4 5; do printf '%04d ' $$(( k * (n - 1) / 5 )); done)

SIDES := $(IDS:%=$(ABSOUT)/$(SIDE)/%.png)
SHEET := $(ABSOUT)/contact-sheet$(if $(VARIANT),-$(VARIANT)).png
MP4 := $(if $(shell command -v ffmpeg 2>/dev/null),$(ABSOUT)/shot$(if $(VARIANT),-$(VARIANT)).mp4)

.PHONY: all shots compose $(SHOTS) clean-shot
all: shots
	@$(MAKE) --no-print-directory compose

# Phase 1: each sub-shot with its own Make (its caching is common.mk's).
shots: $(SHOTS)
$(SHOTS):
	$(MAKE) -C $@ OUT=$(ABSOUT)/$@ BIN=$(BIN) SHADER=$(SHADER) SAMPLES=$(SAMPLES)

# Phase 2, a second Make run so that it sees the sub-shots' frames as they now are.
compose: $(SIDES) $(SHEET) $(MP4)
	@echo "wetdry done: side-by-side frames in $(ABSOUT)/$(SIDE), contact sheet $(SHEET)$(if $(MP4), and $(MP4))"

$(ABSOUT)/$(SIDE)/%.png: $(foreach s,$(SHOTS),$(ABSOUT)/$(s)/$(SUB)/%.png) $(BIN)/foam-sheet
	@mkdir -p $(@D)
	$(BIN)/foam-sheet --columns 3 --thumb-width 400 --out $@ $(filter %.png,$^) >/dev/null

$(SHEET): $(foreach i,$(SHEET_IDS),$(foreach s,$(SHOTS),$(ABSOUT)/$(s)/$(SUB)/$(i).png)) $(BIN)/foam-sheet
	$(BIN)/foam-sheet --columns 3 --thumb-width 300 --max 18 --out $@ $(foreach i,$(SHEET_IDS),$(foreach s,$(SHOTS),$(ABSOUT)/$(s)/$(SUB)/$(i).png))

$(ABSOUT)/shot$(if $(VARIANT),-$(VARIANT)).mp4: $(SIDES)
	ffmpeg -loglevel error -y -framerate $(FPS) -i $(ABSOUT)/$(SIDE)/%04d.png -pix_fmt yuv420p -vf "pad=ceil(iw/2)*2:ceil(ih/2)*2" $@

clean-shot:
	rm -rf $(ABSOUT)
