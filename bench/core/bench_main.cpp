// The one main() of the Google Benchmark binary vtvl_bench.
#include <benchmark/benchmark.h>

BENCHMARK_MAIN();
