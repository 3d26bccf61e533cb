# Topos top-level commands. `make demo` and `make test` are the two set-up
# commands of the README; both install missing system packages first.
BUILD_DIR ?= build
BUILD_TYPE ?= RelWithDebInfo
JOBS ?= 2
CMAKE_FLAGS ?=

# ccache hits across clones (CI builds in a fresh folder).
export CCACHE_BASEDIR := $(CURDIR)
export CCACHE_NOHASHDIR := 1

.PHONY: all deps configure build test demo bench format clean check-image stress thread-safety

all: build

deps:
	@scripts/bootstrap.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j$(JOBS)

test: build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j$(JOBS) --timeout 900

demo: build
	@scripts/demo.sh $(BUILD_DIR)

# The Dockerfile, without a Docker engine: its build stage's steps on this
# host (build-image/, the full suite included), then its runtime stage under
# podman (deploy/check-image.sh; results in RELIABILITY.md).
check-image:
	@scripts/bootstrap.sh --image
	@deploy/check-image.sh

bench: build
	@$(BUILD_DIR)/bin/topos-bench

# clang -Wthread-safety over every file that takes a lock (also a test of
# make test: thread_safety_check).
thread-safety: configure
	@python3 scripts/check-thread-safety.py $(BUILD_DIR)

# The long fault runs of RELIABILITY.md (`make test` runs a bounded 20-kill
# crash loop): the seeded SIGKILL loop with many kills. Exit 1 when anything
# acknowledged or announced was lost.
STRESS_KILLS ?= 300
STRESS_SEED ?= 1
stress: build
	@$(BUILD_DIR)/bin/topos-crashloop --server $(BUILD_DIR)/bin/topos-server \
	  --kills $(STRESS_KILLS) --seed $(STRESS_SEED)

format:
	@find core storage server client bench tests -name '*.h' -o -name '*.cc' | xargs clang-format -i

clean:
	@rm -rf $(BUILD_DIR)
