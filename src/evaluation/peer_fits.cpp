#include "compasscal/evaluation/peer_fits.hpp"

#include "compasscal/calibration/handheld.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <utility>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

namespace compasscal {
namespace {

PeerFit refused(std::string why) {
  PeerFit f;
  f.message = std::move(why);
  return f;
}

/// P1: the readings' unit per gauss, given or from the readings' spread.
double units_per_gauss(const std::vector<Vec3>& m, const PeerOptions& o) {
  if (std::isfinite(o.units_per_gauss) && o.units_per_gauss > 0.0) return o.units_per_gauss;
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x;
  mean /= double(m.size());
  std::vector<double> r;
  r.reserve(m.size());
  for (const Vec3& x : m) r.push_back((x - mean).norm());
  std::nth_element(r.begin(), r.begin() + long(r.size() / 2), r.end());
  return r[r.size() / 2] / 0.5;
}

/// The symmetric matrix of a diagonal and the off-diagonal (xy, xz, yz), as ArduPilot and PX4 store it.
template <typename T>
Eigen::Matrix<T, 3, 3> symmetric(const T* diag, const T* offdiag) {
  Eigen::Matrix<T, 3, 3> S;
  S << diag[0], offdiag[0], offdiag[1], offdiag[0], diag[1], offdiag[2], offdiag[1], offdiag[2], diag[2];
  return S;
}

/// P2: radius - |S (m - offset)|, the residual of ArduPilot's and PX4's sphere and ellipsoid fits.
struct RadiusResidual {
  Vec3 m;
  template <typename T>
  bool operator()(const T* radius, const T* offset, const T* diag, const T* offdiag, T* r) const {
    const Eigen::Matrix<T, 3, 1> x(T(m.x()) - offset[0], T(m.y()) - offset[1], T(m.z()) - offset[2]);
    r[0] = radius[0] - (symmetric(diag, offdiag) * x).norm();
    return true;
  }
};

struct LmParameters {
  double radius = 0.0;
  Vec3 offset = Vec3::Zero(), diag = Vec3::Ones(), offdiag = Vec3::Zero();
};

/// P2: the sphere fit (radius and offset, S = I) or the ellipsoid fit (offset, diag, offdiag, the radius
/// held) by Levenberg-Marquardt on the samples.
void fit_radius_model(const std::vector<Vec3>& samples, bool ellipsoid, LmParameters* p) {
  ceres::Problem problem;
  for (const Vec3& m : samples)
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<RadiusResidual, 1, 1, 3, 3, 3>(new RadiusResidual{m}), nullptr,
        &p->radius, p->offset.data(), p->diag.data(), p->offdiag.data());
  if (ellipsoid) {
    problem.SetParameterBlockConstant(&p->radius);
  } else {
    problem.SetParameterBlockConstant(p->diag.data());
    problem.SetParameterBlockConstant(p->offdiag.data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 100;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
}

double rms_residual(const std::vector<Vec3>& samples, const PeerFit& f) {
  double ss = 0.0;
  for (const Vec3& m : samples) ss += std::pow(f.radius - f.correct(m).norm(), 2);
  return std::sqrt(ss / double(std::max<std::size_t>(1, samples.size())));
}

/// P3: a live stream's sampling: from reading `*next` on, a reading is kept only farther than
/// `min_distance` from every sample kept, until `count` are kept; `*next` is left after the last reading
/// looked at.
void add_spaced_samples(const std::vector<Vec3>& mag, double min_distance, std::size_t count,
                        std::size_t* next, std::vector<Vec3>* kept) {
  const double d2 = min_distance * min_distance;
  for (; *next < mag.size() && kept->size() < count; ++*next) {
    const Vec3& m = mag[*next];
    if (std::none_of(kept->begin(), kept->end(), [&](const Vec3& k) { return (k - m).squaredNorm() < d2; }))
      kept->push_back(m);
  }
}

PeerFit lm_result(const std::vector<Vec3>& samples, const LmParameters& p, const char* model) {
  PeerFit f;
  f.offset = p.offset;
  f.M = symmetric(p.diag.data(), p.offdiag.data());
  f.radius = p.radius;
  f.samples = int(samples.size());
  f.rms_residual = rms_residual(samples, f);
  f.model = model;
  f.ok = f.M.allFinite() && f.offset.allFinite() && std::isfinite(f.radius);
  if (!f.ok) f.message = "the fit is not finite";
  return f;
}

/// P3: ArduPilot's CompassCalibrator: 300 samples spaced as the vertices of a 300-vertex polyhedron on the
/// sphere of the fitted radius (200 mG at first), a sphere fit, the samples shuffled and thinned with the
/// fitted radius and filled up again to 300 from the stream, a sphere fit again and the 9-parameter ellipsoid
/// fit; accepted where the radius is 150-950 mG, |offset| < 1800 mG, the diagonal 0.2-5, |offdiag| < 1 and
/// the RMS residual <= 16 mG.
PeerFit ardupilot(const std::vector<Vec3>& mag, double gauss, std::uint32_t seed) {
  constexpr std::size_t kSamples = 300;
  const double faces = 2.0 * kSamples - 4.0;
  const double a = 4.0 * M_PI / (3.0 * faces) + M_PI / 3.0;
  const double theta = 0.5 * std::acos(std::cos(a) / (1.0 - std::cos(a)));
  auto spacing = [&](double radius) { return radius * 2.0 * std::sin(theta / 2.0); };
  std::vector<Vec3> s;
  std::size_t next = 0;
  add_spaced_samples(mag, spacing(0.2 * gauss), kSamples, &next, &s);
  auto too_few = [&] {
    return refused(fmt::format("ArduPilot collects {} spaced samples before it fits; the log gives {}",
                               kSamples, s.size()));
  };
  if (s.size() < kSamples) return too_few();
  LmParameters p;
  p.radius = 0.2 * gauss;
  p.offset = std::accumulate(s.begin(), s.end(), Vec3(Vec3::Zero())) / double(s.size());
  fit_radius_model(s, false, &p);
  // Thinned with the fitted radius (in shuffled order, so that neighbours in time are not removed together),
  // then filled up again from the stream.
  std::mt19937 rng(seed);
  std::shuffle(s.begin(), s.end(), rng);
  const double d2 = std::pow(spacing(p.radius), 2);
  for (std::size_t i = 0; i < s.size();) {
    bool near = false;
    for (std::size_t j = 0; j < s.size() && !near; ++j) near = j != i && (s[i] - s[j]).squaredNorm() < d2;
    if (near) {
      s[i] = s.back();
      s.pop_back();
    } else {
      ++i;
    }
  }
  add_spaced_samples(mag, spacing(p.radius), kSamples, &next, &s);
  if (s.size() < kSamples) return too_few();
  fit_radius_model(s, false, &p);
  fit_radius_model(s, true, &p);
  PeerFit f = lm_result(s, p, "sphere, then ellipsoid (offset, diag, offdiag)");
  const bool acceptable = p.radius > 0.15 * gauss && p.radius < 0.95 * gauss &&
                          p.offset.cwiseAbs().maxCoeff() < 1.8 * gauss && p.diag.minCoeff() > 0.2 &&
                          p.diag.maxCoeff() < 5.0 && p.offdiag.cwiseAbs().maxCoeff() < 1.0 &&
                          f.rms_residual <= 0.016 * gauss;
  if (f.ok && !acceptable) {
    f.ok = false;
    f.message = fmt::format("ArduPilot's fit_acceptable fails: radius {:.3f} G, RMS residual {:.4f} G",
                            p.radius / gauss, f.rms_residual / gauss);
  }
  return f;
}

/// P4: PX4's magnetometer calibration: 240 samples, 40 on each of six sides while the vehicle is turned
/// about each, every one at least 5.4 * 0.2 G / sqrt(240) / 3 from every earlier one; a sphere fit of radius
/// 0.2 G at first, then the ellipsoid fit. PX4 only warns of offsets over 1.3 G and non-positive scales.
/// A log has no sides: the samples spaced so over the whole log, 240 of them at an even stride (P4).
PeerFit px4(const std::vector<Vec3>& mag, double gauss) {
  constexpr std::size_t kSamples = 240;
  std::vector<Vec3> spaced;
  std::size_t next = 0;
  add_spaced_samples(mag, 5.4 * 0.2 * gauss / std::sqrt(double(kSamples)) / 3.0, mag.size(), &next, &spaced);
  if (spaced.size() < kSamples)
    return refused(fmt::format("PX4 collects {} spaced samples before it fits; the log gives {}", kSamples,
                               spaced.size()));
  std::vector<Vec3> s;
  for (std::size_t i = 0; i < kSamples; ++i) s.push_back(spaced[i * spaced.size() / kSamples]);
  LmParameters p;
  p.radius = 0.2 * gauss;
  p.offset = std::accumulate(s.begin(), s.end(), Vec3(Vec3::Zero())) / double(s.size());
  fit_radius_model(s, false, &p);
  fit_radius_model(s, true, &p);
  PeerFit f = lm_result(s, p, "sphere, then ellipsoid (offset, diag, offdiag)");
  if (f.ok && p.offset.cwiseAbs().maxCoeff() > 1.3 * gauss) f.message = "PX4 warns: large offsets";
  if (f.ok && (p.radius <= 0.0 || p.diag.minCoeff() <= 0.0)) f.message = "PX4 warns: non-positive scale";
  return f;
}

/// P5: MotionCal's buffer of 650 samples: a sample goes into a free slot or, once the buffer is full, in
/// place of one (chosen at random) of the two closest samples.
std::vector<Vec3> motioncal_buffer(const std::vector<Vec3>& mag, std::uint32_t seed) {
  constexpr std::size_t kSize = 650;
  std::vector<Vec3> b;
  std::vector<double> nn;       // each sample's squared distance to its nearest other
  std::vector<std::size_t> to;  // and which that is
  std::mt19937 rng(seed);
  auto nearest = [&](std::size_t i) {
    nn[i] = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < b.size(); ++j)
      if (j != i && (b[i] - b[j]).squaredNorm() < nn[i]) nn[i] = (b[i] - b[j]).squaredNorm(), to[i] = j;
  };
  for (const Vec3& m : mag) {
    std::size_t slot = b.size();
    if (b.size() < kSize) {
      b.push_back(m);
      nn.push_back(0.0);
      to.push_back(0);
    } else {
      const std::size_t i = std::size_t(std::min_element(nn.begin(), nn.end()) - nn.begin());
      slot = (rng() & 1U) ? i : to[i];
      b[slot] = m;
    }
    nearest(slot);
    for (std::size_t j = 0; j < b.size(); ++j) {
      if (j == slot) continue;
      const double d = (b[j] - b[slot]).squaredNorm();
      if (to[j] == slot || d < nn[j]) {
        if (to[j] == slot && d > nn[j]) {
          nearest(j);
        } else {
          nn[j] = d, to[j] = slot;
        }
      }
    }
  }
  return b;
}

/// P5: the eigenvector of the smallest eigenvalue of the scatter matrix of the design rows `row(x)` (N
/// terms), x in MotionCal's coordinates: offset by the first sample, in units of 50 uT.
template <int N, typename Row>
Eigen::Matrix<double, N, 1> smallest_eigenvector(const std::vector<Vec3>& s, double scale, const Row& row) {
  Eigen::Matrix<double, N, N> S = Eigen::Matrix<double, N, N>::Zero();
  for (const Vec3& m : s) {
    const Eigen::Matrix<double, N, 1> v = row(Vec3((m - s.front()) / scale));
    S += v * v.transpose();
  }
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>>(S).eigenvectors().col(0);
}

/// P5: MotionCal's 10-element fit: the quadric x^T A x + 2 x^T u + c of least algebraic residual with
/// |(A, u, c)| = 1 (the smallest eigenvector of the 10 x 10 scatter matrix), in coordinates offset by the
/// first sample and scaled by 50 uT; A normalised to det 1, invW = A^(1/2), V the centre.
PeerFit motioncal_10(const std::vector<Vec3>& s, double gauss) {
  const Vec3 origin = s.front();
  const double scale = 0.5 * gauss;
  Eigen::Matrix<double, 10, 1> beta = smallest_eigenvector<10>(s, scale, [](const Vec3& x) {
    Eigen::Matrix<double, 10, 1> v;
    v << x.x() * x.x(), 2 * x.x() * x.y(), 2 * x.x() * x.z(), x.y() * x.y(), 2 * x.y() * x.z(), x.z() * x.z(),
        x.x(), x.y(), x.z(), 1.0;
    return v;
  });
  Mat3 A;
  A << beta[0], beta[1], beta[2], beta[1], beta[3], beta[4], beta[2], beta[4], beta[5];
  if (A.determinant() < 0.0) A = -A, beta = -beta;
  const double det = A.determinant();
  PeerFit f;
  f.model = "10-element";
  f.samples = int(s.size());
  if (!(det > 0.0)) return refused("MotionCal's 10-element fit is not an ellipsoid");
  const Vec3 V = -0.5 * A.inverse() * beta.segment<3>(6);
  const double b2 = V.dot(A * V) - beta[9];
  const Mat3 An = A * std::pow(det, -1.0 / 3.0);
  const Eigen::SelfAdjointEigenSolver<Mat3> ea(An);
  if (ea.eigenvalues().minCoeff() <= 0.0) return refused("MotionCal's 10-element fit is not an ellipsoid");
  f.M = ea.operatorSqrt();
  f.offset = origin + scale * V;
  f.radius = std::sqrt(std::abs(b2)) * std::pow(det, -1.0 / 6.0) * scale;
  f.rms_residual = rms_residual(s, f);
  f.ok = f.M.allFinite() && f.offset.allFinite();
  return f;
}

/// P5: MotionCal's 7-element fit (the ellipsoid with its axes along the sensor's: A diagonal) by the same
/// smallest eigenvector, for a buffer of 100-149 samples; its 4-element fit (the sphere, least squares on
/// |m|^2 = 2 V.m + c) below 100.
PeerFit motioncal_small(const std::vector<Vec3>& s, double gauss) {
  PeerFit f;
  f.samples = int(s.size());
  if (s.size() < 100) {
    f.model = "4-element";
    f.ok = fit_sphere(s, &f.offset, &f.radius);
    if (f.ok) f.rms_residual = rms_residual(s, f);
    return f;
  }
  f.model = "7-element";
  const Vec3 origin = s.front();
  const double scale = 0.5 * gauss;
  Eigen::Matrix<double, 7, 1> beta = smallest_eigenvector<7>(s, scale, [](const Vec3& x) {
    Eigen::Matrix<double, 7, 1> v;
    v << x.cwiseProduct(x), x, 1.0;
    return v;
  });
  if (beta[0] * beta[1] * beta[2] < 0.0) beta = -beta;
  const Vec3 a = beta.head<3>();
  if (!(a.minCoeff() > 0.0)) return refused("MotionCal's 7-element fit is not an ellipsoid");
  const Vec3 V = -0.5 * beta.segment<3>(3).cwiseQuotient(a);
  const double det = a.prod(), b2 = a.dot(V.cwiseProduct(V)) - beta[6];
  f.M = (a * std::pow(det, -1.0 / 3.0)).cwiseSqrt().asDiagonal();
  f.offset = origin + scale * V;
  f.radius = std::sqrt(std::abs(b2)) * std::pow(det, -1.0 / 6.0) * scale;
  f.rms_residual = rms_residual(s, f);
  f.ok = f.M.allFinite() && f.offset.allFinite();
  return f;
}

PeerFit motioncal(const std::vector<Vec3>& mag, double gauss, std::uint32_t seed) {
  const std::vector<Vec3> s = motioncal_buffer(mag, seed);
  if (s.size() < 40)
    return refused(fmt::format("MotionCal fits from 40 samples; the log gives {}", s.size()));
  PeerFit f = s.size() >= 150 ? motioncal_10(s, gauss) : motioncal_small(s, gauss);
  if (f.ok && !(f.radius >= 0.15 * gauss && f.radius <= 0.80 * gauss)) {
    f.ok = false;
    f.message =
        fmt::format("MotionCal takes a field of 15-80 uT; the fit gives {:.1f} uT", 100.0 * f.radius / gauss);
  }
  return f;
}

/// P6: Magneto: the ellipsoid of Li and Griffiths on every reading (compasscal's `ellipsoid`, HH3) and
/// the symmetric square root of its matrix.
PeerFit magneto(const std::vector<Vec3>& mag) {
  PeerFit f;
  f.model = "ellipsoid (Li and Griffiths)";
  f.samples = int(mag.size());
  Mat3 Q;
  if (!fit_ellipsoid(mag, &f.offset, &Q)) return refused("Magneto's ellipsoid fit fails on these readings");
  const Eigen::SelfAdjointEigenSolver<Mat3> es(Q);
  if (es.eigenvalues().minCoeff() <= 0.0) return refused("Magneto's fit is not an ellipsoid");
  f.M = es.operatorSqrt();
  f.radius = 1.0;
  f.rms_residual = rms_residual(mag, f);
  f.ok = true;
  return f;
}

}  // namespace

const std::vector<Peer>& peers() {
  static const std::vector<Peer> all = {Peer::kArduPilot, Peer::kPx4, Peer::kMotionCal, Peer::kMagneto};
  return all;
}

std::string_view peer_name(Peer peer) {
  switch (peer) {
    case Peer::kArduPilot:
      return "ardupilot";
    case Peer::kPx4:
      return "px4";
    case Peer::kMotionCal:
      return "motioncal";
    case Peer::kMagneto:
      return "magneto";
  }
  return "?";
}

PeerFit fit_peer(Peer peer, const std::vector<Vec3>& mag, const PeerOptions& options) {
  if (mag.size() < 10) return refused(fmt::format("{} readings: too few for any fit", mag.size()));
  for (const Vec3& m : mag)
    if (!m.allFinite()) return refused("a reading is not finite");
  const double gauss = units_per_gauss(mag, options);
  switch (peer) {
    case Peer::kArduPilot:
      return ardupilot(mag, gauss, options.seed);
    case Peer::kPx4:
      return px4(mag, gauss);
    case Peer::kMotionCal:
      return motioncal(mag, gauss, options.seed);
    case Peer::kMagneto:
      return magneto(mag);
  }
  return refused("unknown peer");
}

}  // namespace compasscal
