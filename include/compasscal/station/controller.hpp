#pragma once
// How each position of the plan is reached (docs/station.md, "Positions"): commanded through the line
// protocol (GOTO x y z -> AT x y z, MOUNT m -> MOUNTED m), commanded through a program (a command template
// with {x} {y} {z}, and {mounting} when the program turns the case too; its exit status awaited), or
// announced to the operator (set by hand; confirmed by the encoders in the stream, or on the terminal).

#include "compasscal/core/rotation.hpp"
#include "compasscal/station/channel.hpp"

#include <memory>
#include <string>

namespace compasscal::station {

/// The words an operator reads: "set x 90.0°, y -45.0°, z 135.0°".
std::string set_instruction(const Vec3& enc_deg);
/// "turn the case 180° about z in its fixture" for "z180" (relative to mounting 0), "return the case to its
/// first mounting" for "0".
std::string mount_instruction(const std::string& mounting);
/// The line protocol's command for a move: "GOTO 90 -45 135" (shortest exact numbers).
std::string goto_command(const Vec3& enc_deg);

/// Where an operator confirms by default: the controlling terminal.
inline constexpr const char* kTerminal = "/dev/tty";

class Controller {
 public:
  virtual ~Controller() = default;
  /// Starts a move to the encoder angles.
  virtual void move(const Vec3& enc_deg) = 0;
  /// Starts the turn of the case into `mounting`.
  virtual void mount(const std::string& mounting) = 0;
  /// A reply line of the line protocol (AT, MOUNTED, ERROR) from the controller's channel; true when it
  /// was the one awaited. Throws StationError for ERROR, io::InputError for a malformed reply.
  virtual bool on_reply(const std::string& line, const std::string& where) = 0;
  /// Whether the move or turn started last is done. Throws StationError when it failed (a command's
  /// non-zero exit status).
  virtual bool done() = 0;
  /// False when positions are announced to an operator, not commanded.
  virtual bool commanded() const = 0;
  /// Told once the stream's header is read: whether its readings carry the encoders (an operator's
  /// positions are then confirmed by them, not by hand).
  virtual void stream_has_encoders(bool) {}
  /// For the log: "line protocol on tcp:...", "command 'turntable goto {x} {y} {z}'", "operator".
  virtual std::string describe() const = 0;
  /// The channel replies come on, when it is not the stream's own (a separate controller port); null
  /// otherwise.
  virtual Channel* channel() { return nullptr; }
};

/// The line protocol on `channel` (owned when `own` is given: a separate controller port; else the stream's
/// own channel).
std::unique_ptr<Controller> make_line_controller(Channel* channel, std::unique_ptr<Channel> own = nullptr);
/// A command template ("turntable goto {x} {y} {z}"), run by /bin/sh -c with the angles put in.
/// Without {mounting} in it, turns of the case are asked of the operator, who confirms with a line on
/// `confirm_from`. Throws io::InputError for a template without {x}, {y} and {z}.
std::unique_ptr<Controller> make_command_controller(const std::string& command_template,
                                                    const std::string& confirm_from = kTerminal);
/// The operator sets each position by hand. With encoders in the stream (stream_has_encoders), a move is
/// done when it is announced (the station then waits for the encoders to show the angles at rest); without
/// them, and for every turn of the case, the operator confirms with a line (Enter) read from
/// `confirm_from`: the terminal (/dev/tty), or a FIFO or another terminal device. What was written there
/// before the question is discarded.
std::unique_ptr<Controller> make_operator_controller(const std::string& confirm_from = kTerminal);

}  // namespace compasscal::station
