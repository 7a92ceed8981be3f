#include "live_page.h"

#include <nlohmann/json.hpp>
#include <vector>

namespace sed {
namespace {

// The page. Self-contained: no external script, font or style. The script keeps every session's
// last 60 s of robot time (and everything since for the DOM's counts) and redraws on events.
constexpr const char kPage[] = R"html(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>sedmon live</title>
<style>
  body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; color: #222; background: #fafafa; }
  h1 { font-size: 18px; margin: 0 0 4px 0; }
  #status { color: #555; margin-bottom: 10px; }
  #status.down { color: #b00; }
  table { border-collapse: collapse; }
  th, td { padding: 4px 8px; text-align: left; vertical-align: middle; }
  th { font-weight: 600; border-bottom: 1px solid #ccc; }
  tr.session td { border-bottom: 1px solid #eee; }
  tr.ended { opacity: 0.4; filter: grayscale(1); }
  td.p { font-variant-numeric: tabular-nums; width: 5em; }
  td.label1 { color: #c0392b; font-weight: 600; }
  canvas { background: #fff; border: 1px solid #ddd; }
  .legend span { margin-right: 14px; }
  .sw { display: inline-block; width: 18px; height: 3px; vertical-align: middle; margin-right: 4px; }
</style>
</head>
<body>
<h1>sedmon: live sessions</h1>
<div id="status">connecting...</div>
<div class="legend">
  <span><i class="sw" style="background:#2c6fbb"></i>p(SED), last 60 s of the robot's clock</span>
  <span><i class="sw" style="background:#888"></i>threshold</span>
  <span><i class="sw" style="background:#e74c3c;height:8px"></i>decision labelled SED</span>
</div>
<table>
  <thead><tr><th>robot</th><th>session</th><th>state</th><th>p(SED)</th><th>decisions</th>
  <th>timeline</th></tr></thead>
  <tbody id="rows"></tbody>
</table>
<script>
"use strict";
const WINDOW_S = 60, W = 600, H = 70;
const sessions = new Map();  // conn -> session
window.sedLive = { sessions: sessions, events: 0 };
const token = new URLSearchParams(location.hash.slice(1)).get("token");

function row(s) {
  const tr = document.createElement("tr");
  tr.className = "session";
  tr.id = "session-" + s.conn;
  tr.dataset.conn = s.conn;
  tr.innerHTML = "<td class='robot'></td><td class='sid'></td><td class='state'></td>" +
      "<td class='p'></td><td class='n'></td><td><canvas width='" + W + "' height='" + H +
      "'></canvas></td>";
  tr.querySelector(".robot").textContent = s.robot;
  tr.querySelector(".sid").textContent = s.session;
  document.getElementById("rows").appendChild(tr);
  return tr;
}

function session(e) {
  let s = sessions.get(e.conn);
  if (!s) {
    s = { conn: e.conn, robot: e.robot, session: e.session, threshold: 0.5, points: [],
          decisions: 0, ended: false, dirty: true };
    sessions.set(e.conn, s);
    s.tr = row(s);
  }
  return s;
}

function show(s) {
  const tr = s.tr, last = s.points[s.points.length - 1];
  tr.classList.toggle("ended", s.ended);
  tr.dataset.robot = s.robot;
  tr.dataset.session = s.session;
  tr.dataset.state = s.ended ? "ended" : "open";
  tr.dataset.decisions = s.decisions;
  tr.querySelector(".state").textContent = s.ended ? "ended (" + s.reason + ")" : "open";
  tr.querySelector(".n").textContent = s.decisions;
  const p = tr.querySelector(".p");
  if (last) {
    tr.dataset.lastT = last.t;
    tr.dataset.lastP = last.p;
    tr.dataset.lastLabel = last.label;
    p.textContent = last.p.toFixed(3);
    p.className = "p label" + last.label;
  }
  draw(s);
}

function draw(s) {
  const c = s.tr.querySelector("canvas"), g = c.getContext("2d");
  g.clearRect(0, 0, W, H);
  const pts = s.points;
  if (!pts.length) return;
  const t1 = pts[pts.length - 1].t, t0 = t1 - WINDOW_S;
  g.fillStyle = "#999";
  g.font = "10px sans-serif";
  g.fillText("-60 s", 3, 11);
  g.fillText("t = " + t1.toFixed(1) + " s", W - 70, 11);
  const x = t => (t - t0) / WINDOW_S * (W - 2) + 1, y = p => (1 - p) * (H - 12) + 2;
  g.fillStyle = "#e74c3c";
  for (const d of pts) if (d.label && d.t >= t0) g.fillRect(x(d.t) - 2, H - 8, 4, 7);
  g.strokeStyle = "#888";
  g.setLineDash([4, 3]);
  g.beginPath(); g.moveTo(0, y(s.threshold)); g.lineTo(W, y(s.threshold)); g.stroke();
  g.setLineDash([]);
  g.strokeStyle = "#2c6fbb";
  g.lineWidth = 1.5;
  g.beginPath();
  let first = true;
  for (const d of pts) {
    if (d.t < t0) continue;
    if (first) { g.moveTo(x(d.t), y(d.p)); first = false; } else { g.lineTo(x(d.t), y(d.p)); }
  }
  g.stroke();
  s.tr.dataset.drawn = pts.filter(d => d.t >= t0).length;
}

function onEvent(e) {
  window.sedLive.events++;
  const s = session(e);
  if (e.kind === "started") {
    s.threshold = e.threshold; s.model = e.model; s.ended = false;
    if (e.peer) s.tr.querySelector(".robot").title = e.peer;  // the robot's address, on hover
  } else if (e.kind === "decision") {
    const last = s.points[s.points.length - 1];
    if (last && e.t <= last.t) return;  // catch-up after a reconnect repeats what we have
    s.points.push({ t: e.t, p: e.p, label: e.label });
    s.decisions++;
    while (s.points.length > 1 && s.points[0].t < e.t - WINDOW_S - 1) s.points.shift();
  } else if (e.kind === "ended") {
    s.ended = true; s.reason = e.reason;
  }
  s.dirty = true;
}

function frame() {
  for (const s of sessions.values()) if (s.dirty) { s.dirty = false; show(s); }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

const status = document.getElementById("status");
const source = new EventSource("events" + (token ? "?token=" + encodeURIComponent(token) : ""));
source.onopen = () => { status.textContent = "live"; status.className = ""; };
source.onerror = () => { status.textContent = "disconnected; retrying"; status.className = "down"; };
source.onmessage = m => onEvent(JSON.parse(m.data));
source.addEventListener("end", m => {
  status.textContent = "stream ended: " + JSON.parse(m.data).reason; status.className = "down";
});
</script>
</body>
</html>
)html";

class ObserverSource : public HttpEventSource {
 public:
  explicit ObserverSource(std::shared_ptr<ObserverHub::Subscription> s) : s_(std::move(s)) {}
  ~ObserverSource() override { s_->Cancel(); }

  bool Take(std::string* out) override {
    events_.clear();
    const bool open = s_->Take(&events_, 1024);
    for (const ObserverEventPtr& e : events_) {
      *out += "data: ";
      *out += SessionEventJson(e->event());
      *out += "\n\n";
    }
    events_.clear();  // shared with the hub's other subscribers
    if (!open) {
      *out += "event: end\ndata: " + nlohmann::json{{"reason", s_->reason()}}.dump() + "\n\n";
    }
    return open;
  }

 private:
  std::shared_ptr<ObserverHub::Subscription> s_;
  std::vector<ObserverEventPtr> events_;
};

}  // namespace

const std::string& LivePageHtml() {
  static const std::string page(kPage);
  return page;
}

std::string SessionEventJson(const v1::SessionEvent& e) {
  nlohmann::json j = {{"conn", e.connection()},
                      {"robot", e.robot_id()},
                      {"session", e.session_id()},
                      {"unix_time", e.unix_time()}};
  switch (e.kind()) {
    case v1::SessionEvent::STARTED:
      j["kind"] = "started";
      j["model"] = e.welcome().model_id();
      j["peer"] = e.peer();
      j["tau"] = e.welcome().tau();
      j["eta"] = e.welcome().eta();
      j["threshold"] = e.welcome().threshold();
      j["lateness_s"] = e.welcome().lateness_s();
      break;
    case v1::SessionEvent::DECISION:
      j["kind"] = "decision";
      j["t"] = e.decision().t();
      j["t_label"] = e.decision().t_label();
      j["p"] = e.decision().p_sed();
      j["label"] = e.decision().label();
      j["missing"] = e.decision().missing_fraction();
      j["server_us"] = e.decision().server_us();
      break;
    case v1::SessionEvent::ENDED:
      j["kind"] = "ended";
      j["reason"] = e.goodbye().reason();
      j["decisions"] = e.goodbye().decisions_sent();
      j["samples"] = e.goodbye().samples_received();
      j["rejected"] = e.goodbye().samples_rejected();
      j["late"] = e.goodbye().samples_late();
      break;
    default:
      j["kind"] = "unknown";
  }
  // A robot's id is its own bytes; the page must get valid JSON whatever they are.
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

HttpEventSourceFactory ObserverEventStream(std::shared_ptr<ObserverHub> hub) {
  return [hub](std::function<void()> wake) -> StatusOr<std::unique_ptr<HttpEventSource>> {
    auto s = hub->Subscribe("", std::move(wake));
    if (!s.ok()) return s.status();
    return std::unique_ptr<HttpEventSource>(new ObserverSource(std::move(s).value()));
  };
}

}  // namespace sed
