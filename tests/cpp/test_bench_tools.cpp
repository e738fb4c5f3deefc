// The benchmark harness's own pieces: percentiles as numpy computes them, and the fairness of
// the PyTorch child process's environment (the OpenBLAS variables removed for it only).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "pytorch_runner.h"
#include "timing.h"

namespace fs = std::filesystem;
using occwm::bench::summarize;

TEST(BenchTiming, PercentilesInterpolateLikeNumpy) {
  // numpy.percentile([1..10], q): 50 -> 5.5, 90 -> 9.1, 99 -> 9.91
  std::vector<double> v = {10, 9, 8, 7, 6, 5, 4, 3, 2, 1};
  auto s = summarize(v);
  EXPECT_EQ(s.n, 10);
  EXPECT_DOUBLE_EQ(s.p50, 5.5);
  EXPECT_NEAR(s.p90, 9.1, 1e-12);
  EXPECT_NEAR(s.p99, 9.91, 1e-12);
  EXPECT_DOUBLE_EQ(s.min, 1);
  EXPECT_DOUBLE_EQ(s.max, 10);
  EXPECT_DOUBLE_EQ(s.mean, 5.5);
  EXPECT_EQ(summarize({}).n, 0);
  EXPECT_DOUBLE_EQ(summarize({3.0}).p99, 3.0);
}

TEST(BenchTiming, TimeOpRunsWarmupAndReps) {
  int calls = 0;
  auto s = occwm::bench::time_op([&] { ++calls; }, 2, 5);
  EXPECT_EQ(calls, 7);
  EXPECT_EQ(s.n, 5);
  EXPECT_GE(s.min, 0.0);
}

// A stand-in for the interpreter: records its environment and arguments as the JSON result.
TEST(BenchPytorchRunner, ChildGetsNoOpenblasOverridesAndTheThreadCount) {
  const fs::path dir = fs::temp_directory_path() / "occwm-test-bench-runner";
  fs::create_directories(dir);
  const fs::path fake = dir / "fake_python.sh";
  {
    std::ofstream f(fake);
    f << "#!/bin/sh\n"
         "# args: script --export E --sequence S --threads N --warmup W --reps R --json OUT\n"
         "out=\"\"; prev=\"\"\n"
         "for a in \"$@\"; do [ \"$prev\" = \"--json\" ] && out=\"$a\"; prev=\"$a\"; done\n"
         "printf '{\"coretype\": \"%s\", \"l2\": \"%s\", \"omp\": \"%s\", \"pp\": \"%s\", \"argc\": %d}' "
         "\"${OPENBLAS_CORETYPE-unset}\" \"${OPENBLAS_L2_SIZE-unset}\" \"${OMP_NUM_THREADS-unset}\" "
         "\"$PYTHONPATH\" $# > \"$out\"\n";
  }
  fs::permissions(fake, fs::perms::owner_all);
  ::setenv("OPENBLAS_CORETYPE", "Haswell", 1);
  ::setenv("OPENBLAS_L2_SIZE", "1048576", 1);
  occwm::bench::PytorchRequest req;
  req.python = fake;
  req.script = "bench.py";
  req.python_path = "/src/tools/python";
  req.export_dir = "exp";
  req.sequence = "seq.occseq";
  req.threads = 2;
  auto j = occwm::bench::run_pytorch(req);
  EXPECT_EQ(j["coretype"], "unset");
  EXPECT_EQ(j["l2"], "unset");
  EXPECT_EQ(j["omp"], "2");
  EXPECT_EQ(j["pp"].get<std::string>().rfind("/src/tools/python", 0), 0u);
  EXPECT_EQ(j["argc"], 15);  // the script and 7 option pairs
  // The parent keeps its own settings.
  EXPECT_STREQ(std::getenv("OPENBLAS_CORETYPE"), "Haswell");
  fs::remove_all(dir);
}

TEST(BenchPytorchRunner, FailureReportsTheChildOutput) {
  occwm::bench::PytorchRequest req;
  req.python = "/bin/sh";
  req.script = "-c";  // "sh -c --export ..." fails: the message carries the status and output
  try {
    occwm::bench::run_pytorch(req);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("PyTorch benchmark failed"), std::string::npos);
  }
}
