#include "compasscal/core/session.hpp"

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
