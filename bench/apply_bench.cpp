// Using a calibration: the batch heading API in readings per second on one core (exact and fast
// arithmetic, beside the corrections alone), and `compasscal apply` end to end on a generated session of
// --rows readings (default 1 M; the demo's readings repeated) beside a plain parse of the same file by the
// same CSV reader, with the peak resident memory of each (getrusage ru_maxrss) as a counter.
//
//   build/bin/compasscal_bench --benchmark_filter='Batch|Apply|Parse'
//
// The file and the calibration are written to the temporary directory and removed at the end.

#include "compasscal/core/batch.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/csv_stream.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace compasscal {
namespace {

constexpr std::int64_t kRows = 1'000'000;

const Session& demo_session() {
  static const Session s = simulate(paper_compass(), default_plan(one_mounting_protocol()), {5, 1});
  return s;
}

/// The generated session and calibration files, removed when the program ends.
struct Files {
  std::filesystem::path session, cal;
  Files() {
    const auto dir = std::filesystem::temp_directory_path();
    const std::string tag = std::to_string(::getpid());
    session = dir / ("compasscal-bench-" + tag + ".csv");
    cal = dir / ("compasscal-bench-" + tag + ".json");
    std::ofstream(cal) << io::compass_to_json(paper_compass());
    const std::string text = io::session_to_csv(demo_session());
    const std::size_t body = text.find("\nposition,") + 1;
    const std::size_t rows_start = text.find('\n', body) + 1;
    std::ofstream out(session, std::ios::binary);
    out << text.substr(0, rows_start);
    const std::string rows = text.substr(rows_start);
    const std::int64_t per_copy = std::int64_t(demo_session().readings.size());
    std::int64_t n = 0;
    for (; n + per_copy <= kRows; n += per_copy) out << rows;
    for (std::size_t pos = 0; n < kRows; ++n) {  // the last, partial copy
      const std::size_t nl = rows.find('\n', pos);
      out << rows.substr(pos, nl - pos + 1);
      pos = nl + 1;
    }
  }
  ~Files() {
    std::error_code ec;
    std::filesystem::remove(session, ec);
    std::filesystem::remove(cal, ec);
  }
};
const Files& files() {
  static const Files f;
  return f;
}

double max_rss_mb(int who) {
  rusage u{};
  ::getrusage(who, &u);
  return double(u.ru_maxrss) / 1024.0;  // kB on Linux
}

double cpu_s(int who) {
  rusage u{};
  ::getrusage(who, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void BatchBench(benchmark::State& state, BatchArithmetic arithmetic) {
  const Session& s = demo_session();
  std::vector<Vec3> mag, acc;
  for (const Reading& r : s.readings) {
    mag.push_back(r.mag);
    acc.push_back(r.acc);
  }
  std::vector<HeadingSolution> out(mag.size());
  const HeadingBatch batch(paper_compass(), MagStage::kAll, arithmetic);
  for (auto _ : state) {
    batch.solve(mag, acc, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(mag.size()));
}
void BM_BatchExact(benchmark::State& state) {
  BatchBench(state, BatchArithmetic::kExact);
}
void BM_BatchFast(benchmark::State& state) {
  BatchBench(state, BatchArithmetic::kFast);
}
BENCHMARK(BM_BatchExact);
BENCHMARK(BM_BatchFast);

/// The two corrections alone (f_b = A raw + A0, h_b = C (raw - b)) and no angles: the floor of the
/// arithmetic.
void BM_BatchCorrectionsOnly(benchmark::State& state) {
  const Session& s = demo_session();
  const Compass cal = paper_compass();
  const Mat3 C = (cal.mag.axes * cal.mag.soft_iron).inverse() *
                 Mat3(cal.mag.sensitivity_lsb_per_unit.cwiseInverse().asDiagonal());
  std::vector<Vec3> h(s.readings.size()), f(s.readings.size());
  for (auto _ : state) {
    for (std::size_t i = 0; i < s.readings.size(); ++i) {
      h[i] = C * (s.readings[i].mag - cal.mag.bias_lsb);
      f[i] = cal.acc.matrix * s.readings[i].acc + cal.acc.offset_g;
    }
    benchmark::DoNotOptimize(h.data());
    benchmark::DoNotOptimize(f.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(s.readings.size()));
}
BENCHMARK(BM_BatchCorrectionsOnly);

#ifdef COMPASSCAL_CLI  // the tool is built (COMPASSCAL_BUILD_APPS)
/// `compasscal apply --cal CAL SESSION --out /dev/null`, the tool itself; the counter is its peak memory.
void BM_ApplyEndToEnd(benchmark::State& state) {
  const Files& f = files();
  const std::string cmd = "'" COMPASSCAL_CLI "' apply --cal '" + f.cal.string() + "' '" + f.session.string() +
                          "' --out /dev/null";
  const double cpu_before = cpu_s(RUSAGE_CHILDREN);
  for (auto _ : state)
    if (std::system(cmd.c_str()) != 0) state.SkipWithError("compasscal apply failed");
  // The tool's own CPU time (user + system), which a machine shared with other work does not inflate.
  const double cpu = (cpu_s(RUSAGE_CHILDREN) - cpu_before) / double(state.iterations());
  state.counters["tool_cpu_s"] = cpu;
  state.counters["rows_per_tool_cpu_s"] = double(kRows) / cpu;
  state.SetItemsProcessed(state.iterations() * kRows);
  state.SetBytesProcessed(state.iterations() * std::int64_t(std::filesystem::file_size(f.session)));
  state.counters["rows"] = double(kRows);
  state.counters["peak_rss_MB"] = max_rss_mb(RUSAGE_CHILDREN);
}
BENCHMARK(BM_ApplyEndToEnd)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
#endif

/// The same file read by the same reader (io::CsvStreamReader), the six sensor fields parsed, nothing solved
/// or written: what apply costs beyond reading. The counter is this process's peak memory.
void BM_ParseOnly(benchmark::State& state) {
  const Files& f = files();
  for (auto _ : state) {
    io::CsvStreamReader in(f.session.string());
    const auto& h = in.table().header;
    int col[6];
    const char* names[6] = {"mag_x", "mag_y", "mag_z", "acc_x", "acc_y", "acc_z"};
    for (int i = 0; i < 6; ++i) col[i] = int(std::find(h.begin(), h.end(), names[i]) - h.begin());
    std::vector<std::string_view> fields;
    double sum = 0.0;
    std::int64_t n = 0;
    while (in.read_block()) {
      std::size_t line = 0;
      while (in.next_row(fields, line)) {
        for (int i = 0; i < 6; ++i) sum += io::parse_number(fields[std::size_t(col[i])], "", line, names[i]);
        ++n;
      }
    }
    benchmark::DoNotOptimize(sum);
    if (n != kRows) state.SkipWithError("wrong row count");
  }
  state.SetItemsProcessed(state.iterations() * kRows);
  state.counters["peak_rss_MB"] = max_rss_mb(RUSAGE_SELF);
}
BENCHMARK(BM_ParseOnly)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

}  // namespace
}  // namespace compasscal
