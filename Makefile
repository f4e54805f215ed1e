# The two commands of the README, plus benchmarks and evaluation.
#   make run   — install, build, start the server on ./var and show it working
#   make test  — install, build, run every test (CTest)
BUILD   ?= build
JOBS    ?= $(shell nproc)
TYPE    ?= Release
WERROR  ?= ON
SANITIZE ?= OFF
LISTEN  ?= 127.0.0.1:8080

.PHONY: deps configure build run test bench bench-smoke eval clean asan

deps:
	@bash .ci/install-deps

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=$(TYPE) -DOLTSM_WERROR=$(WERROR) -DOLTSM_SANITIZE=$(SANITIZE) >/dev/null

build: configure
	@cmake --build $(BUILD) -j$(JOBS)

run: build
	@bash clients/demo.sh $(BUILD) $(LISTEN)

test: build
	@ctest --test-dir $(BUILD) --output-on-failure -j$(JOBS) --timeout 1200

# Long runs (load, large maps, crash loops); see docs/PERFORMANCE.md.
bench: build
	@bash tests/bench/run.sh $(BUILD) full

# Every benchmark once, briefly (CI), so none of them rots.
bench-smoke: build
	@bash tests/bench/run.sh $(BUILD) smoke

# Regenerates the tables and plots of docs/EVALUATION.md.
eval: build
	@bash tests/eval/run.sh $(BUILD)

asan:
	@$(MAKE) test BUILD=build-asan TYPE=RelWithDebInfo SANITIZE=ON

clean:
	rm -rf $(BUILD) build-asan
