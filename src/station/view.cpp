#include "compasscal/station/view.hpp"

#include <fmt/format.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <thread>

namespace compasscal::station {

namespace {

std::string duration(double s) {
  if (s < 0) return "?";
  const int t = int(s + 0.5);
  return t >= 3600 ? fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
                   : fmt::format("{}:{:02}", t / 60, t % 60);
}

std::vector<std::string> block_lines(const StationStatus& s) {
  std::vector<std::string> l;
  l.push_back(fmt::format("station: {} of {} positions, {} re-takes, {} elapsed, about {} to go", s.done,
                          s.total, s.retakes, duration(s.elapsed_s), duration(s.remaining_s)));
  l.push_back(fmt::format("position {} ({}, mounting {}): {} — {}", s.position, s.phase, s.mounting, s.state,
                          s.instruction));
  if (s.has_enc)
    l.push_back(fmt::format("encoders x {:9.4f}°  y {:9.4f}°  z {:9.4f}°   readings {}/{}", s.enc_deg.x(),
                            s.enc_deg.y(), s.enc_deg.z(), s.readings, s.repeats));
  else
    l.push_back(fmt::format("readings {}/{}", s.readings, s.repeats));
  return l;
}

}  // namespace

std::string status_json(const StationStatus& s, const std::vector<std::string>& log_tail,
                        const std::string& verdict) {
  nlohmann::json j;
  j["state"] = s.state;
  j["instruction"] = s.instruction;
  j["done"] = s.done;
  j["total"] = s.total;
  j["position"] = s.position;
  j["phase"] = s.phase;
  j["mounting"] = s.mounting;
  j["target_deg"] = {s.target_deg.x(), s.target_deg.y(), s.target_deg.z()};
  j["enc_deg"] =
      s.has_enc ? nlohmann::json{s.enc_deg.x(), s.enc_deg.y(), s.enc_deg.z()} : nlohmann::json(nullptr);
  j["readings"] = s.readings;
  j["repeats"] = s.repeats;
  j["retakes"] = s.retakes;
  j["elapsed_s"] = s.elapsed_s;
  j["remaining_s"] = s.remaining_s;
  j["controller"] = s.controller;
  j["log"] = log_tail;
  j["verdict"] = verdict;
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// ---- the text view ----------------------------------------------------------------------------------

void TextView::erase() {
  if (tty_ && shown_lines_ > 0) fmt::print(out_, "\x1b[{}F\x1b[J", shown_lines_);
  shown_lines_ = 0;
}

void TextView::status(const StationStatus& s) {
  last_ = s;
  have_last_ = true;
  if (tty_) {
    erase();
    const auto lines = block_lines(s);
    for (const auto& l : lines) fmt::print(out_, "{}\n", l);
    shown_lines_ = int(lines.size());
  } else if (s.done != last_done_ && s.done > 0) {
    fmt::print(out_, "{} of {} positions ({} elapsed)\n", s.done, s.total, duration(s.elapsed_s));
  }
  last_done_ = s.done;
  std::fflush(out_);
}

void TextView::log(const std::string& line) {
  erase();
  fmt::print(out_, "{}\n", line);
  if (tty_ && have_last_) {
    const auto lines = block_lines(last_);
    for (const auto& l : lines) fmt::print(out_, "{}\n", l);
    shown_lines_ = int(lines.size());
  }
  std::fflush(out_);
}

void TextView::finish() {
  erase();
  std::fflush(out_);
}

// ---- the web view -----------------------------------------------------------------------------------

namespace {
constexpr const char* kPage = R"html(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>compasscal station</title>
<style>
body{font-family:system-ui,sans-serif;margin:2em;max-width:60em}
#instruction{font-size:1.8em;font-weight:600;margin:.5em 0}
#bar{height:1.2em;background:#ddd;border-radius:.3em;overflow:hidden}#fill{height:100%;background:#2a7;width:0}
table{border-collapse:collapse}td{padding:.1em .8em .1em 0}
#log{font-family:monospace;font-size:.85em;white-space:pre-wrap;background:#f4f4f4;padding:.5em}
#verdict{font-size:1.5em;font-weight:700}
</style></head><body>
<h1>compasscal station</h1>
<div id="state">connecting…</div>
<div id="instruction"></div>
<div id="bar"><div id="fill"></div></div>
<table>
<tr><td>positions</td><td id="progress"></td></tr>
<tr><td>position</td><td id="position"></td></tr>
<tr><td>target</td><td id="target"></td></tr>
<tr><td>encoders</td><td id="encoders"></td></tr>
<tr><td>readings</td><td id="readings"></td></tr>
<tr><td>re-takes</td><td id="retakes"></td></tr>
<tr><td>time</td><td id="time"></td></tr>
<tr><td>controller</td><td id="controller"></td></tr>
</table>
<div id="verdict"></div>
<div id="log"></div>
<script>
function f(a){return a.map(function(x){return x.toFixed(4)+'\u00b0';}).join('  ');}
function t(s){if(s<0)return '?';s=Math.round(s);return Math.floor(s/60)+':'+String(s%60).padStart(2,'0');}
function show(s){
  document.getElementById('state').textContent='state: '+s.state;
  document.getElementById('instruction').textContent=s.instruction;
  document.getElementById('fill').style.width=(s.total?100*s.done/s.total:0)+'%';
  document.getElementById('progress').textContent=s.done+' of '+s.total;
  document.getElementById('position').textContent=s.position+' ('+s.phase+', mounting '+s.mounting+')';
  document.getElementById('target').textContent=f(s.target_deg);
  document.getElementById('encoders').textContent=s.enc_deg?f(s.enc_deg):'(not in the stream)';
  document.getElementById('readings').textContent=s.readings+' of '+s.repeats;
  document.getElementById('retakes').textContent=s.retakes;
  document.getElementById('time').textContent=t(s.elapsed_s)+' elapsed, about '+t(s.remaining_s)+' to go';
  document.getElementById('controller').textContent=s.controller;
  document.getElementById('verdict').textContent=s.verdict;
  document.getElementById('log').textContent=s.log.join('\n');
}
var es=new EventSource('/events');
es.onmessage=function(e){show(JSON.parse(e.data));};
</script></body></html>
)html";
}  // namespace

struct WebView::Impl {
  httplib::Server server;
  std::thread thread;
  std::string url;
  std::mutex mu;
  std::condition_variable cv;
  StationStatus status;
  std::deque<std::string> log;
  std::string verdict;
  std::uint64_t version = 0;
  bool stopping = false;

  std::string json() {
    return status_json(status, std::vector<std::string>(log.begin(), log.end()), verdict);
  }
  void changed() {
    ++version;
    cv.notify_all();
  }
};

WebView::WebView() : impl_(std::make_unique<Impl>()) {
  Impl* p = impl_.get();
  p->server.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(kPage, "text/html; charset=utf-8");
  });
  p->server.Get("/status", [p](const httplib::Request&, httplib::Response& res) {
    std::lock_guard<std::mutex> lock(p->mu);
    res.set_content(p->json(), "application/json");
  });
  p->server.Get("/events", [p](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-cache");
    auto seen = std::make_shared<std::uint64_t>(~std::uint64_t(0));
    res.set_chunked_content_provider("text/event-stream", [p, seen](std::size_t, httplib::DataSink& sink) {
      std::unique_lock<std::mutex> lock(p->mu);
      p->cv.wait_for(lock, std::chrono::milliseconds(500),
                     [&] { return p->stopping || p->version != *seen; });
      if (p->stopping) {
        sink.done();
        return false;
      }
      std::string event = p->version != *seen ? "data: " + p->json() + "\n\n" : ": keep-alive\n\n";
      *seen = p->version;
      lock.unlock();
      return sink.write(event.data(), event.size());
    });
  });
  const int port = p->server.bind_to_any_port("127.0.0.1");
  if (port <= 0) throw StationError("the live view: cannot bind a port on 127.0.0.1");
  p->url = fmt::format("http://127.0.0.1:{}/", port);
  p->thread = std::thread([p] { p->server.listen_after_bind(); });
}

WebView::~WebView() {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->stopping = true;
    impl_->cv.notify_all();
  }
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

const std::string& WebView::url() const {
  return impl_->url;
}

void WebView::status(const StationStatus& s) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->status = s;
  impl_->changed();
}

void WebView::log(const std::string& line) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->log.push_back(line);
  while (impl_->log.size() > 20) impl_->log.pop_front();
  impl_->changed();
}

void WebView::set_verdict(const std::string& text) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->verdict = text;
  impl_->changed();
}

}  // namespace compasscal::station
