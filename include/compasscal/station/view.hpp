#pragma once
// The station's live view (docs/station.md, "The live view"): on a terminal a status block redrawn in place,
// the log lines scrolling above it; elsewhere (a file, a pipe) plain lines, one per log line and per
// finished position. With --view also a web page on the loopback interface (127.0.0.1, a port the system
// picks), updated by server-sent events.

#include "compasscal/station/station.hpp"

#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace compasscal::station {

/// The status as JSON (the web page's events): state, instruction, done, total, position, phase, mounting,
/// target_deg, enc_deg (null without encoders), readings, repeats, retakes, elapsed_s, remaining_s,
/// controller, log (the last lines), verdict (when set).
std::string status_json(const StationStatus& s, const std::vector<std::string>& log_tail,
                        const std::string& verdict);

/// The terminal or plain-lines view on `out`. `tty`: redraw a block in place (ANSI cursor movement).
class TextView final : public StationObserver {
 public:
  TextView(std::FILE* out, bool tty) : out_(out), tty_(tty) {}
  void status(const StationStatus& s) override;
  void log(const std::string& line) override;
  /// Erases the block (a tty) before the run's summary is printed.
  void finish();

 private:
  void erase();
  std::FILE* out_;
  bool tty_;
  int shown_lines_ = 0;
  StationStatus last_;
  bool have_last_ = false;
  int last_done_ = -1;
};

/// The web page: GET / (the page), GET /events (text/event-stream: one "data: {status_json}" event per
/// change), GET /status (the JSON now). Binds 127.0.0.1 only.
class WebView final : public StationObserver {
 public:
  /// Starts the server on a free port. Throws StationError when it cannot.
  WebView();
  ~WebView() override;
  WebView(const WebView&) = delete;
  WebView& operator=(const WebView&) = delete;
  /// "http://127.0.0.1:PORT/"
  const std::string& url() const;
  void status(const StationStatus& s) override;
  void log(const std::string& line) override;
  /// The unit's verdict, shown on the page once the run is over.
  void set_verdict(const std::string& text);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Several views at once.
class ViewFanout final : public StationObserver {
 public:
  void add(StationObserver* v) { views_.push_back(v); }
  void status(const StationStatus& s) override {
    for (auto* v : views_) v->status(s);
  }
  void log(const std::string& line) override {
    for (auto* v : views_) v->log(line);
  }

 private:
  std::vector<StationObserver*> views_;
};

}  // namespace compasscal::station
