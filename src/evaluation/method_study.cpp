#include "compasscal/evaluation/method_study.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <numeric>
#include <random>
#include <stdexcept>
#include <thread>

namespace compasscal {

namespace {

/// SplitMix64: well-mixed seeds from (study seed, trial, stream), so that neighbouring trials are unrelated.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
std::uint64_t trial_seed(std::uint64_t seed, int trial, int stream) {
  return mix(mix(seed) ^ mix(std::uint64_t(trial) * 4 + std::uint64_t(stream)));
}

constexpr int kAll = static_cast<int>(MagStage::kAll);

/// Errors of one calibration on one trial's eval positions.
struct Errors {
  std::vector<double> level, tilted60, all;
};

/// One method on one trial.
struct Outcome {
  bool ok = false;
  std::string failure;
  Errors heading, floor;
  double mag_bias = 0, mag_matrix = 0, inclination = 0, acc_offset = 0, acc_matrix = 0;
  double seconds = 0;
};

bool is_tilted60(const EvaluatedPosition& p) {
  return std::max(std::abs(p.nominal_pitch_deg), std::abs(p.nominal_roll_deg)) == 60.0;
}

double relative_matrix_error(const Mat3& est, const Mat3& truth) {
  const double ee = (est.array() * est.array()).sum();
  const double s = ee > 0 ? (est.array() * truth.array()).sum() / ee : 0.0;  // the best common scale
  return (s * est - truth).norm() / truth.norm();
}

Outcome run_one(const Calibrator& calibrator, const Session& cal_session, const Session& eval_session,
                const Compass& truth) {
  Outcome o;
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationResult r = calibrator.calibrate(cal_session);
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!r.ok()) {
    o.failure = fmt::format("{}: {}", to_string(r.status), r.message);
    return o;
  }
  o.ok = true;
  EvaluationOptions eo;
  eo.truth = &truth;
  eo.eval_phase_only = true;
  const Evaluation ev = evaluate(r.compass, eval_session, eo);
  for (const EvaluatedPosition& p : ev.positions) {
    const double e = p.heading_error_deg[kAll], f = p.true_cal_heading_error_deg;
    o.heading.all.push_back(e);
    o.floor.all.push_back(f);
    if (p.nominal_pitch_deg == 0.0 && p.nominal_roll_deg == 0.0) {
      o.heading.level.push_back(e);
      o.floor.level.push_back(f);
    } else if (is_tilted60(p)) {
      o.heading.tilted60.push_back(e);
      o.floor.tilted60.push_back(f);
    }
  }
  const Mat3 T_true = truth.mag.matrix(), T_est = r.compass.mag.matrix();
  // The bias in the truth's field units, through the true matrix (it does not depend on a method's field
  // unit: hand-held methods take their fitted radius as 1).
  o.mag_bias = (T_true.inverse() * (r.compass.mag.bias_lsb - truth.mag.bias_lsb)).norm();
  o.mag_matrix = relative_matrix_error(T_est, T_true);
  o.inclination = r.compass.field.inclination_deg - truth.field.inclination_deg;
  o.acc_offset = (r.compass.acc.offset_g - truth.acc.offset_g).norm();
  o.acc_matrix = (r.compass.acc.matrix - truth.acc.matrix).norm() / truth.acc.matrix.norm();
  return o;
}

PooledError pool(const std::vector<const std::vector<double>*>& per_trial) {
  PooledError p;
  double sq = 0.0, sum_max = 0.0;
  int trials = 0;
  for (const auto* v : per_trial) {
    if (v->empty()) continue;
    double m = 0.0;
    for (const double e : *v) m = std::max(m, std::abs(e)), sq += e * e;
    p.n += int(v->size());
    p.max = std::max(p.max, m);
    sum_max += m;
    ++trials;
  }
  if (p.n > 0) p.rms = std::sqrt(sq / p.n);
  if (trials > 0) p.mean_max = sum_max / trials;
  return p;
}

double rms_of(const std::vector<double>& v) {
  double s = 0.0;
  for (const double x : v) s += x * x;
  return v.empty() ? 0.0 : std::sqrt(s / double(v.size()));
}

/// "NAME[:ALIGN]" split into the method's name and its alignment ("" when not given).
std::pair<std::string, std::string> split_entry(const std::string& entry) {
  const std::size_t colon = entry.find(':');
  if (colon == std::string::npos) return {entry, ""};
  return {entry.substr(0, colon), entry.substr(colon + 1)};
}

}  // namespace

Compass perturbed_compass(const Compass& base, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto small_rotation = [&](double std_deg) {
    return Mat3(Rz(deg2rad(std_deg * n(rng))) * Ry(deg2rad(std_deg * n(rng))) *
                Rx(deg2rad(std_deg * n(rng))));
  };
  Compass c = base;
  for (int i = 0; i < 3; ++i) {
    const double k = c.mag.sensitivity_lsb_per_unit[i];
    c.mag.sensitivity_lsb_per_unit[i] = k * (1.0 + 0.03 * n(rng));
    c.mag.bias_lsb[i] += 0.1 * std::abs(k) * n(rng);
    c.mag.axes.row(i) = (small_rotation(1.0) * c.mag.axes.row(i).transpose()).normalized().transpose();
  }
  Vec3 acc_scale;
  for (int i = 0; i < 3; ++i) acc_scale[i] = 1.0 + 0.01 * n(rng);
  c.acc.matrix = small_rotation(1.0) * c.acc.matrix * acc_scale.asDiagonal();
  for (int i = 0; i < 3; ++i) c.acc.offset_g[i] += 0.01 * n(rng);
  c.field.inclination_deg = 70.0 * u(rng);
  c.field.declination_deg = 30.0 * u(rng);
  c.name = base.name + " (perturbed)";
  return c;
}

bool is_platform_method(const std::string& method) {
  const MethodInfo* info = find_method(split_entry(method).first);
  return info && info->session == SessionKind::kPlatform;
}

bool StudyOptions::validate(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (methods.empty()) return fail("no methods to compare");
  const auto known = calibration_methods();
  for (const auto& m : methods) {
    const auto [name, align] = split_entry(m);
    if (std::find(known.begin(), known.end(), name) == known.end())
      return fail(fmt::format("'{}' is not a calibration method (one of {})", name, fmt::join(known, ", ")));
    if (!align.empty() && (is_platform_method(name) || (align != "accel" && align != "none")))
      return fail(fmt::format("'{}': only a hand-held method takes an alignment, ':accel' or ':none'", m));
    if (!is_platform_method(m) && !handheld_session)
      return fail(
          fmt::format("'{}' calibrates on a hand-held session, and this build has no hand-held "
                      "simulator",
                      m));
  }
  if (trials < 1) return fail("at least one trial");
  if (threads < 0) return fail("threads must be >= 0");
  if (repeats < 1) return fail("repeats must be >= 1");
  bool eval = false;
  for (const auto& p : plan.positions) eval = eval || p.phase == "eval";
  if (!eval) return fail("the plan has no eval phase to evaluate the calibrations on");
  return true;
}

Study run_study(const Compass& base, const StudyOptions& options) {
  std::string error;
  if (!options.validate(&error)) throw std::invalid_argument(error);
  std::vector<std::unique_ptr<Calibrator>> calibrators;
  for (const auto& m : options.methods) {
    const auto [name, align] = split_entry(m);
    MethodOptions mo = options.method_options;
    if (!align.empty()) mo.handheld.align = handheld_align_from_string(align).value();
    calibrators.push_back(make_calibrator(name, mo, &error));
    if (!calibrators.back()) throw std::invalid_argument(error);
  }
  const int n_methods = int(options.methods.size());
  bool need_handheld = false;
  for (const auto& m : options.methods) need_handheld = need_handheld || !is_platform_method(m);

  Study study;
  study.compass = base.name;
  study.trials = options.trials;
  study.seed = options.seed;
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  study.threads = std::min(options.trials, options.threads > 0 ? options.threads : int(hw));

  std::vector<std::vector<Outcome>> outcomes(std::size_t(options.trials),
                                             std::vector<Outcome>(std::size_t(n_methods)));
  std::vector<int> eval_counts(std::size_t(options.trials), 0);
  std::atomic<int> next{0};
  std::mutex progress_mutex;
  int done = 0;
  std::exception_ptr failure;
  auto worker = [&] {
    while (true) {
      const int t = next++;
      if (t >= options.trials) return;
      try {
        const Compass truth =
            options.perturb ? perturbed_compass(base, trial_seed(options.seed, t, 2)) : base;
        const Session platform =
            simulate(truth, options.plan, {options.repeats, trial_seed(options.seed, t, 0)});
        const Session handheld =
            need_handheld ? options.handheld_session(truth, trial_seed(options.seed, t, 1)) : Session{};
        for (int m = 0; m < n_methods; ++m) {
          const bool on_platform = is_platform_method(options.methods[std::size_t(m)]);
          outcomes[std::size_t(t)][std::size_t(m)] =
              run_one(*calibrators[std::size_t(m)], on_platform ? platform : handheld, platform, truth);
        }
        int n_eval = 0;
        for (const auto& g : group_by_position(platform)) n_eval += g.phase == "eval";
        eval_counts[std::size_t(t)] = n_eval;
      } catch (...) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        if (!failure) failure = std::current_exception();
        next = options.trials;  // stop the others
        return;
      }
      std::lock_guard<std::mutex> lock(progress_mutex);
      ++done;
      if (options.progress) options.progress(done, options.trials);
    }
  };
  std::vector<std::thread> pool_threads;
  for (int i = 1; i < study.threads; ++i) pool_threads.emplace_back(worker);
  worker();
  for (auto& th : pool_threads) th.join();
  if (failure) std::rethrow_exception(failure);
  study.eval_positions = eval_counts.empty() ? 0 : eval_counts.front();

  for (int m = 0; m < n_methods; ++m) {
    MethodStudy ms;
    ms.method = options.methods[std::size_t(m)];
    ms.session = to_string(find_method(split_entry(ms.method).first)->session);
    std::vector<const std::vector<double>*> hl, ht, ha, fl, ft, fa;
    std::vector<double> bias, matrix, incl, acc_off, acc_mat, seconds;
    for (int t = 0; t < options.trials; ++t) {
      const Outcome& o = outcomes[std::size_t(t)][std::size_t(m)];
      if (!o.ok) {
        ++ms.trials_failed;
        if (ms.first_failure.empty()) ms.first_failure = fmt::format("trial {}: {}", t + 1, o.failure);
        continue;
      }
      ++ms.trials_ok;
      hl.push_back(&o.heading.level), ht.push_back(&o.heading.tilted60), ha.push_back(&o.heading.all);
      fl.push_back(&o.floor.level), ft.push_back(&o.floor.tilted60), fa.push_back(&o.floor.all);
      bias.push_back(o.mag_bias), matrix.push_back(o.mag_matrix), incl.push_back(o.inclination);
      acc_off.push_back(o.acc_offset), acc_mat.push_back(o.acc_matrix), seconds.push_back(o.seconds);
    }
    ms.level = pool(hl), ms.tilted60 = pool(ht), ms.all = pool(ha);
    ms.floor_level = pool(fl), ms.floor_tilted60 = pool(ft), ms.floor_all = pool(fa);
    ms.mag_bias_error = rms_of(bias), ms.mag_matrix_error = rms_of(matrix);
    ms.inclination_error_deg = rms_of(incl);
    ms.acc_offset_error_g = rms_of(acc_off), ms.acc_matrix_error = rms_of(acc_mat);
    if (!seconds.empty()) {
      ms.seconds_mean = std::accumulate(seconds.begin(), seconds.end(), 0.0) / double(seconds.size());
      std::nth_element(seconds.begin(), seconds.begin() + std::ptrdiff_t(seconds.size() / 2), seconds.end());
      ms.seconds_median = seconds[seconds.size() / 2];
    }
    study.methods.push_back(std::move(ms));
  }
  return study;
}

}  // namespace compasscal
