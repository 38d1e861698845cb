// The library in a dozen lines: read a session file, calibrate it, check the status, and the heading of
// every reading in a batch (the README's C++ example is the part between the markers, compared by a test).
// Usage: example_headings SESSION.csv [METHOD]   (METHOD: error-separation by default; `compasscal calibrate
// --help` lists them)
#include <compasscal/calibration/methods.hpp>
#include <compasscal/core/batch.hpp>
#include <compasscal/io/csv.hpp>

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

int run(const char* path, const std::string& method) {
  // README: begin
  using namespace compasscal;
  const Session session = io::read_session(path);  // a bad file throws io::InputError (file, line, problem)
  std::string error;
  const auto calibrator = make_calibrator(method, MethodOptions{}, &error);  // nullptr: `error` says why
  if (!calibrator) return std::fprintf(stderr, "%s\n", error.c_str()), 2;
  const CalibrationResult cal = calibrator->calibrate(session);
  if (!cal.ok()) return std::fprintf(stderr, "%s: %s\n", to_string(cal.status), cal.message.c_str()), 1;

  std::vector<Vec3> mag, acc;
  for (const Reading& r : session.readings) mag.push_back(r.mag), acc.push_back(r.acc);
  std::vector<HeadingSolution> out(mag.size());
  HeadingBatch(cal.compass).solve(mag, acc, out);  // heading_deg, pitch_deg, roll_deg of every reading
  // README: end
  std::printf("%s: %zu readings, the first at heading %.3f deg (pitch %.3f, roll %.3f)\n", method.c_str(),
              out.size(), out.front().heading_deg, out.front().pitch_deg, out.front().roll_deg);
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: example_headings SESSION.csv [METHOD]\n");
    return 2;
  }
  try {
    return run(argv[1], argc > 2 ? argv[2] : "error-separation");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
