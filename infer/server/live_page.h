#pragma once
// The HTTP side's live view for an experimenter (sed_daemon --http): GET / is one HTML page with
// its script and style inline (a lab may have no internet), and GET /events streams every
// session's events to it as Server-Sent Events from an ObserverHub subscription, one JSON object
// per event (SessionEventJson). The page draws a row per session: its robot id and a timeline of
// p(SED) over its last 60 s, the threshold and the labelled decisions marked; an ended session
// greys out, and the daemon's kept ended sessions (ObserverHub) come greyed in the catch-up, with
// their true counts, so that a page opened late shows what happened. Its state is readable through
// the DOM (each row's data-* attributes), so that a browser test can check it. Thread-safety: the
// functions are pure or thread-safe.

#include <memory>
#include <string>

#include "sedmon/http_endpoint.h"
#include "sedmon/observer_hub.h"
#include "sedmon/sed.pb.h"

namespace sed {

const std::string& LivePageHtml();

// {"kind":"started"|"decision"|"ended","conn":N,"robot":..,"session":..,"unix_time":..,
// "decisions":N,"sed":N,"catch_up":bool} (the session's true counts, SessionEvent.totals),
// "started" (its start's unix time) on started and ended events, "last":{t,p,label} (its newest
// decision) on a catch-up's started and on ended events; and, by kind, the model's id, tau, eta,
// threshold and lateness; t, t_label, p, label, missing, server_us; or reason, decisions, samples,
// rejected, late.
std::string SessionEventJson(const v1::SessionEvent& e);

// /events: a subscription to every session of hub per stream; when it ends (the daemon stops, or
// the page fell behind), a last `event: end` says why.
HttpEventSourceFactory ObserverEventStream(std::shared_ptr<ObserverHub> hub);

}  // namespace sed
