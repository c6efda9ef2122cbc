// The static HTML report (viz/html_report.h, docs/REPORT.md).
#include "viz/html_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/error.h"
#include "common/io.h"
#include "viz/report_viewer_js.h"

namespace idm::viz {
namespace {

namespace fs = std::filesystem;

// The report's own stylesheet (shipped with every report; no external resources).
constexpr const char* kCss = R"CSS(/* idm report: shipped stylesheet (no external resources) */
body { font-family: sans-serif; margin: 1em 2em; color: #222; background: #fafafa; }
nav a { margin-right: 1.5em; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; margin-top: 1.5em; }
table { border-collapse: collapse; margin: 0.5em 0; background: #fff; }
th, td { border: 1px solid #ccc; padding: 3px 6px; font-size: 0.85em; vertical-align: top; }
th { background: #eee; }
th.sortable { cursor: pointer; user-select: none; }
th.sorted-asc::after { content: " \25B2"; } th.sorted-desc::after { content: " \25BC"; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.note { color: #555; font-size: 0.85em; }
.filters label { margin-right: 1em; font-size: 0.9em; }
.tag { display: inline-block; padding: 0 4px; border-radius: 3px; font-size: 0.8em; }
.tag.heavy { background: #f6c5c5; } .tag.light { background: #cdeccd; }
.tag.severe { background: #333; color: #fff; }
td img { width: 200px; image-rendering: auto; display: block; }
td img.mask { width: 100px; image-rendering: pixelated; }
/* Wide tables scroll inside their own box, so the page is never wider than the window. */
.table-wrap { max-width: 100%; overflow-x: auto; }
.flags-list td { font-size: 0.85em; }
/* Episode pages (viewer.js). */
.viewer-top { display: flex; flex-wrap: wrap; gap: 10px; align-items: flex-start; }
.viewer-top > .panel { width: 362px; }
.viewer-top video { width: 360px; height: 360px; background: #000; display: block; }
#three-view { width: 360px; height: 360px; border: 1px solid #ccc; background: #fff; display: block; }
.panel { background: #fff; border: 1px solid #ddd; padding: 6px; }
.controls button, .controls select, .controls input { font-size: 0.85em; margin: 2px; }
.plots { display: flex; flex-wrap: wrap; gap: 4px; }
.plots svg { background: #fff; border: 1px solid #ddd; cursor: crosshair; }
.legend span { display: inline-block; margin-right: 1em; font-size: 0.8em; }
.legend i { display: inline-block; width: 14px; height: 3px; vertical-align: middle; margin-right: 3px; }
figure { display: inline-block; margin: 0.5em 1em 1em 0; max-width: 560px; vertical-align: top; }
figure img { max-width: 100%; border: 1px solid #ddd; background: #fff; }
figcaption { font-size: 0.85em; color: #333; }
svg text { font-family: sans-serif; }
)CSS";

// The report's own script: builds the cases table from the JSON blob with textContent only,
// filters and sort order from the URL hash (cases.html#occ=heavy&task=...&sort=l1&dir=desc).
constexpr const char* kJs =
    R"JS(// idm report: shipped script (no external resources). Every data string goes into the DOM
// through textContent or setAttribute, never innerHTML.
(function () {
  'use strict';
  var DEFAULTS = {occ: 'all', task: '', episode: '', method: '', sort: 'rank', dir: 'asc'};
  var el = window.IdmDom.el, svg = window.IdmDom.svg, fmt = window.IdmDom.fmt;

  // Generic sortable static tables (index.html): click a header; cells sort by data-v when
  // present (numbers), else by text.
  function makeSortable(table) {
    var heads = table.querySelectorAll('th[data-col]');
    Array.prototype.forEach.call(heads, function (th) {
      th.classList.add('sortable');
      th.addEventListener('click', function () {
        var col = parseInt(th.getAttribute('data-col'), 10);
        var asc = !th.classList.contains('sorted-asc');
        Array.prototype.forEach.call(heads, function (h) {
          h.classList.remove('sorted-asc', 'sorted-desc');
        });
        th.classList.add(asc ? 'sorted-asc' : 'sorted-desc');
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        rows.sort(function (a, b) {
          var ca = a.cells[col], cb = b.cells[col];
          var va = ca.getAttribute('data-v'), vb = cb.getAttribute('data-v');
          var r = (va !== null && vb !== null) ? parseFloat(va) - parseFloat(vb)
                                               : ca.textContent.localeCompare(cb.textContent);
          return asc ? r : -r;
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  }
  Array.prototype.forEach.call(document.querySelectorAll('table.sortable-table'), makeSortable);

  var dataEl = document.getElementById('report-data');
  if (!dataEl) return;
  var data = JSON.parse(dataEl.textContent);
  var cases = data.cases;
  var methods = data.methods;
  var state = {};

  function dimName(i) {
    return (data.action_names && data.action_names[i]) ? data.action_names[i] : ('dim ' + i);
  }
  function methodName(c) { return methods[c.method] ? methods[c.method].name : String(c.method); }

  function parseHash() {
    var s = {};
    for (var k in DEFAULTS) s[k] = DEFAULTS[k];
    location.hash.replace(/^#/, '').split('&').forEach(function (kv) {
      var i = kv.indexOf('=');
      if (i <= 0) return;
      var key, val;
      try {
        key = decodeURIComponent(kv.slice(0, i));
        val = decodeURIComponent(kv.slice(i + 1));
      } catch (e) {
        return;
      }
      if (Object.prototype.hasOwnProperty.call(DEFAULTS, key)) s[key] = val;
    });
    return s;
  }
  function writeHash() {
    var parts = [];
    for (var k in DEFAULTS) {
      if (state[k] !== DEFAULTS[k]) {
        parts.push(encodeURIComponent(k) + '=' + encodeURIComponent(state[k]));
      }
    }
    var h = parts.length ? '#' + parts.join('&') : '';
    if (h !== location.hash && !(h === '' && location.hash === '#')) location.hash = h;
  }

  function matches(c) {
    if (state.occ === 'light' && c.heavy) return false;
    if (state.occ === 'heavy' && !c.heavy) return false;
    if (state.occ === 'severe' && !c.mask_corrupted) return false;
    if (state.task !== '' && c.task !== state.task) return false;
    if (state.episode !== '' && c.episode !== state.episode) return false;
    if (state.method !== '' && methodName(c) !== state.method) return false;
    return true;
  }

  var SORT_KEYS = {
    rank: function (c) { return c.rank; },
    method: function (c) { return methodName(c); },
    task: function (c) { return c.task; },
    episode: function (c) { return c.episode; },
    frame: function (c) { return c.frame; },
    occupancy: function (c) { return c.occupancy; },
    l1: function (c) { return c.l1; },
    worst: function (c) { return c.dim_error[c.worst_dim] || 0; }
  };

  function compare(a, b) {
    var f = SORT_KEYS[state.sort] || SORT_KEYS.l1;
    var va = f(a), vb = f(b);
    var r = (typeof va === 'number' && typeof vb === 'number') ? va - vb
                                                               : String(va).localeCompare(String(vb));
    if (r === 0) r = a.rank - b.rank;
    return state.dir === 'asc' ? r : -r;
  }

  function bars(values, names, highlight, color) {
    var rowH = 11, w = 230, labelW = 70, barW = 110;
    var maxV = 0;
    values.forEach(function (v) { if (v > maxV) maxV = v; });
    var s = svg('svg', {width: w, height: rowH * values.length + 2, 'class': 'bars'});
    values.forEach(function (v, i) {
      var y = i * rowH + 1;
      s.appendChild(svg('text', {x: 0, y: y + 8, 'font-size': 8}, names[i]));
      var bw = maxV > 0 ? barW * v / maxV : 0;
      s.appendChild(svg('rect', {x: labelW, y: y, width: bw.toFixed(1), height: rowH - 3,
                                 fill: i === highlight ? '#d62728' : color}));
      s.appendChild(svg('text', {x: labelW + barW + 4, y: y + 8, 'font-size': 8}, fmt(v, 3)));
    });
    return s;
  }

  function dfaBars(c) {
    var A = data.dfa_angles_deg.length;
    var hasO = c.orientation && c.orientation.length === A;
    var rowH = 16, w = 230, labelW = 42, barW = 130;
    var s = svg('svg', {width: w, height: rowH * A + 14, 'class': 'dfa'});
    for (var k = 0; k < A; ++k) {
      var y = k * rowH + 1;
      s.appendChild(svg('text', {x: 0, y: y + 10, 'font-size': 8},
                        '\u03b8=' + fmt(data.dfa_angles_deg[k], 0) + '\u00b0'));
      var wv = c.dfa_weights[k] || 0;
      s.appendChild(svg('rect', {x: labelW, y: y, width: (barW * wv).toFixed(1), height: 6,
                                 fill: '#1f77b4'}));
      s.appendChild(svg('text', {x: labelW + barW + 4, y: y + 6, 'font-size': 7}, fmt(wv, 2)));
      if (hasO) {
        var ov = c.orientation[k] || 0;
        s.appendChild(svg('rect', {x: labelW, y: y + 7, width: (barW * ov).toFixed(1), height: 6,
                                   fill: '#ff7f0e'}));
        s.appendChild(svg('text', {x: labelW + barW + 4, y: y + 13, 'font-size': 7}, fmt(ov, 2)));
      }
    }
    var ly = A * rowH + 10;
    s.appendChild(svg('rect', {x: 0, y: ly - 6, width: 8, height: 6, fill: '#1f77b4'}));
    s.appendChild(svg('text', {x: 10, y: ly, 'font-size': 8}, 'DFA weight w_t'));
    if (hasO) {
      s.appendChild(svg('rect', {x: 90, y: ly - 6, width: 8, height: 6, fill: '#ff7f0e'}));
      s.appendChild(svg('text', {x: 100, y: ly, 'font-size': 8}, 'mask link orientation'));
    }
    return s;
  }

  function trajectory(c) {
    var t = c.traj_frames, gt = c.traj_gt, pr = c.traj_pred;
    var w = 230, h = 100, pad = 22;
    var s = svg('svg', {width: w, height: h, 'class': 'traj'});
    if (!t || t.length === 0) {
      s.appendChild(svg('text', {x: 4, y: 20, 'font-size': 9}, 'no window'));
      return s;
    }
    var lo = Infinity, hi = -Infinity;
    gt.concat(pr).forEach(function (v) { if (v < lo) lo = v; if (v > hi) hi = v; });
    if (!(hi > lo)) { hi = lo + 1e-3; }
    var t0 = t[0], t1 = t[t.length - 1] > t0 ? t[t.length - 1] : t0 + 1;
    function px(f) { return pad + (w - pad - 4) * (f - t0) / (t1 - t0); }
    function py(v) { return h - 14 - (h - 22) * (v - lo) / (hi - lo); }
    function line(vals, color, width) {
      var pts = t.map(function (f, i) { return px(f).toFixed(1) + ',' + py(vals[i]).toFixed(1); });
      s.appendChild(svg('polyline', {points: pts.join(' '), fill: 'none', stroke: color,
                                     'stroke-width': width}));
    }
    s.appendChild(svg('line', {x1: px(c.frame), x2: px(c.frame), y1: 4, y2: h - 14,
                               stroke: '#999', 'stroke-dasharray': '2,2'}));
    line(gt, '#2ca02c', 3.5);  // wider, below: visible where the prediction matches it
    line(pr, '#d62728', 1.5);
    s.appendChild(svg('text', {x: 0, y: 10, 'font-size': 8}, fmt(hi, 2)));
    s.appendChild(svg('text', {x: 0, y: h - 14, 'font-size': 8}, fmt(lo, 2)));
    s.appendChild(svg('text', {x: pad, y: h - 3, 'font-size': 8},
                      dimName(c.worst_dim) + ', frames ' + t0 + '\u2013' + t[t.length - 1] +
                      ' (green GT, red pred)'));
    return s;
  }

  function image(src, cls, alt) {
    if (!src) return el('span', 'note', 'none');
    var img = el('img', cls);
    img.setAttribute('src', src);
    img.setAttribute('alt', alt);
    img.setAttribute('loading', 'lazy');
    return img;
  }

  function row(c) {
    var tr = el('tr', 'case-row');
    tr.setAttribute('data-case', c.id);
    tr.setAttribute('data-l1', fmt(c.l1, 6));
    tr.setAttribute('data-occ', c.heavy ? 'heavy' : 'light');
    tr.setAttribute('data-method', String(c.method));
    function cell(text, cls) { var td = el('td', cls, text); tr.appendChild(td); return td; }
    cell(c.rank, 'num');
    cell(methodName(c));
    cell(c.task);
    var ep = cell('');
    if (c.episode_page) {
      var a = el('a', null, c.episode);
      a.setAttribute('href', c.episode_page + '#frame=' + c.frame + '&method=' + c.method);
      ep.appendChild(a);
    } else {
      ep.textContent = c.episode;
    }
    cell(c.frame, 'num');
    var occ = cell(fmt(100 * c.occupancy, 1) + '% ', 'num');
    occ.appendChild(el('span', 'tag ' + (c.heavy ? 'heavy' : 'light'), c.heavy ? 'heavy' : 'light'));
    if (c.mask_corrupted) occ.appendChild(el('span', 'tag severe', 'severe'));
    cell(fmt(c.l1, 3), 'num');
    cell(dimName(c.worst_dim) + ' ' + fmt(c.dim_error[c.worst_dim], 3));
    cell('').appendChild(image(c.image, 'overlay', 'overlay ' + c.id));
    cell('').appendChild(image(c.mask, 'mask', 'mask ' + c.id));
    var names = c.dim_error.map(function (_, i) { return dimName(i); });
    cell('').appendChild(bars(c.dim_error, names, c.worst_dim, '#7f7f7f'));
    if (data.dfa_angles_deg.length > 0) {
      var td = cell('');
      if (c.dfa_weights.length) td.appendChild(dfaBars(c)); else td.appendChild(el('span', 'note', 'no DFA'));
    }
    cell('').appendChild(trajectory(c));
    return tr;
  }

  function fillSelect(id, values, label) {
    var sel = document.getElementById(id);
    if (!sel) return;
    while (sel.firstChild) sel.removeChild(sel.firstChild);
    var all = el('option', null, label);
    all.value = '';
    sel.appendChild(all);
    values.forEach(function (v) {
      var o = el('option', null, v);
      o.value = v;
      sel.appendChild(o);
    });
    sel.addEventListener('change', function () { state[sel.getAttribute('data-key')] = sel.value; writeHash(); });
  }
  function uniq(f) {
    var seen = {}, out = [];
    cases.forEach(function (c) { var v = f(c); if (!Object.prototype.hasOwnProperty.call(seen, 'k' + v)) { seen['k' + v] = 1; out.push(v); } });
    return out.sort();
  }

  function render() {
    state = parseHash();
    ['occ', 'task', 'episode', 'method'].forEach(function (k) {
      var sel = document.getElementById('f-' + k);
      if (sel) sel.value = state[k];
    });
    var shown = cases.filter(matches).sort(compare);
    var body = document.getElementById('cases-body');
    while (body.firstChild) body.removeChild(body.firstChild);
    shown.forEach(function (c) { body.appendChild(row(c)); });
    document.getElementById('status').textContent =
        'showing ' + shown.length + ' of ' + cases.length + ' cases';
    Array.prototype.forEach.call(document.querySelectorAll('#cases-table th[data-sort]'), function (th) {
      th.classList.remove('sorted-asc', 'sorted-desc');
      if (th.getAttribute('data-sort') === state.sort) th.classList.add(state.dir === 'asc' ? 'sorted-asc' : 'sorted-desc');
    });
  }

  fillSelect('f-task', uniq(function (c) { return c.task; }), 'all tasks');
  fillSelect('f-episode', uniq(function (c) { return c.episode; }), 'all episodes');
  fillSelect('f-method', methods.map(function (m) { return m.name; }), 'all methods');
  var occSel = document.getElementById('f-occ');
  occSel.addEventListener('change', function () { state.occ = occSel.value; writeHash(); });
  Array.prototype.forEach.call(document.querySelectorAll('#cases-table th[data-sort]'), function (th) {
    th.classList.add('sortable');
    th.addEventListener('click', function () {
      var key = th.getAttribute('data-sort');
      if (state.sort === key) state.dir = state.dir === 'asc' ? 'desc' : 'asc';
      else { state.sort = key; state.dir = key === 'rank' ? 'asc' : 'desc'; }
      writeHash();
    });
  });
  window.addEventListener('hashchange', render);
  render();
})();
)JS";

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

std::string PageHead(const std::string& title, bool episodes) {
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
         "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
         "script-src 'self'; style-src 'self'; img-src 'self'\">\n"
         "<title>" +
         HtmlEscape(title) +
         "</title>\n<link rel=\"stylesheet\" href=\"report.css\">\n</head>\n<body>\n"
         "<nav><a href=\"index.html\">summary</a><a href=\"cases.html\">failure cases</a>" +
         std::string(episodes ? "<a href=\"episodes.html\">episodes</a>" : "") + "</nav>\n";
}

void WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes)) {
    ThrowInputError(path, "", "an image OpenCV can encode as PNG", "imencode failed");
  }
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

std::string CaseId(size_t i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "c%05zu", i + 1);
  return buf;
}

}  // namespace

const std::vector<std::pair<std::string, std::string>>& ReportSubsetColumns() {
  static const std::vector<std::pair<std::string, std::string>> columns = {
      {"all", "all"},
      {"light", "light"},
      {"heavy", "heavy"},
      {"heavy_visible", "heavy visible"},
      {"absent", "absent (an arm outside)"},
      {"severe", "severe"}};
  return columns;
}

namespace {

// "0.83 (50/60)"; "–" without episodes. data-v: the rate (-1 without episodes).
std::string ReplayCell(const ReportReplayCount& n) {
  if (n.episodes == 0) return "<td class=\"num\" data-v=\"-1\">&ndash;</td>";
  const double rate = static_cast<double>(n.successes) / n.episodes;
  return "<td class=\"num\" data-v=\"" + HtmlEscape(Fixed(rate, 6)) + "\">" +
         HtmlEscape(Fixed(rate, 2)) + " <span class=\"note\">(" + std::to_string(n.successes) +
         "/" + std::to_string(n.episodes) + ")</span></td>";
}

std::string MmCell(double mm) {
  if (!std::isfinite(mm)) return "<td class=\"num\" data-v=\"-1\">&ndash;</td>";
  return "<td class=\"num\" data-v=\"" + HtmlEscape(Fixed(mm, 3)) + "\">" +
         HtmlEscape(Fixed(mm, 0)) + "</td>";
}

// index.html's task-success table: a row per replay (the control first), a column per template
// any replay has (those whose control success is below 90 % marked with a dagger).
std::string ReplayTableHtml(const std::vector<ReportReplay>& replays) {
  std::vector<std::string> templates;
  for (const ReportReplay& r : replays) {
    for (const auto& t : r.templates) {
      if (std::find(templates.begin(), templates.end(), t.first) == templates.end())
        templates.push_back(t.first);
    }
  }
  std::sort(templates.begin(), templates.end());
  const ReportReplay* control = nullptr;
  for (const ReportReplay& r : replays) {
    if (r.control && control == nullptr) control = &r;
  }
  auto count = [](const ReportReplay& r, const std::string& t) {
    for (const auto& x : r.templates) {
      if (x.first == t) return x.second;
    }
    return ReportReplayCount{};
  };
  std::ostringstream h;
  h << "<h2>Task success in open-loop replay</h2>\n<p class=\"note\">Each trajectory replayed "
       "open-loop in MuJoCo on the episode's scene, success judged by the template's own goal "
       "(idm replay, docs/REPLAY.md). Cells: success rate (successes/episodes); heavy: episodes "
       "with at least half of their frames heavily truncated; grasp EE error: the median "
       "distance between the predicted and the ground-truth gripper centre at the plan's grasp "
       "frames [mm], over the episodes that succeeded / failed.";
  if (control != nullptr) {
    h << " The ground-truth replay is the control; &dagger;: a template where the control "
         "itself succeeds on less than 90 % of the episodes (the simulation of its plan, not a "
         "model, limits it).";
  } else {
    h << " No ground-truth replay given (idm replay --ground-truth): there is no control row.";
  }
  h << "</p>\n<div class=\"table-wrap\"><table class=\"sortable-table\" id=\"replay-table\">\n"
       "<thead><tr><th data-col=\"0\">replay</th><th data-col=\"1\">all</th>";
  int col = 2;
  for (const std::string& t : templates) {
    const ReportReplayCount c = control ? count(*control, t) : ReportReplayCount{};
    const bool weak = c.episodes > 0 && c.successes < 0.9 * c.episodes;
    h << "<th data-col=\"" << col++ << "\">" << HtmlEscape(t) << (weak ? " &dagger;" : "")
      << "</th>";
  }
  h << "<th data-col=\"" << col << "\">heavy</th><th data-col=\"" << col + 1
    << "\">grasp EE error, success</th><th data-col=\"" << col + 2
    << "\">grasp EE error, failure</th></tr></thead>\n<tbody>\n";
  std::vector<const ReportReplay*> rows;
  if (control != nullptr) rows.push_back(control);
  for (const ReportReplay& r : replays) {
    if (&r != control) rows.push_back(&r);
  }
  for (const ReportReplay* r : rows) {
    h << "<tr class=\"replay-row" << (r->control ? " control" : "") << "\"><td title=\""
      << HtmlEscape(r->source) << "\">" << HtmlEscape(r->name) << "</td>" << ReplayCell(r->all);
    for (const std::string& t : templates) h << ReplayCell(count(*r, t));
    h << ReplayCell(r->heavy) << MmCell(r->grasp_error_success_mm)
      << MmCell(r->grasp_error_failure_mm) << "</tr>\n";
  }
  h << "</tbody></table></div>\n";
  return h.str();
}

// A share or entropy cell: 3 decimals shown, data-v 6; "n/a" (data-v -1) when not finite.
std::string RateCell(double v) {
  if (!std::isfinite(v)) return "<td class=\"num\" data-v=\"-1\">n/a</td>";
  return "<td class=\"num\" data-v=\"" + HtmlEscape(Fixed(v, 6)) + "\">" + HtmlEscape(Fixed(v, 3)) +
         "</td>";
}

// index.html's "DFA weights" table: a row per method with DFA weights, a share column per
// angle of any of them (n/a for a method without that angle). Empty without such a method.
std::string DfaWeightsTableHtml(const std::vector<ReportMethod>& methods) {
  std::vector<double> angles;
  for (const ReportMethod& m : methods) {
    if (!m.dfa_weights) continue;
    for (double a : m.dfa_weights->angles_deg) {
      if (std::find(angles.begin(), angles.end(), a) == angles.end()) angles.push_back(a);
    }
  }
  bool any = false;
  for (const ReportMethod& m : methods) any = any || m.dfa_weights.has_value();
  if (!any) return "";
  std::sort(angles.begin(), angles.end());
  std::ostringstream h;
  h << "<h2>DFA weights</h2>\n<p class=\"note\">How each method with DFA uses its direction "
       "weights w_t over all its predicted frames: entropy H(w_t) / log A (1: uniform over the A "
       "angles, 0: one-hot), the share of one-hot frames (max w &gt; 0.99), and per DFA angle the "
       "share of frames whose largest weight is on it (docs/DIAGNOSTICS.md, idm orient).</p>\n"
       "<div class=\"table-wrap\"><table class=\"sortable-table\" id=\"dfa-weights-table\">\n"
       "<thead><tr><th rowspan=\"2\" data-col=\"0\">method</th><th rowspan=\"2\" "
       "data-col=\"1\">frames</th><th rowspan=\"2\" data-col=\"2\">entropy mean</th><th "
       "rowspan=\"2\" data-col=\"3\">entropy median</th><th rowspan=\"2\" "
       "data-col=\"4\">one-hot share</th><th colspan=\""
    << angles.size() << "\">share of frames per dominant angle</th></tr>\n<tr>";
  int col = 5;
  for (double a : angles) {
    std::ostringstream deg;
    deg << a;
    h << "<th data-col=\"" << col++ << "\">" << HtmlEscape(deg.str()) << "&deg;</th>";
  }
  h << "</tr></thead>\n<tbody>\n";
  for (const ReportMethod& m : methods) {
    if (!m.dfa_weights) continue;
    const ReportDfaWeights& w = *m.dfa_weights;
    h << "<tr class=\"dfa-weights-row\"><td title=\"" << HtmlEscape(m.source) << "\">"
      << HtmlEscape(m.name) << "</td><td class=\"num\" data-v=\"" << w.frames << "\">" << w.frames
      << "</td>" << RateCell(w.entropy_mean) << RateCell(w.entropy_median)
      << RateCell(w.one_hot_share);
    for (double a : angles) {
      double share = std::nan("");
      for (size_t k = 0; k < w.angles_deg.size() && k < w.dominant_shares.size(); ++k) {
        if (w.angles_deg[k] == a) share = w.dominant_shares[k];
      }
      h << RateCell(share);
    }
    h << "</tr>\n";
  }
  h << "</tbody></table></div>\n";
  return h.str();
}

std::string IndexHtml(const ReportInput& in) {
  std::ostringstream h;
  h << PageHead(in.title + " - summary", in.episodes);
  h << "<h1>" << HtmlEscape(in.title) << "</h1>\n";
  h << "<p class=\"note\">dataset: " << HtmlEscape(in.dataset) << "; heavy truncation: occupancy "
    << "&le; " << HtmlEscape(Fixed(in.heavy_threshold, 3)) << "; " << in.cases.size()
    << " failure cases on <a href=\"cases.html\">cases.html</a>.</p>\n";
  for (const std::string& n : in.notes) h << "<p class=\"note\">" << HtmlEscape(n) << "</p>\n";
  h << "<h2>Metrics</h2>\n";
  h << "<p class=\"note\">acc: share of frames with every dimension within tolerance; acc/dim: "
       "mean per-dimension within-tolerance rate; L1: mean summed |pred - gt| (rad for joints, "
       "[0,1] for grippers). Click a column to sort.</p>\n";
  const auto& columns = ReportSubsetColumns();
  h << "<p class=\"note\">heavy visible: heavy frames with both arms partly in the image; "
       "absent: heavy frames with at least one arm entirely outside it (per-arm occupancy 0); "
       "n/a: no such frames, or no per-arm occupancy in the predictions.</p>\n";
  h << "<div class=\"table-wrap\"><table class=\"sortable-table\" "
       "id=\"metrics-table\">\n<thead><tr><th rowspan=\"2\" "
       "data-col=\"0\">method</th>";
  for (const auto& c : columns) h << "<th colspan=\"4\">" << HtmlEscape(c.second) << "</th>";
  h << "</tr>\n<tr>";
  int col = 1;
  for (size_t s = 0; s < columns.size(); ++s) {
    for (const char* name : {"frames", "acc", "acc/dim", "L1"}) {
      h << "<th data-col=\"" << col++ << "\">" << name << "</th>";
    }
  }
  h << "</tr></thead>\n<tbody>\n";
  for (const ReportMethod& m : in.methods) {
    h << "<tr class=\"method-row\"><td title=\"" << HtmlEscape(m.source) << "\">"
      << HtmlEscape(m.name) << "</td>";
    for (const auto& column : columns) {
      const ReportSubset* found = nullptr;
      for (const ReportSubset& x : m.subsets) {
        if (x.name == column.first) found = &x;
      }
      if (found != nullptr && !found->known) found = nullptr;
      if (found == nullptr || found->frames == 0) {
        h << "<td class=\"num\" data-v=\"" << (found ? 0 : -1) << "\">" << (found ? "0" : "n/a")
          << "</td>";
        for (int k = 0; k < 3; ++k) h << "<td class=\"num\" data-v=\"-1\">n/a</td>";
        continue;
      }
      h << "<td class=\"num\" data-v=\"" << found->frames << "\">" << found->frames << "</td>";
      for (double v : {found->acc, found->acc_per_dim, found->l1}) {
        h << "<td class=\"num\" data-v=\"" << HtmlEscape(Fixed(v, 6)) << "\">"
          << HtmlEscape(Fixed(v, 3)) << "</td>";
      }
    }
    h << "</tr>\n";
  }
  h << "</tbody></table></div>\n";
  h << DfaWeightsTableHtml(in.methods);
  if (!in.replays.empty()) h << ReplayTableHtml(in.replays);
  if (in.episodes) {
    h << "<p>Every evaluated episode has a page with the overlay video, trajectories, occupancy, "
         "DFA weights and a 3D view: <a href=\"episodes.html\">episode index</a>.</p>\n";
  }
  if (!in.flags_source.empty()) {
    h << "<h2>Flags</h2>\n<p class=\"note\">" << in.flags.size() << " flag(s) from "
      << HtmlEscape(in.flags_source) << " (exported from the episode pages).</p>\n";
    if (!in.flags.empty()) {
      h << "<table class=\"flags-list\" id=\"flags-table\"><thead><tr><th>task</th><th>episode"
           "</th><th>frame</th><th>note</th><th>created</th></tr></thead>\n<tbody>\n";
      for (const ReportFlag& f : in.flags) {
        const std::string frame = f.frame >= 0 ? std::to_string(f.frame) : "episode";
        h << "<tr class=\"flag-row\"><td>" << HtmlEscape(f.task) << "</td><td>";
        if (!f.page.empty()) {
          h << "<a href=\"" << HtmlEscape(f.page)
            << (f.frame >= 0 ? "#frame=" + std::to_string(f.frame) : std::string()) << "\">"
            << HtmlEscape(f.episode) << "</a>";
        } else {
          h << HtmlEscape(f.episode) << " <span class=\"note\">(not in this report)</span>";
        }
        h << "</td><td class=\"num\">" << frame << "</td><td>" << HtmlEscape(f.note) << "</td><td>"
          << HtmlEscape(f.created) << "</td></tr>\n";
      }
      h << "</tbody></table>\n";
    }
  }
  h << "<h2>Figures</h2>\n";
  if (in.figures.empty()) {
    h << "<p class=\"note\">no figures (pass --figures FIGDIR, the output of idm figures).</p>\n";
  }
  for (const ReportFigure& f : in.figures) {
    h << "<figure class=\"figure\" id=\"fig-" << HtmlEscape(f.name) << "\"><img src=\""
      << HtmlEscape(f.png) << "\" alt=\"" << HtmlEscape(f.title) << "\"><figcaption><b>"
      << HtmlEscape(f.title) << "</b> " << HtmlEscape(f.caption);
    for (const std::string& o : f.others) {
      h << " <a href=\"" << HtmlEscape(o) << "\">" << HtmlEscape(LowerExtension(o)) << "</a>";
    }
    h << "</figcaption></figure>\n";
  }
  // report.js makes the summary's tables sortable (it builds nothing else on this page).
  h << "<script src=\"dom.js\"></script>\n<script src=\"report.js\"></script>\n</body>\n</html>\n";
  return h.str();
}

std::string CasesHtml(const ReportInput& in) {
  std::ostringstream h;
  h << PageHead(in.title + " - failure cases", in.episodes);
  h << "<h1>Failure cases</h1>\n";
  h << "<p class=\"note\">The worst windows by error (L1 of the frame: summed |pred - gt|), "
       "centred on the frame, ranked heavy-truncation cases first (by L1), then the worst light "
       "ones for contrast; heavy truncation = occupancy &le; "
    << HtmlEscape(Fixed(in.heavy_threshold, 3)) << ". Images: " << HtmlEscape(in.image_kind)
    << ". Trajectory: the worst dimension over &plusmn;" << in.window << " frames.";
  if (!in.orientation_note.empty()) h << " " << HtmlEscape(in.orientation_note);
  h << " Filters and sort order live in the URL hash (e.g. cases.html#occ=heavy&amp;sort=l1), so "
       "a view can be bookmarked.</p>\n";
  h << "<noscript><p>The case table is built by report.js; enable JavaScript.</p></noscript>\n";
  h << "<div class=\"filters\">"
       "<label>truncation <select id=\"f-occ\" data-key=\"occ\"><option value=\"all\">all</option>"
       "<option value=\"light\">light</option><option value=\"heavy\">heavy</option>"
       "<option value=\"severe\">severe mask failure</option></select></label>"
       "<label>task <select id=\"f-task\" data-key=\"task\"></select></label>"
       "<label>episode <select id=\"f-episode\" data-key=\"episode\"></select></label>"
       "<label>method <select id=\"f-method\" data-key=\"method\"></select></label>"
       "<span id=\"status\"></span></div>\n";
  h << "<div class=\"table-wrap\"><table id=\"cases-table\">\n<thead><tr>"
       "<th data-sort=\"rank\">#</th><th data-sort=\"method\">method</th>"
       "<th data-sort=\"task\">task</th><th data-sort=\"episode\">episode</th>"
       "<th data-sort=\"frame\">frame</th><th data-sort=\"occupancy\">occupancy</th>"
       "<th data-sort=\"l1\">L1</th><th data-sort=\"worst\">worst dim</th>"
       "<th>image</th><th>mask</th><th>|error| per dimension</th>";
  if (!in.dfa_angles_deg.empty()) h << "<th>DFA weights vs link orientation</th>";
  h << "<th>trajectory</th></tr></thead>\n<tbody id=\"cases-body\"></tbody>\n</table></div>\n";
  h << "<script type=\"application/json\" id=\"report-data\">"
    << ScriptSafeJson(ReportCasesJson(in)) << "</script>\n";
  h << "<script src=\"dom.js\"></script>\n<script src=\"report.js\"></script>\n</body>\n</html>\n";
  return h.str();
}

}  // namespace

std::string HtmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string ScriptSafeJson(const nlohmann::json& j) {
  const std::string text = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::string out;
  out.reserve(text.size() + 16);
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '<') {
      out += "\\u003c";
    } else if (c == '>') {
      out += "\\u003e";
    } else if (c == '&') {
      out += "\\u0026";
    } else if (c == '\xE2' && i + 2 < text.size() && text[i + 1] == '\x80' &&
               (text[i + 2] == '\xA8' || text[i + 2] == '\xA9')) {
      out += text[i + 2] == '\xA8' ? "\\u2028" : "\\u2029";
      i += 2;
    } else {
      out += c;
    }
  }
  return out;
}

nlohmann::json ReportCasesJson(const ReportInput& in) {
  nlohmann::json j = {{"title", in.title},
                      {"dataset", in.dataset},
                      {"heavy_threshold", in.heavy_threshold},
                      {"window", in.window},
                      {"image_kind", in.image_kind},
                      {"orientation_note", in.orientation_note},
                      {"action_names", in.action_names},
                      {"dfa_angles_deg", in.dfa_angles_deg},
                      {"methods", nlohmann::json::array()},
                      {"cases", nlohmann::json::array()}};
  for (const ReportMethod& m : in.methods) {
    j["methods"].push_back({{"name", m.name}, {"source", m.source}});
  }
  for (size_t i = 0; i < in.cases.size(); ++i) {
    const ReportCase& c = in.cases[i];
    const std::string id = CaseId(i);
    nlohmann::json cj = {{"id", id},
                         {"rank", i + 1},
                         {"method", c.method},
                         {"task", c.task},
                         {"episode", c.episode},
                         {"frame", c.frame},
                         {"occupancy", c.occupancy},
                         {"heavy", c.heavy},
                         {"mask_corrupted", c.mask_corrupted},
                         {"l1", c.l1},
                         {"dim_error", c.dim_error},
                         {"worst_dim", c.worst_dim},
                         {"dfa_weights", c.dfa_weights},
                         {"orientation", c.orientation},
                         {"orientation_segments", c.orientation_segments},
                         {"traj_frames", c.traj_frames},
                         {"traj_gt", c.traj_gt},
                         {"traj_pred", c.traj_pred},
                         {"image", nullptr},
                         {"mask", nullptr},
                         {"episode_page", c.episode_page}};
    if (!c.image.empty()) cj["image"] = "cases/" + id + "_image.png";
    if (!c.mask.empty()) cj["mask"] = "cases/" + id + "_mask.png";
    j["cases"].push_back(cj);
  }
  return j;
}

void WriteHtmlReport(const ReportInput& input, const std::string& out_dir) {
  for (const ReportCase& c : input.cases) {
    IDM_ASSERT(c.method >= 0 && c.method < static_cast<int>(input.methods.size()),
               "report case names a method out of range");
  }
  fs::create_directories(out_dir);
  for (size_t i = 0; i < input.cases.size(); ++i) {
    const ReportCase& c = input.cases[i];
    const std::string id = CaseId(i);
    if (!c.image.empty()) {
      WritePng(SafeJoin(out_dir, "cases/" + id + "_image.png", out_dir, "case image"), c.image);
    }
    if (!c.mask.empty()) {
      WritePng(SafeJoin(out_dir, "cases/" + id + "_mask.png", out_dir, "case mask"), c.mask);
    }
  }
  WriteFileAtomic(SafeJoin(out_dir, "report.css", out_dir, "report.css"), kCss);
  WriteFileAtomic(SafeJoin(out_dir, "dom.js", out_dir, "dom.js"), report_js::kDomJs);
  WriteFileAtomic(SafeJoin(out_dir, "report.js", out_dir, "report.js"), kJs);
  WriteFileAtomic(SafeJoin(out_dir, "cases.html", out_dir, "cases.html"), CasesHtml(input));
  WriteFileAtomic(SafeJoin(out_dir, "index.html", out_dir, "index.html"), IndexHtml(input));
}

}  // namespace idm::viz
