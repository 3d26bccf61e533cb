# Topos top-level commands. `make demo` and `make test` are the two set-up
# commands of the README; both install missing system packages first.
BUILD_DIR ?= build
BUILD_TYPE ?= RelWithDebInfo
JOBS ?= 2
CMAKE_FLAGS ?=

# ccache hits across clones (CI builds in a fresh folder).
export CCACHE_BASEDIR := $(CURDIR)
export CCACHE_NOHASHDIR := 1

.PHONY: all deps configure build test demo bench format clean check-image stress thread-safety \
	fuzz fuzz-build fuzz-smoke asan tsan soak

all: build

deps:
	@scripts/bootstrap.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j$(JOBS)

test: build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j$(JOBS) --timeout 900

# libFuzzer targets (fuzz/): a clang build with ASan+UBSan in $(FUZZ_DIR).
# `make fuzz` runs each for FUZZ_SECONDS, `make fuzz-smoke` for FUZZ_RUNS
# inputs. make test does not build them (a second, instrumented build of the
# server is minutes, not seconds); it replays every seed and regression input
# through each target in the normal build (ctest fuzz_replay_*). Results and
# crashes found: RELIABILITY.md.
FUZZ_DIR ?= build-fuzz
FUZZ_SECONDS ?= 300
FUZZ_RUNS ?= 4000
fuzz-build: deps
	@cmake -S . -B $(FUZZ_DIR) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_COMPILER=clang++ -DTOPOS_FUZZ=ON -DTOPOS_WERROR=OFF >/dev/null
	@cmake --build $(FUZZ_DIR) -j$(JOBS) --target fuzzers

fuzz: fuzz-build
	@scripts/fuzz.sh $(FUZZ_DIR) --seconds $(FUZZ_SECONDS)

fuzz-smoke: fuzz-build
	@scripts/fuzz.sh $(FUZZ_DIR) --runs $(FUZZ_RUNS)

# Sanitizer runs (RELIABILITY.md): the whole suite under ASan+UBSan, and the
# server and storage suites under TSan. Each reuses its build folder.
asan: deps
	@cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DTOPOS_ASAN=ON -DTOPOS_UBSAN=ON >/dev/null
	@cmake --build build-asan -j$(JOBS)
	@cd build-asan && ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1 \
	  LSAN_OPTIONS=suppressions=$(CURDIR)/scripts/lsan.supp \
	  UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j$(JOBS) --timeout 2700

# Debian's absl is not built for TSan: scripts/tsan_absl_sync.cc, preloaded,
# tells TSan what absl::Mutex orders. TSAN_TESTS narrows the run to the
# executables built (ctest runs the labelled tests of those only), e.g.
# `make tsan TSAN_TESTS="server_shared_map_test server_watch_map_test"`.
TSAN_TESTS ?= $(subst /,_,$(patsubst tests/%.cc,%,$(wildcard tests/server/*_test.cc tests/storage/*_test.cc)))
tsan: deps
	@cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTOPOS_TSAN=ON >/dev/null
	@cmake --build build-tsan -j$(JOBS) --target topos-server $(TSAN_TESTS)
	@c++ -std=c++20 -O1 -fPIC -shared scripts/tsan_absl_sync.cc -o build-tsan/libtopos_tsan_absl_sync.so -ldl
	@cd build-tsan && LD_PRELOAD=$(CURDIR)/build-tsan/libtopos_tsan_absl_sync.so \
	  TSAN_OPTIONS="halt_on_error=0 second_deadlock_stack=1 suppressions=$(CURDIR)/scripts/tsan.supp" \
	  ctest --output-on-failure -j$(JOBS) --timeout 2700 -L '^(server|storage)$$'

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
# Then kills sent while RocksDB flushes or compacts (RELIABILITY.md §13.11).
STRESS_JOB_KILLS ?= 60
stress: build
	@$(BUILD_DIR)/bin/topos-crashloop --server $(BUILD_DIR)/bin/topos-server \
	  --kills $(STRESS_KILLS) --seed $(STRESS_SEED)
	@$(BUILD_DIR)/bin/topos-crashloop --server $(BUILD_DIR)/bin/topos-server \
	  --kills $(STRESS_JOB_KILLS) --seed $(STRESS_SEED) --kill-in-background-jobs

# The soak of RELIABILITY.md §13.10: one topos-server process under paced
# robots, stalled readers and idle robots that reconnect, for SOAK_SECONDS,
# with its RSS sampled from /proc. Exit 1 when, after the warm-up, the peak
# RSS of the run's last third exceeds the first third's by more than
# SOAK_MAX_GROWTH_MIB, or anything failed.
SOAK_SECONDS ?= 1200
SOAK_WARMUP ?= 180
SOAK_MAX_GROWTH_MIB ?= 16
SOAK_DIR ?= $(BUILD_DIR)/soak-data
soak: configure
	@cmake --build $(BUILD_DIR) -j$(JOBS) --target topos-server topos-soak
	@rm -rf $(SOAK_DIR)
	@$(BUILD_DIR)/bin/topos-soak --spawn-server $(BUILD_DIR)/bin/topos-server \
	  --data-dir $(SOAK_DIR) --seconds $(SOAK_SECONDS) --warmup $(SOAK_WARMUP) \
	  --max-growth-mib $(SOAK_MAX_GROWTH_MIB)

format:
	@find core storage server client bench tests -name '*.h' -o -name '*.cc' | xargs clang-format -i

clean:
	@rm -rf $(BUILD_DIR)
