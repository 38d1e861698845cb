#pragma once
// The phase labels of a session's rows (docs/formats.md): the vocabulary the protocol (sim/plan.hpp) writes
// and the methods read. They live in the core so that a method can name a phase without depending on the
// planner.

namespace compasscal {

/// Phase labels of the default protocol.
inline constexpr const char* kPhaseSweepZ = "sweep_z";  ///< level, turned about the azimuth axis z_p
inline constexpr const char* kPhaseSweepY = "sweep_y";  ///< turned about the pitch axis y_p
inline constexpr const char* kPhaseSweepX = "sweep_x";  ///< turned about the roll axis x_p
inline constexpr const char* kPhaseAccel = "accel";     ///< six positions: each body axis up and down
inline constexpr const char* kPhaseEval = "eval";       ///< evaluation only, never used for fitting
/// Phases of the mountings other than 0 (the case turned in its fixture), for the joint method: turned about
/// the pitch and the roll axis. Named apart from sweep_y and sweep_x so that no method taking those for the
/// case as first fixed can mistake them.
inline constexpr const char* kPhaseMountingSweepY = "mounting_sweep_y";
inline constexpr const char* kPhaseMountingSweepX = "mounting_sweep_x";
/// Positions of a designed protocol (`plan --positions`, evaluation/design.hpp), for the joint method.
inline constexpr const char* kPhaseDesign = "design";

}  // namespace compasscal
