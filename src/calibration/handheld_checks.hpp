#pragma once
// Checks with reasons for hand-held sessions (docs/method-handheld-checks.md): pure functions on a
// Session and on vectors the caller has already calibrated, so that every hand-held method (sphere,
// ellipsoid, ellipsoid-ml, the accelerometer-aided alignment, auto) can call them before and after its fit.
//
// Frames and units: docs/conventions.md. Body frame b: x forward, y right, z down (C1). Field vectors h_b in
// any unit (only directions and ratios are used: no field range is assumed); the accelerometer as specific
// force f_b (C7: -1 g on z when level), in g or any unit (only directions and ratios are used).
//
// Each check returns its figures and, when the data fail it, a CheckFinding: the CalibrationStatus a method
// refuses with, a StatusHint (line, parameter) and a message that says what is wrong and what to do. A method
// with a robust loss may take a disturbance finding as a note instead of a refusal; the choice is the
// method's.
//
// Every per-reading vector argument (directions, h_b, f_b) is parallel to session.readings (one entry per
// reading, in the same order). Preconditions (a programmer error otherwise): those sizes agree.

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/core/session.hpp"

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// A reason a hand-held session cannot determine (or disturbs) a calibration.
struct CheckFinding {
  CalibrationStatus status = CalibrationStatus::kInsufficientData;
  StatusHint hint;
  std::string message;
};

// ---- coverage of directions -------------------------------------------------------------------------------

/// The sphere of directions cut into the 80 nearly equal triangular cells of an icosahedron whose faces are
/// each split into four (a geodesic partition; each cell about 26 deg across). A direction belongs to the
/// cell whose centre is nearest.
struct CoverageOptions {
  int min_per_cell = 1;         ///< readings a cell needs to count as covered
  double required_score = 0.5;  ///< the fraction of cells below which coverage_finding refuses
  std::size_t max_advice = 4;   ///< at most this many missing regions put in words
};

/// One region of uncovered cells (adjacent cells joined), with what a person does to fill it.
struct MissingRegion {
  Vec3 direction_b = Vec3::Zero();  ///< mean direction of the region's cell centres, unit vector in b
  int cells = 0;
  std::string advice;  ///< e.g. "turn it nose down", "roll it onto its left side"
};

struct DirectionCoverage {
  int cells = 0;                       ///< cells of the partition (80)
  int cells_hit = 0;                   ///< cells with at least min_per_cell directions
  double score = 0.0;                  ///< cells_hit / cells, 0..1
  std::vector<MissingRegion> missing;  ///< largest first
};

/// What the directions are, which decides the words of the advice.
enum class DirectionKind {
  kDown,   ///< the direction of gravity (down) in b, i.e. -f_b / |f_b|: "turn it nose down"
  kField,  ///< the field's direction in b, h_b / |h_b|: "point its nose along the field"
};

/// The partition's 80 cell centres (unit vectors), and the cell of a unit vector: the centre nearest to it
/// (the first of equals), found through a cube map of candidate cells (docs/method-handheld-checks.md K1).
const std::vector<Vec3>& coverage_cell_centres();
int coverage_cell(const Vec3& u);

/// Coverage of unit (or any non-zero) vectors in b; zero vectors are ignored.
DirectionCoverage direction_coverage(const std::vector<Vec3>& directions_b, DirectionKind kind,
                                     const CoverageOptions& options = {});

/// The advice for one missing direction of `kind`, in words a person can act on. For kDown: the part of the
/// case that must point down ("nose down", "onto its left side", "upside down", ...); for kField: the part
/// of the case that must point along the field (toward magnetic north and down at the dip angle).
std::string direction_advice(const Vec3& direction_b, DirectionKind kind);

/// kInsufficientData, with the missing regions' advice, when coverage.score < options.required_score.
std::optional<CheckFinding> coverage_finding(const DirectionCoverage& coverage, DirectionKind kind,
                                             const CoverageOptions& options = {});

// ---- too few samples --------------------------------------------------------------------------------------

/// Samples needed for a model of P parameters: at least `per_parameter` x P and P + 1 (with fewer, the
/// residuals have too few degrees of freedom to estimate the noise, and so the standard errors).
struct SampleCountLimits {
  double per_parameter = 3.0;
};
/// kInsufficientData when `samples` is below the limit, naming the model.
std::optional<CheckFinding> too_few_samples(std::size_t samples, int parameters, const std::string& model,
                                            const SampleCountLimits& limits = {});

// ---- segments of readings ---------------------------------------------------------------------------------

/// A run of consecutive readings (indices into session.readings), with its source lines and times.
struct ReadingSegment {
  std::size_t first = 0, last = 0;            ///< indices, inclusive
  std::size_t line_first = 0, line_last = 0;  ///< source lines (0 when not read from a file)
  double t_first_s = 0.0, t_last_s = 0.0;     ///< times, NaN without a time column
  std::size_t count() const { return last - first + 1; }
  /// "between t = 12.3 s and 14.1 s (lines 620-710)", "on lines 620-710", or "at readings 10-20".
  std::string where() const;
};

/// Outlying readings of one scalar per reading (the field magnitude, the dip angle): a reading is outlying
/// when it lies more than `k_sigma` robust standard deviations (1.4826 x the median absolute deviation) from
/// the median; outlying readings no more than `max_gap` readings apart form one segment.
struct SpreadLimits {
  double k_sigma = 5.0;
  std::size_t max_gap = 3;
  /// The relative robust spread (robust std / |median|) of the field magnitude above which the
  /// constant-field model does not hold at all (a poor calibration or a disturbance throughout).
  double max_relative_spread = 0.05;
  /// For the dip angle, the robust spread (deg) above which it varies beyond noise throughout.
  double max_dip_spread_deg = 2.0;
  /// A segment is named only when it has at least this many readings (a single glitch is not a disturbance).
  std::size_t min_segment = 2;
};

struct SpreadCheck {
  double median = 0.0;
  double robust_std = 0.0;               ///< 1.4826 x median absolute deviation
  double std = 0.0;                      ///< plain sample standard deviation
  std::size_t outliers = 0;              ///< readings beyond k_sigma
  std::vector<ReadingSegment> segments;  ///< runs of outliers, worst (largest summed excess) first
  std::optional<CheckFinding> finding;
};

/// Field magnitude |h_b| beyond the constant-field model: kDisturbed when the relative robust spread exceeds
/// max_relative_spread, or when a segment of outliers is found ("a moving disturbance between t = 12.3 s and
/// 14.1 s (lines 620-710)"). `h_b` are calibrated field vectors, one per reading.
SpreadCheck field_magnitude_check(const Session& session, const std::vector<Vec3>& h_b,
                                  const SpreadLimits& limits = {});

/// The dip angle of each reading, deg: the angle of h_b below the plane perpendicular to down = -f_b
/// (asin of h.down / |h||down|), which equals the inclination I of the field when both are calibrated and
/// aligned. NaN where h_b or f_b is zero.
std::vector<double> dip_angles_deg(const std::vector<Vec3>& h_b, const std::vector<Vec3>& f_b);

/// Dip angle varying beyond noise: kDisturbed with its segment. The message tells a moving accelerometer
/// (|f_b| in the segment off its median by more than `acc_motion_fraction`) from a magnetic disturbance (|h|
/// off) or a misalignment of the two triads (neither).
SpreadCheck dip_check(const Session& session, const std::vector<Vec3>& h_b, const std::vector<Vec3>& f_b,
                      const SpreadLimits& limits = {}, double acc_motion_fraction = 0.02);

// ---- saturation -------------------------------------------------------------------------------------------

/// kSaturated for the first reading whose |raw| on some axis reaches a known saturation level
/// (`mag_saturation_lsb`, `acc_saturation_lsb`; 0: unknown, then the session's "# mag_saturation_lsb:" /
/// "# acc_saturation_lsb:" metadata), and for clipped readings at an unknown level (find_clipped_readings of
/// calibration/checks.hpp, the platform methods' check).
std::optional<CheckFinding> saturation_finding(const Session& session, double mag_saturation_lsb = 0.0,
                                               double acc_saturation_lsb = 0.0);

// ---- static segments --------------------------------------------------------------------------------------

/// The rule (docs/method-handheld-checks.md): a static segment is a maximal run of at least `min_samples`
/// consecutive readings in which every accelerometer axis stays within a band of width `k_noise` x its noise
/// (max - min over the run), and, when a magnetometer noise is known, every magnetometer axis likewise. The
/// runs are grown greedily from the first reading: a run ends at the first reading that would widen a band
/// beyond its limit; a run shorter than min_samples is dropped and the search goes on from its second
/// reading. With a time column, a gap in time longer than `max_gap_s` also ends a run.
struct StaticOptions {
  std::size_t min_samples = 10;
  /// 6 sigma: the range of 10 Gaussian samples exceeds 6 sigma with a probability below 1 %, of 100 about
  /// 10 %, so a long static run may be cut in two, never merged with motion.
  double k_noise = 6.0;
  /// The accelerometer's (and magnetometer's) noise per axis, raw units; 0: estimated from the session
  /// (estimate_noise) for the accelerometer, and no magnetometer condition.
  double acc_noise = 0.0;
  double mag_noise = 0.0;
  double max_gap_s = 1.0;
};

struct StaticSegment {
  ReadingSegment span;
  Vec3 mean_acc = Vec3::Zero(), mean_mag = Vec3::Zero();  ///< raw, as read
  Vec3 acc_range = Vec3::Zero();                          ///< max - min per axis
  std::string pose;  ///< the readings' pose label when they all carry the same non-empty one, else ""
};

/// The noise of one reading per axis from successive differences, robust to motion in up to half of them:
/// the lower quartile of |x_i+1 - x_i| over all axes is 0.3186 x sqrt(2) sigma for Gaussian noise. Motion
/// biases it upward (a fraction m of large differences moves the quartile to the 0.25 / (1 - m) quantile of
/// the static ones: x 1.65 at m = 0.37), never downward.
/// `acc` selects the accelerometer columns (else the magnetometer's). 0 when fewer than 4 readings.
double estimate_noise(const Session& session, bool acc);

/// The static segments of a session with accelerometer columns (empty without), in file order.
std::vector<StaticSegment> static_segments(const Session& session, const StaticOptions& options = {});

}  // namespace compasscal
