#include "live_page.h"

#include <nlohmann/json.hpp>
#include <vector>

namespace sed {
namespace {

// The page. Self-contained: no external script, font or style. The script keeps every session's
// last 60 s of robot time and its true counts (the events' totals, not what it was sent) and
// redraws on events; it keeps at most MAX_ENDED ended rows, newest first below the open ones.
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
  th, td { padding: 4px 8px; text-align: left; vertical-align: middle; white-space: nowrap; }
  th { font-weight: 600; border-bottom: 1px solid #ccc; }
  tr.session td { border-bottom: 1px solid #eee; }
  tr.ended { opacity: 0.5; filter: grayscale(1); }
  tr#empty td { color: #777; font-style: italic; padding: 14px 8px; }
  td.p, td.n, td.sed { font-variant-numeric: tabular-nums; }
  td.p { width: 5em; }
  td.label1 { color: #c0392b; font-weight: 600; }
  td.time { color: #555; font-size: 12px; white-space: nowrap; }
  canvas { background: #fff; border: 1px solid #ddd; }
  td.streams { font-size: 12px; }
  td.streams span { margin-right: 6px; }
  td.streams span.absent { color: #aaa; text-decoration: line-through; }
  td.streams span.part { color: #b9770e; }
  .legend span { margin-right: 14px; }
  .sw { display: inline-block; width: 18px; height: 3px; vertical-align: middle; margin-right: 4px; }
</style>
</head>
<body>
<h1>sedmon: live sessions</h1>
<div id="status" data-state="connecting">connecting...</div>
<div class="legend">
  <span><i class="sw" style="background:#2c6fbb"></i>p(SED), last 60 s of the robot's clock</span>
  <span><i class="sw" style="background:#888"></i>threshold</span>
  <span><i class="sw" style="background:#e74c3c;height:8px"></i>decision labelled SED</span>
  <span><i class="sw" style="background:repeating-linear-gradient(45deg,#bbb 0 2px,#fff 2px 4px);height:10px"></i>a stream the window had none of</span>
  <span>&#9675; partial window</span>
  <span style="opacity:0.5">grey: ended</span>
</div>
<table>
  <thead><tr><th>robot</th><th>session</th><th>state</th><th>p(SED)</th><th>decisions</th>
  <th>SED</th><th>streams</th><th>time</th><th>timeline</th></tr></thead>
  <tbody id="rows"></tbody>
  <tbody id="ended-rows"></tbody>
  <tbody><tr id="empty"><td colspan="9">no sessions yet</td></tr></tbody>
</table>
<script>
"use strict";
const WINDOW_S = 60, W = 520, H = 70, MAX_ENDED = 200;
const STREAMS = ["robot", "face", "voice", "dialog"];  // Decision.coverage's order
let hatch = null;  // the pattern of the windows that had none of a stream
const sessions = new Map();  // conn -> session
window.sedLive = { sessions: sessions, events: 0 };
const token = new URLSearchParams(location.hash.slice(1)).get("token");
let connected = false;

function row(s) {
  const tr = document.createElement("tr");
  tr.className = "session";
  tr.id = "session-" + s.conn;
  tr.dataset.conn = s.conn;
  tr.innerHTML = "<td class='robot'></td><td class='sid'></td><td class='state'></td>" +
      "<td class='p'></td><td class='n'></td><td class='sed'></td><td class='streams'></td>" +
      "<td class='time'></td>" +
      "<td><canvas width='" + W + "' height='" + H + "'></canvas></td>";
  tr.querySelector(".robot").textContent = s.robot;
  tr.querySelector(".sid").textContent = s.session;
  tr.dataset.robot = s.robot;
  // A robot's open sessions are rows together (sed_stream --per-face: one per person, ID-face<N>),
  // in the order they began.
  const rows = document.getElementById("rows");
  const mine = [...rows.children].filter(r => r.dataset.robot === s.robot);
  if (mine.length) mine[mine.length - 1].after(tr); else rows.appendChild(tr);
  return tr;
}

function session(e) {
  let s = sessions.get(e.conn);
  if (!s) {
    s = { conn: e.conn, robot: e.robot, session: e.session, threshold: 0.5, points: [],
          decisions: 0, sed: 0, ended: false, dirty: true };
    sessions.set(e.conn, s);
    s.tr = row(s);
  }
  return s;
}

function clock(unix) {
  return new Date(unix * 1000).toTimeString().slice(0, 8);
}

function duration(seconds) {
  const m = Math.floor(seconds / 60), sec = Math.round(seconds - 60 * m);
  return m ? m + " min " + sec + " s" : sec + " s";
}

function show(s) {
  const tr = s.tr, point = s.points[s.points.length - 1], last = point || s.last;
  tr.classList.toggle("ended", s.ended);
  tr.dataset.robot = s.robot;
  tr.dataset.session = s.session;
  tr.dataset.state = s.ended ? "ended" : "open";
  tr.dataset.decisions = s.decisions;
  tr.dataset.sed = s.sed;
  if (s.ended) tr.dataset.reason = s.reason;
  tr.querySelector(".state").textContent = s.ended ? "ended (" + s.reason + ")" : "open";
  tr.querySelector(".n").textContent = s.decisions;
  tr.querySelector(".sed").textContent = s.sed;
  if (s.started) {
    tr.querySelector(".time").textContent = s.ended && s.endedAt ?
        clock(s.started) + " - " + clock(s.endedAt) + " (" + duration(s.endedAt - s.started) + ")" :
        "since " + clock(s.started);
  }
  const cov = point && point.coverage;
  if (cov && cov.length === 4) {
    // The last window's share of blocks with each stream: struck through when it had none.
    const cell = tr.querySelector(".streams");
    cell.textContent = "";
    const absent = [];
    STREAMS.forEach((name, i) => {
      const span = document.createElement("span");
      span.textContent = cov[i] >= 1 ? name : name + " " + Math.round(100 * cov[i]) + "%";
      span.className = cov[i] <= 0 ? "absent" : cov[i] < 1 ? "part" : "";
      if (cov[i] <= 0) absent.push(name);
      cell.appendChild(span);
    });
    tr.dataset.absent = absent.join(",");
    tr.dataset.partial = point.partial ? 1 : 0;
  }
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
  g.fillStyle = "#999";
  g.font = "10px sans-serif";
  if (!pts.length) {  // a session that ended before the page opened: its counts, no timeline
    if (s.ended) {
      g.font = "12px sans-serif";
      g.fillStyle = "#555";
      g.fillText("ended before this page opened" + (s.last ? "; last decision at t = " +
                 s.last.t.toFixed(1) + " s" : "; no decision"), 8, H / 2 + 4);
    }
    s.tr.dataset.drawn = 0;
    return;
  }
  const t1 = pts[pts.length - 1].t, t0 = t1 - WINDOW_S;
  g.fillText("-60 s", 3, 11);
  g.fillText("t = " + t1.toFixed(1) + " s", W - 70, 11);
  const x = t => (t - t0) / WINDOW_S * (W - 2) + 1, y = p => (1 - p) * (H - 12) + 2;
  if (!hatch) {
    const tile = document.createElement("canvas");
    tile.width = tile.height = 6;
    const tg = tile.getContext("2d");
    tg.strokeStyle = "#ccc";
    tg.beginPath(); tg.moveTo(0, 6); tg.lineTo(6, 0); tg.stroke();
    hatch = g.createPattern(tile, "repeat");
  }
  g.fillStyle = hatch;
  let hatched = 0;
  for (const d of pts) {
    if (d.t < t0 || !d.coverage || !d.coverage.some(c => c <= 0)) continue;
    g.fillRect(x(d.t - 0.5), 12, x(d.t) - x(d.t - 0.5) + 0.5, H - 22);
    hatched++;
  }
  s.tr.dataset.hatched = hatched;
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
  g.strokeStyle = "#b9770e";
  g.lineWidth = 1;
  for (const d of pts) {
    if (d.t < t0 || !d.partial) continue;
    g.beginPath(); g.arc(x(d.t), y(d.p), 3, 0, 2 * Math.PI); g.stroke();
  }
  s.tr.dataset.drawn = pts.filter(d => d.t >= t0).length;
}

function onEvent(e) {
  window.sedLive.events++;
  const s = session(e);
  // The daemon's counts, true whatever this page was sent (a catch-up replays the last minute).
  if (e.decisions >= s.decisions) { s.decisions = e.decisions; s.sed = e.sed; }
  if (e.started) s.started = e.started;
  if (e.last) s.last = e.last;
  if (e.kind === "started") {
    s.threshold = e.threshold; s.model = e.model;
    if (e.peer) s.tr.querySelector(".robot").title = e.peer;  // the robot's address, on hover
  } else if (e.kind === "decision") {
    const last = s.points[s.points.length - 1];
    if (last && e.t <= last.t) return;  // catch-up after a reconnect repeats what we have
    s.points.push({ t: e.t, p: e.p, label: e.label, coverage: e.coverage, partial: e.partial });
    while (s.points.length > 1 && s.points[0].t < e.t - WINDOW_S - 1) s.points.shift();
  } else if (e.kind === "ended") {
    if (!s.ended) {  // newest ended first, below the open sessions
      const ended = document.getElementById("ended-rows");
      ended.insertBefore(s.tr, ended.firstChild);
      while (ended.children.length > MAX_ENDED) {
        const old = ended.lastChild;
        sessions.delete(+old.dataset.conn);
        old.remove();
      }
    }
    s.ended = true; s.reason = e.reason; s.endedAt = e.unix_time;
  }
  s.dirty = true;
}

// "live" only with a session open; "no sessions yet" with none at all.
function showStatus() {
  if (!connected) return;
  let open = 0;
  for (const s of sessions.values()) if (!s.ended) open++;
  const ended = sessions.size - open, state = open ? "live" : ended ? "idle" : "empty";
  const text = open ? "live: " + open + " session" + (open > 1 ? "s" : "") + " open" +
      (ended ? ", " + ended + " ended" : "") :
      ended ? "connected; no session open, " + ended + " ended" : "connected; no sessions yet";
  if (status.textContent !== text) status.textContent = text;
  status.dataset.state = state;
  status.className = "";
  document.getElementById("empty").hidden = sessions.size > 0;
}

function frame() {
  for (const s of sessions.values()) if (s.dirty) { s.dirty = false; show(s); }
  showStatus();
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

const status = document.getElementById("status");
const source = new EventSource("events" + (token ? "?token=" + encodeURIComponent(token) : ""));
source.onopen = () => { connected = true; showStatus(); };
source.onerror = () => {
  connected = false;
  status.textContent = "disconnected; retrying"; status.className = "down";
  status.dataset.state = "down";
};
source.onmessage = m => onEvent(JSON.parse(m.data));
source.addEventListener("end", m => {
  connected = false;
  status.textContent = "stream ended: " + JSON.parse(m.data).reason; status.className = "down";
  status.dataset.state = "down";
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
                      {"unix_time", e.unix_time()},
                      {"decisions", e.totals().decisions()},
                      {"sed", e.totals().sed_decisions()},
                      {"catch_up", e.catch_up()}};
  if (e.totals().started_unix_time() > 0) j["started"] = e.totals().started_unix_time();
  if (e.totals().has_last_decision()) {
    const v1::Decision& d = e.totals().last_decision();
    j["last"] = {{"t", d.t()}, {"p", d.p_sed()}, {"label", d.label()}};
  }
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
      // Provenance (robot, openface, opensmile, dialog), as the robot got it.
      j["coverage"] =
          std::vector<float>(e.decision().coverage().begin(), e.decision().coverage().end());
      j["partial"] = e.decision().partial();
      j["late"] = e.decision().late_samples();
      j["server_us"] = e.decision().server_us();
      break;
    case v1::SessionEvent::ENDED:
      j["kind"] = "ended";
      j["reason"] = e.goodbye().reason();
      j["decisions"] = e.goodbye().decisions_sent();  // the session's own count (= totals)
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
    // The page asks for the ended sessions too: opened after them, it shows them greyed.
    auto s = hub->Subscribe("", std::move(wake), kObserverQueueEvents, /*ended_sessions=*/true);
    if (!s.ok()) return s.status();
    return std::unique_ptr<HttpEventSource>(new ObserverSource(std::move(s).value()));
  };
}

}  // namespace sed
