// A consumer of compasscal::io without the calibration layers (tests/package/component/): a session of the
// built-in paper compass (read by name, as a compass file is) held level at four headings, written to a file
// atomically, read back, and the heading of each reading solved. Exits non-zero when the file does not read
// back or a heading is wrong.
#include <compasscal/core/heading.hpp>
#include <compasscal/core/rotation.hpp>
#include <compasscal/io/compass_json.hpp>
#include <compasscal/io/csv.hpp>
#include <compasscal/io/files.hpp>

#include <cmath>
#include <cstdio>
#include <string>

int main(int argc, char** argv) {
  using namespace compasscal;
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer <scratch folder>\n");
    return 2;
  }
  const Compass compass = io::read_compass("paper");
  const double headings_deg[] = {0.0, 90.0, 180.0, 270.0};
  Session session;
  session.has_acc = true;
  session.metadata["format"] = "compasscal-session/1";
  for (const double heading_deg : headings_deg) {
    const Mat3 R_l_b = Rz(deg2rad(heading_deg + compass.field.declination_deg));
    Reading r;
    r.mag = compass.mag.distort(R_l_b.transpose() * compass.field.H_l());
    r.acc = compass.acc.raw_from_specific_force(specific_force_at_rest(R_l_b));
    session.readings.push_back(r);
  }
  const std::string path = std::string(argv[1]) + "/session.csv";
  io::write_text_atomically(path, io::session_to_csv(session));
  const Session back = io::read_session(path);
  if (back.readings.size() != session.readings.size()) return 1;
  bool right = true;
  for (std::size_t i = 0; i < back.readings.size(); ++i) {
    const HeadingSolution h = solve_heading(compass, back.readings[i].mag, back.readings[i].acc);
    std::printf("heading_deg=%.9f\n", h.heading_deg);
    right = right && std::abs(wrap_deg_180(h.heading_deg - headings_deg[i])) < 1e-6;
  }
  return right ? 0 : 1;
}
