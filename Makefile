# vtvl: the README's commands. Each target does its own set-up on a fresh
# Debian machine: apt packages where missing, a .venv, the package built in it.
SHELL := /bin/bash
PY := .venv/bin/python
JOBS ?= $(shell nproc)
CORE_SRC := $(shell find core CMakeLists.txt -name '*.cpp' -o -name '*.hpp' -o -name '*.h' -o -name 'CMakeLists.txt' 2>/dev/null) $(wildcard schemas/lcm/*.lcm)
TEST_SRC := $(wildcard tests/core/*.cpp)
BENCH_SRC := $(wildcard bench/core/*.cpp)

.PHONY: all setup deps venv demo test test-full test-core test-asan test-python bench clean

all: venv

deps:
	@bash tools/install-deps.sh

.venv/.deps: pyproject.toml tools/install-deps.sh
	@bash tools/install-deps.sh
	@test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip
	# numpy before the build: the stub generator imports the built extension, which imports numpy
	$(PY) -m pip install -q scikit-build-core nanobind numpy
	mkdir -p build && flock build/.pip.lock $(PY) -m pip install -q -e '.[dev]' --no-build-isolation
	@touch $@

# Rebuild the extension whenever a core or binding source changes.
.venv/.built: .venv/.deps $(CORE_SRC)
	mkdir -p build && flock build/.pip.lock $(PY) -m pip install -q -e '.[dev]' --no-build-isolation --no-deps
	@touch $@

venv setup: .venv/.built

build/core/build.ninja: .venv/.deps CMakeLists.txt
	cmake -S . -B build/core -G Ninja -DCMAKE_BUILD_TYPE=Release

test-core: build/core/build.ninja
	cmake --build build/core -j $(JOBS)
	cd build/core && ctest --output-on-failure -j $(JOBS)

build/asan/build.ninja: .venv/.deps CMakeLists.txt
	cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVTVL_SANITIZE=ON -DVTVL_BUILD_BENCH=OFF

test-asan: build/asan/build.ninja
	cmake --build build/asan -j $(JOBS) --target vtvl_tests
	cd build/asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j $(JOBS)

test-python: .venv/.built
	$(PY) -m pytest -q $(wildcard tests/python tests/service tests/e2e tests/ui tests/independent)

test: test-core test-asan test-python

test-full: test
	VTVL_TEST_FULL=1 $(PY) -m pytest -q $(wildcard tests/python tests/service tests/e2e tests/ui tests/independent)

demo: .venv/.built
	.venv/bin/vtvl demo

bench: build/core/build.ninja .venv/.built
	cmake --build build/core -j $(JOBS) --target vtvl_bench
	$(PY) -m vtvl.bench

clean:
	rm -rf build .venv
