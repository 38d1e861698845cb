// The station layer without the command-line tool: the simulated table, the stream's line format, the
// session writer's crash repair and the batch's drift test.

#include "compasscal/core/model.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/sim/simulator.hpp"
#include "compasscal/sim/station_sim.hpp"
#include "compasscal/station/batch.hpp"
#include "compasscal/station/session_writer.hpp"
#include "station/stream_format.hpp"
#include "support/cli.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace compasscal {
namespace {

using test::ScratchDir;

TEST(StationSimulator, TravelsOvershootsAndComesToRest) {
  Compass c = paper_compass();
  StationSimOptions o;
  StationSimulator sim(c, o);
  const Vec3 target(0.0, -45.0, 90.0);
  const double arrival = sim.move_to(0.0, target);
  EXPECT_NEAR(arrival, 90.0 / o.slew_deg_per_s, 1e-12);  // the largest stage's travel at the slew rate
  // Halfway the table is moving; just after arrival it has overshot in the direction of the move.
  EXPECT_GT(std::abs(sim.sample(arrival / 2).enc_deg.z() - 90.0), 10.0);
  double beyond = 0.0;
  for (double t = arrival; t < arrival + o.ring_period_s; t += 0.01)
    beyond = std::max(beyond, sim.sample(t).enc_deg.z() - 90.0);
  EXPECT_GT(beyond, 0.1);
  // At rest after a few ring times: the encoders at the command, the sensors the static model's.
  const double rest = arrival + 10.0 * o.ring_time_s;
  Vec3 mag = Vec3::Zero();
  const int n = 400;
  for (int k = 0; k < n; ++k) {
    const StationSample s = sim.sample(rest + 0.05 * k);
    EXPECT_NEAR((s.enc_deg - target).cwiseAbs().maxCoeff(), 0.0, 1e-3);
    mag += s.mag / n;
  }
  const Vec3 ideal = c.mag.distort(true_R_l_b(c, target, "0", o.seed).transpose() * c.field.H_l());
  EXPECT_LT((mag - ideal).cwiseAbs().maxCoeff(), 5.0 * c.mag.noise_lsb / std::sqrt(double(n)) + 0.5);
}

TEST(StationSimulator, DisturbsTheFieldAtTheChosenMove) {
  Compass c = paper_compass();
  c.mag.noise_lsb = c.acc.noise_lsb = 0.0;
  c.mag.resolution_lsb = c.acc.resolution_lsb = 0.0;
  StationSimOptions o;
  o.disturb_move = 2;
  StationSimulator sim(c, o);
  const double a1 = sim.move_to(0.0, Vec3(0, 0, 30));
  const Vec3 before = sim.sample(a1 + 2.0).mag;
  const double a2 = sim.move_to(a1 + 3.0, Vec3(0, 0, 30));
  const Vec3 during = sim.sample(a2 + o.disturb_delay_s + 1.0).mag;
  const Vec3 after = sim.sample(a2 + o.disturb_delay_s + o.disturb_seconds + 1.0).mag;
  const double k = c.mag.sensitivity_lsb_per_unit.mean();
  EXPECT_NEAR((during - before).norm() / k, o.disturb_size, 0.01);
  EXPECT_NEAR((after - before).norm(), 0.0, 1e-6);
}

TEST(StreamFormat, ReadsAnotherToolsColumnsAndUnits) {
  io::SessionReadOptions o;
  o.columns = io::ColumnMapping::parse("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az");
  o.acc_scale = *io::acc_unit_scale("m/s2");
  o.acc_convention = io::AccConvention::kGravity;
  const station::StreamFormat f("time,mx,my,mz,ax,ay,az", o, "dev", 3);
  EXPECT_FALSE(f.has_enc());
  const station::StreamReading r = f.parse("0.5, 1, 2, 3, 0, 0, 9.80665", 4);
  EXPECT_EQ(r.mag, Vec3(1, 2, 3));
  EXPECT_NEAR(r.acc.z(), -1.0, 1e-15);  // gravity +1 g down is specific force -1 g
  try {
    f.parse("0.5,1,2,nan,0,0,1", 9);
    FAIL();
  } catch (const io::InputError& e) {
    EXPECT_STREQ(e.what(), "dev:9: column 'mz': 'nan' is not a finite number");
  }
  EXPECT_THROW(station::StreamFormat("mx,my,mz,ax,ay,az", {}, "dev", 1), io::InputError);  // unmapped
  EXPECT_THROW(station::StreamFormat("mag_x,mag_y,mag_z", {}, "dev", 1), io::InputError);  // no acc
  EXPECT_EQ(station::classify_line("AT 1 2 3"), station::LineKind::kReply);
  EXPECT_EQ(station::classify_line("-0.5,1"), station::LineKind::kData);
  EXPECT_EQ(station::classify_line("OK?"), station::LineKind::kOther);
}

std::vector<Reading> rows_of(int position, int n, double base) {
  std::vector<Reading> v;
  for (int k = 0; k < n; ++k) {
    Reading r;
    r.position = position;
    r.phase = "design";
    r.mounting = position > 2 ? "z180" : "0";
    r.enc_deg = Vec3(0, 0, 10.0 * position);
    r.mag = Vec3(base + k, 2, 3);
    r.acc = Vec3(0, 0, -1000);
    v.push_back(r);
  }
  return v;
}

TEST(SessionWriter, ResumeCutsWhatACrashTore) {
  ScratchDir dir;
  const std::string path = dir.file("session.csv");
  Plan plan;
  for (int p = 1; p <= 4; ++p)
    plan.positions.push_back({p, "design", Vec3(0, 0, 10.0 * p), p > 2 ? "z180" : "0"});
  {
    station::SessionWriter w =
        station::SessionWriter::create(path, {{"plan", "p.csv"}, {"repeats", "3"}}, true);
    w.append(rows_of(1, 3, 100));
    w.append(rows_of(3, 3, 300));
    EXPECT_THROW(station::SessionWriter::create(path, {}, true), io::InputError);  // never overwritten
  }
  // A crash in the middle of position 2: one whole row and a torn one.
  const std::string torn = station::session_rows(rows_of(2, 3, 200), true);
  {
    std::ofstream(path, std::ios::app)
        << torn.substr(0, torn.find('\n') + 1) << torn.substr(torn.find('\n') + 1, 9);
  }
  station::SessionWriter w = station::SessionWriter::resume(path, plan, 3, {{"plan", "p.csv"}});
  EXPECT_EQ(w.complete(), (std::set<int>{1, 3}));
  ASSERT_EQ(w.repairs().size(), 2u);  // the torn line, and position 2's lone row
  const Session s = io::read_session(path);
  EXPECT_EQ(s.readings.size(), 6u);
  EXPECT_EQ(s.readings.back().mounting, "z180");
  EXPECT_EQ(s.metadata.at("repeats"), "3");
  w.append(rows_of(2, 3, 200));
  w.remove_positions({1});
  EXPECT_EQ(io::read_session(path).readings.size(), 6u);
  EXPECT_EQ(w.complete(), (std::set<int>{2, 3}));
  // Another plan's session is refused, not mixed into.
  EXPECT_THROW(station::SessionWriter::resume(path, plan, 3, {{"plan", "other.csv"}}), io::InputError);
}

/// A batch of base-tilt estimates with the joint fit's standard error, drifting by `drift` over the batch.
station::Trend tilt_trend(double drift, double sigma, std::mt19937_64& rng, int units = 30) {
  std::normal_distribution<double> n(0.0, sigma);
  std::vector<double> v, sd;
  for (int k = 0; k < units; ++k) {
    v.push_back(0.005 + drift * k / (units - 1) + n(rng));
    sd.push_back(sigma);
  }
  station::BatchLog log;
  log.header = {"unit", "verdict", "platform_base_tilt_x_deg", "platform_base_tilt_x_std_deg"};
  for (int k = 0; k < units; ++k)
    log.rows.push_back({{"unit", std::to_string(k)},
                        {"verdict", "pass"},
                        {"platform_base_tilt_x_deg", std::to_string(v[std::size_t(k)])},
                        {"platform_base_tilt_x_std_deg", std::to_string(sd[std::size_t(k)])}});
  const station::BatchSummary s = station::summarise_batch(log);
  return s.trends.at(0);
}

TEST(Batch, SeesADriftingTableAndNoDriftOnASteadyOne) {
  // The joint fit's standard error of the base tilt on the default protocol: 0.0013 deg (docs/station.md,
  // measured on a station run of the paper's compass).
  const double sigma = 0.0013;
  std::mt19937_64 rng(7);
  int false_alarms = 0;
  for (int b = 0; b < 200; ++b) false_alarms += tilt_trend(0.0, sigma, rng).alarm;
  EXPECT_LE(false_alarms, 2);
  int seen = 0, first_sum = 0;
  for (int b = 0; b < 50; ++b) {
    const station::Trend t = tilt_trend(0.02, sigma, rng);
    if (t.alarm) {
      ++seen;
      first_sum += t.first_alarm_units;
    }
  }
  EXPECT_GE(seen, 48);
  EXPECT_LT(first_sum / std::max(seen, 1), 30);
}

}  // namespace
}  // namespace compasscal
