// The episode viewer's shipped scripts (viz/report_viewer.h), as text written into every report:
// flags.js (flags in localStorage, export as a JSON file), viewer.js (one episode page) and
// episodes.js (the episode index). Internal to viz/report_viewer.cpp.
#pragma once

namespace idm::viz::report_js {

extern const char* const kFlagsJs;
extern const char* const kViewerJs;
extern const char* const kEpisodesJs;

}  // namespace idm::viz::report_js
