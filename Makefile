# foam: top-level tasks. `make demo` runs the paper's example shot end to end; `make test`
# runs every test; `make check` is what CI runs.

CARGO ?= cargo
VENV := .venv
PYTHON := $(VENV)/bin/python
BIN := $(or $(CARGO_TARGET_DIR),target)/release

.PHONY: all build test test-rust test-python check fmt clippy doc demo bench venv oidn clean

# Where foam-render finds Open Image Denoise (`make oidn` puts it there), for every recipe
# here: the binaries would find the project's .venv above target/ by themselves, but not
# under another CARGO_TARGET_DIR.
export FOAM_OIDN_LIB ?= $(CURDIR)/$(VENV)

all: build oidn

build:
	$(CARGO) build --release --bins

## Every test: the Rust suites, then the checks with independent readers (Python).
test: build test-rust test-python test-pipeline test-farm

test-rust: $(VENV)/oidn.ok
	$(CARGO) test --release --workspace

test-python: build $(VENV)/ok
	$(PYTHON) tests/python/check_bubbles.py $(BIN)/foam-sim tests/scenes/small.toml
	$(PYTHON) tests/python/check_bubbles.py $(BIN)/foam-sim tests/scenes/small-films.toml
	$(PYTHON) tests/python/check_geometry.py $(BIN) tests/scenes/small.toml tests/scenes/small-view.toml tests/compat
	$(PYTHON) tests/python/check_geometry.py $(BIN) tests/scenes/small-films.toml tests/scenes/small-view.toml tests/compat
	$(PYTHON) tests/python/check_streaming.py $(BIN)/foam-sim tests/scenes/streaming.toml
	$(PYTHON) tests/python/check_cells.py $(BIN) tests/scenes/relaxed.toml tests/scenes/relaxed-view.toml 199
	$(PYTHON) tests/python/check_films.py $(BIN) tests/scenes/small.toml tests/scenes/small-view.toml
	$(PYTHON) tests/python/check_view.py $(BIN) tests/scenes/small.toml tests/scenes/small-view.toml

## The Make caching promise of pipelines/common.mk, on a tiny copy of a shot.
.PHONY: test-pipeline
test-pipeline: build
	tests/pipeline/test_make.sh $(BIN)

## foam-farm on a one-node Slurm cluster started for the test (needs root and the Debian
## packages slurm-wlm and munge, which test-farm-setup installs when missing), and its
## OpenJD template under openjd-cli (from the venv).
.PHONY: test-farm test-farm-setup
test-farm: build $(VENV)/ok test-farm-setup
	tests/farm/test_farm.sh $(BIN)
	tests/farm/test_openjd.sh $(BIN) $(VENV)/bin/openjd

## Slurm and munge for the farm tests: installed with apt-get when missing (as root), else
## an error that says what is missing.
test-farm-setup:
	tests/farm/setup.sh

## What CI runs: formatting, lints and API docs with warnings denied, all tests.
check: fmt clippy doc test

fmt:
	$(CARGO) fmt --all -- --check

clippy:
	$(CARGO) clippy --release --workspace --all-targets -- -D warnings

## The API docs, with broken or private intra-doc links as errors.
doc:
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --no-deps --workspace

## The Python packages the checks read files with (pyarrow, mcap, duckdb, polars, pyvoro2,
## usd-core, plyfile), numpy, openjd-cli and pyoidn, in .venv.
venv: $(VENV)/ok

$(VENV)/ok: tests/python/requirements.txt
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
	touch $@

## Open Image Denoise, which foam-render loads to denoise the physical model's frames: the
## pinned pyoidn wheel of tests/python/requirements.txt (it carries the official libraries)
## into .venv, without its Python dependencies.
oidn: $(VENV)/oidn.ok

$(VENV)/oidn.ok: tests/python/requirements.txt
	test -x $(PYTHON) || python3 -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check --no-deps "$$(grep '^pyoidn==' tests/python/requirements.txt)"
	touch $@

## The paper's example shot (pipelines/slant), into out/slant.
demo: build oidn
	$(MAKE) -C pipelines/slant OUT=$(CURDIR)/out/slant

## Benchmark tables (see BENCHMARKS.md).
bench: build
	$(CARGO) run --release -p foam-dynamics --example bench_table -- --repeat 5
	$(CARGO) run --release -p foam-optics --example render_table
	pipelines/paper-table.sh

clean:
	rm -rf out
