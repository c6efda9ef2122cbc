// The report's shipped scripts, as text written into every report: dom.js (the DOM helpers el,
// svg and fmt every other script uses, window.IdmDom; loaded first by every page), and the
// episode viewer's (viz/report_viewer.h) flags.js (flags in localStorage, export as a JSON
// file), viewer.js (one episode page) and episodes.js (the episode index). Internal to viz/.
#pragma once

namespace idm::viz::report_js {

extern const char* const kDomJs;
extern const char* const kFlagsJs;
extern const char* const kViewerJs;
extern const char* const kEpisodesJs;

}  // namespace idm::viz::report_js
