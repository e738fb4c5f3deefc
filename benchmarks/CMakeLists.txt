# benchmarks: added with the runtime
