// The optional mounting column of the plan and session files (docs/formats.md): absent, every row is in
// mounting 0 and files read and write as before the column existed; present, it round-trips and a name that
// is not a mounting is refused with its file and line.

#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <string>

namespace compasscal {
namespace {

Session read_session_text(const std::string& text) {
  return io::session_from_csv(io::parse_csv(text, "m.csv"));
}

Plan read_plan_text(const std::string& text) {
  return io::plan_from_csv(io::parse_csv(text, "p.csv"));
}

template <class F>
std::string input_error(F&& f) {
  try {
    f();
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

PlanOptions three_mountings() {
  PlanOptions o;
  o.mountings = {"0", "z180", "x180"};
  return o;
}

TEST(MountingCsv, AbsentColumnMeansMountingZeroAndIsNotWritten) {
  const Session s = read_session_text(
      "position,phase,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z\n1,a,0,0,0,1,2,3\n2,a,0,0,90,4,5,6\n");
  for (const Reading& r : s.readings) EXPECT_EQ(r.mounting, "0");
  EXPECT_EQ(io::session_to_csv(s).find("mounting"), std::string::npos);
  const Plan p = default_plan(one_mounting_protocol());
  const std::string text = io::plan_to_csv(p);
  EXPECT_EQ(text.find("mounting"), std::string::npos);
  for (const PlanPosition& pp : read_plan_text(text).positions) EXPECT_EQ(pp.mounting, "0");
}

TEST(MountingCsv, PlanWithMountingsRoundTrips) {
  const Plan p = default_plan(three_mountings());
  const std::string text = io::plan_to_csv(p);
  EXPECT_NE(text.find("\nposition,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg\n"), std::string::npos);
  const Plan back = read_plan_text(text);
  ASSERT_EQ(back.positions.size(), p.positions.size());
  for (std::size_t i = 0; i < p.positions.size(); ++i) {
    EXPECT_EQ(back.positions[i].mounting, p.positions[i].mounting) << i;
    EXPECT_EQ(back.positions[i].phase, p.positions[i].phase) << i;
    EXPECT_EQ(back.positions[i].enc_deg, p.positions[i].enc_deg) << i;
  }
  EXPECT_EQ(io::plan_to_csv(back), text);
}

TEST(MountingCsv, SessionWithMountingsRoundTripsByteForByte) {
  const Session s = simulate(paper_compass(), default_plan(three_mountings()), {2, 5});
  const std::string text = io::session_to_csv(s);
  EXPECT_NE(text.find("\nposition,phase,mounting,enc_x_deg,"), std::string::npos);
  const Session back = read_session_text(text);
  ASSERT_EQ(back.readings.size(), s.readings.size());
  int turned = 0;
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    EXPECT_EQ(back.readings[i].mounting, s.readings[i].mounting) << i;
    turned += back.readings[i].mounting != "0";
  }
  EXPECT_EQ(turned, 2 * 48);  // the 48 designed positions in z180 and x180, 2 readings each
  EXPECT_EQ(io::session_to_csv(back), text);
}

TEST(MountingCsv, EmptyFieldIsMountingZero) {
  const Plan p =
      read_plan_text("position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg\n1,a,,0,0,0\n2,a,z180,0,0,0\n");
  EXPECT_EQ(p.positions[0].mounting, "0");
  EXPECT_EQ(p.positions[1].mounting, "z180");
}

TEST(MountingCsvBadInput, ANameThatIsNotAMountingIsRefusedWithItsLine) {
  const std::string plan_error = input_error([] {
    read_plan_text(
        "# format: compasscal-plan/1\nposition,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg\n"
        "1,a,0,0,0,0\n2,a,z45,0,0,0\n");
  });
  EXPECT_NE(plan_error.find("p.csv:4:"), std::string::npos) << plan_error;
  EXPECT_NE(plan_error.find("'z45'"), std::string::npos) << plan_error;
  EXPECT_NE(plan_error.find("mounting"), std::string::npos) << plan_error;
  const std::string session_error = input_error([] {
    read_session_text(
        "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z\n"
        "1,a,z180,0,0,0,1,2,3\n2,a,upside-down,0,0,0,1,2,3\n");
  });
  EXPECT_NE(session_error.find("m.csv:3:"), std::string::npos) << session_error;
  EXPECT_NE(session_error.find("'upside-down'"), std::string::npos) << session_error;
}

TEST(MountingCsvBadInput, RepeatsOfAPositionInDifferentMountingsAreRefused) {
  const std::string e = input_error([] {
    read_session_text(
        "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z\n"
        "1,a,0,0,0,0,1,2,3\n1,a,z180,0,0,0,1,2,3\n");
  });
  EXPECT_NE(e.find("m.csv:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("mounting z180"), std::string::npos) << e;
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
}

}  // namespace
}  // namespace compasscal
