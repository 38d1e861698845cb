#include "compasscal/core/session.hpp"

#include <Eigen/SVD>

#include <unordered_map>

namespace compasscal {

Vec3 PositionGroup::mean_mag() const {
  Vec3 m = Vec3::Zero();
  for (const Reading* r : readings) m += r->mag;
  return readings.empty() ? m : Vec3(m / double(readings.size()));
}

Vec3 PositionGroup::mean_acc() const {
  Vec3 m = Vec3::Zero();
  for (const Reading* r : readings) m += r->acc;
  return readings.empty() ? m : Vec3(m / double(readings.size()));
}

PooledNoise pooled_noise(const std::vector<PositionGroup>& groups, bool mag) {
  PooledNoise noise;
  for (const PositionGroup& g : groups) {
    const int n = int(g.readings.size());
    if (n < 2) continue;
    const Vec3 mean = mag ? g.mean_mag() : g.mean_acc();
    for (const Reading* r : g.readings) noise.add(mag ? r->mag : r->acc, mean);
    noise.add_group(n);
  }
  return noise;
}

bool PositionGroup::has_reference() const {
  for (const Reading* r : readings)
    if (r->has_reference) return true;
  return false;
}

Mat3 PositionGroup::mean_reference() const {
  Mat3 sum = Mat3::Zero();
  int n = 0;
  for (const Reading* r : readings)
    if (r->has_reference) sum += r->R_ref_b, ++n;
  if (n == 0) return Mat3::Identity();
  if (n == 1) return sum;
  // The rotation nearest the sum (Frobenius): U diag(1, 1, det(U V^T)) V^T of its SVD.
  const Eigen::JacobiSVD<Mat3> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

std::vector<PositionGroup> group_by_position(const Session& session) {
  std::vector<PositionGroup> groups;
  std::unordered_map<int, std::size_t> index;
  for (const Reading& r : session.readings) {
    auto [it, inserted] = index.try_emplace(r.position, groups.size());
    if (inserted) {
      PositionGroup g;
      g.position = r.position;
      g.phase = r.phase;
      g.enc_deg = r.enc_deg;
      g.mounting = r.mounting;
      groups.push_back(std::move(g));
    }
    groups[it->second].readings.push_back(&r);
  }
  return groups;
}

}  // namespace compasscal
