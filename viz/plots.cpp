// gnuplot figure writer (viz/plots.h).
#include "viz/plots.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "common/error.h"
#include "common/io.h"

namespace idm::viz {
namespace {

namespace fs = std::filesystem;

constexpr int kExecFailed = 127;

bool ValidName(const std::string& name) {
  if (name.empty()) return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string CommentLine(const std::string& text) {
  std::string s = text;
  for (char& c : s) {
    if (static_cast<unsigned char>(c) < 0x20) c = ' ';
  }
  return "# " + s + "\n";
}

std::string ColumnName(const std::string& name) {
  std::string s = name.empty() ? "_" : name;
  for (char& c : s) {
    if (static_cast<unsigned char>(c) <= 0x20) c = '_';
  }
  return s;
}

std::string Extension(const std::string& format) {
  if (format == "png" || format == "pdf" || format == "svg") return "." + format;
  ThrowInputError("figure formats", "format", "png, pdf or svg", "'" + format + "'");
}

}  // namespace

std::string GnuplotQuote(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    if (c == '\'') {
      out += "''";
    } else if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      out += ' ';
    } else {
      out += c;
    }
  }
  out += "'";
  return out;
}

std::string DatNumber(double value) {
  if (!std::isfinite(value)) return "NaN";
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.9g", value);
  return buf;
}

std::string FormatData(const std::string& figure_title, const std::vector<DataBlock>& blocks) {
  std::ostringstream os;
  os << CommentLine(figure_title);
  for (size_t b = 0; b < blocks.size(); ++b) {
    const DataBlock& block = blocks[b];
    if (b > 0) os << "\n\n";
    os << CommentLine("index " + std::to_string(b) + ": " + block.title);
    for (const std::string& note : block.notes) os << CommentLine(note);
    std::string header;
    for (size_t c = 0; c < block.columns.size(); ++c) {
      header += (c ? " " : "") + ColumnName(block.columns[c]);
    }
    os << CommentLine(header);
    for (size_t r = 0; r < block.rows.size(); ++r) {
      const std::vector<double>& row = block.rows[r];
      IDM_ASSERT(row.size() == block.columns.size(),
                 "data block '" << block.title << "' row " << r << " has " << row.size()
                                << " values for " << block.columns.size() << " columns");
      for (size_t c = 0; c < row.size(); ++c) os << (c ? " " : "") << DatNumber(row[c]);
      os << "\n";
    }
    if (block.rows.empty()) os << CommentLine("(no rows)");
  }
  return os.str();
}

std::string FigureScript(const FigureSpec& spec) {
  const std::string& n = spec.name;
  std::ostringstream os;
  os << CommentLine(n + ".gp: " + spec.title);
  for (const std::string& line : spec.about) os << CommentLine(line);
  os << "#\n"
     << "# Data: " << n << ".dat (blocks are gnuplot's `index 0`, `index 1`, ...).\n"
     << "# Restyle freely, then rerun in this folder:\n"
     << "#   gnuplot " << n << ".gp                     -> " << n << ".png\n"
     << "#   gnuplot -e \"term='pdf'\" " << n << ".gp     -> " << n << ".pdf (png, pdf or svg)\n"
     << "#   gnuplot -e \"term='svg'; out='x.svg'\" " << n << ".gp\n\n"
     << "if (!exists(\"term\")) term = 'png'\n"
     << "if (!exists(\"out\")) out = " << GnuplotQuote(n) << " . '.' . term\n"
     << "datafile = " << GnuplotQuote(n + ".dat") << "\n"
     << "width_in = " << DatNumber(spec.width_in) << "; height_in = " << DatNumber(spec.height_in)
     << "; font_pt = " << DatNumber(spec.font_pt) << "; png_dpi = " << spec.png_dpi << "\n"
     << "fontspec = sprintf(',%g', font_pt); smallfont = sprintf(',%g', font_pt - 1)\n"
     << "# Same physical size in every format: PDF in inches, PNG at png_dpi, SVG at 96 px/in\n"
     << "# (its font scaled so text keeps its size relative to the figure).\n"
     << "if (term eq 'png') {\n"
     << "  set terminal pngcairo noenhanced size int(width_in * png_dpi), int(height_in * "
        "png_dpi) \\\n"
     << "    font fontspec fontscale png_dpi / 72.0 linewidth png_dpi / 72.0\n"
     << "} else { if (term eq 'pdf') {\n"
     << "  set terminal pdfcairo noenhanced size width_in * 1in, height_in * 1in font fontspec\n"
     << "} else { if (term eq 'svg') {\n"
     << "  set terminal svg noenhanced size int(width_in * 96), int(height_in * 96) \\\n"
     << "    font sprintf(',%g', font_pt * 96.0 / 72.0) linewidth 96.0 / 72.0\n"
     << "} else {\n"
     << "  print 'term must be png, pdf or svg, not ', term\n"
     << "  exit status 1\n"
     << "} } }\n"
     << "set output out\n"
     << "set encoding utf8\n"
     << "set border lw 0.8\n"
     << "set tics scale 0.6 nomirror\n"
     << "set key noautotitle\n"
     << "set style fill solid 0.85 noborder\n\n"
     << spec.body;
  if (!spec.body.empty() && spec.body.back() != '\n') os << "\n";
  os << "unset output\n";
  return os.str();
}

std::string GnuplotExecutable(const PlotOptions& options) {
  if (!options.gnuplot.empty()) return options.gnuplot;
  const char* env = std::getenv("IDM_GNUPLOT");
  if (env != nullptr && *env != '\0') return env;
  return "gnuplot";
}

std::string RunGnuplot(const std::string& dir, const std::vector<std::string>& args,
                       const std::string& what, const PlotOptions& options) {
  const std::string exe = GnuplotExecutable(options);
  std::vector<std::string> argv_s = {exe};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  int fds[2];
  if (::pipe(fds) != 0) {
    ThrowInputError(what, "gnuplot", "a pipe to read gnuplot's messages", std::strerror(errno));
  }
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    ThrowInputError(what, "gnuplot", "a child process", std::strerror(err));
  }
  if (pid == 0) {  // child: only async-signal-safe calls
    ::close(fds[0]);
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::close(fds[1]);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, 0);
    if (::chdir(dir.c_str()) != 0) ::_exit(kExecFailed - 1);
    ::execvp(argv[0], argv.data());
    static const char kMsg[] = "idm: exec of gnuplot failed\n";
    (void)!::write(2, kMsg, sizeof(kMsg) - 1);
    ::_exit(kExecFailed);
  }
  ::close(fds[1]);
  std::string output;
  char buf[4096];
  for (;;) {
    const ssize_t got = ::read(fds[0], buf, sizeof(buf));
    if (got > 0) {
      output.append(buf, static_cast<size_t>(got));
    } else if (got < 0 && errno == EINTR) {
      continue;
    } else {
      break;
    }
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code == kExecFailed && output.find("idm: exec of gnuplot failed") != std::string::npos) {
    ThrowInputError(exe, "",
                    "the gnuplot executable (Debian package gnuplot-nox; or set IDM_GNUPLOT)",
                    "not found or not executable");
  }
  if (code == kExecFailed - 1) {
    ThrowInputError(dir, "", "a folder gnuplot can run in", "cannot enter it");
  }
  if (code != 0) {
    while (!output.empty() && (output.back() == '\n' || output.back() == ' ')) output.pop_back();
    ThrowInputError(what, "gnuplot", "a script gnuplot runs without error",
                    (WIFEXITED(status) ? "exit status " + std::to_string(code)
                                       : std::string("killed by a signal")) +
                        ", gnuplot said:\n" + output);
  }
  return output;
}

FigureFiles WriteFigure(const FigureSpec& spec, const std::string& dir,
                        const PlotOptions& options) {
  if (!ValidName(spec.name)) {
    ThrowInputError("figure", "name", "letters, digits, '_' and '-'", "'" + spec.name + "'");
  }
  std::vector<std::string> exts;
  for (const std::string& f : options.formats) exts.push_back(Extension(f));
  fs::create_directories(dir);
  FigureFiles files;
  files.dat = spec.name + ".dat";
  files.gp = spec.name + ".gp";
  WriteFileAtomic((fs::path(dir) / files.dat).string(), FormatData(spec.title, spec.blocks));
  const std::string gp_path = (fs::path(dir) / files.gp).string();
  WriteFileAtomic(gp_path, FigureScript(spec));
  for (size_t i = 0; i < exts.size(); ++i) {
    const std::string& format = options.formats[i];
    const std::string final_name = spec.name + exts[i];
    const std::string tmp_name = "." + spec.name + ".tmp-" + std::to_string(::getpid()) + exts[i];
    const fs::path tmp = fs::path(dir) / tmp_name;
    std::string out;
    try {
      out = RunGnuplot(
          dir, {"-e", "term=" + GnuplotQuote(format) + "; out=" + GnuplotQuote(tmp_name), files.gp},
          gp_path, options);
    } catch (...) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw;
    }
    std::error_code ec;
    if (!fs::is_regular_file(tmp, ec) || fs::file_size(tmp, ec) == 0) {
      fs::remove(tmp, ec);
      ThrowInputError(gp_path, "output", "gnuplot to write the " + format + " file",
                      "no output (" + (out.empty() ? std::string("no message") : out) + ")");
    }
    fs::rename(tmp, fs::path(dir) / final_name);
    if (!out.empty()) files.warnings += out;
    if (format == "png") files.png = final_name;
    if (format == "pdf") files.pdf = final_name;
    if (format == "svg") files.svg = final_name;
  }
  return files;
}

std::vector<std::string> ParseFormats(const std::string& list) {
  std::vector<std::string> formats;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item != "png" && item != "pdf" && item != "svg") {
      ThrowInputError("--formats", "", "a comma list of png, pdf, svg", "'" + item + "'");
    }
    formats.push_back(item);
  }
  if (formats.empty()) ThrowInputError("--formats", "", "a comma list of png, pdf, svg", "nothing");
  return formats;
}

std::string PaletteColour(size_t i) {
  // Paul Tol's bright scheme (7), then teal, orange and black so that the eight methods of
  // Table 1 (plus references) get distinct colours.
  static const char* const kPalette[] = {"#4477aa", "#ee6677", "#228833", "#ccbb44", "#66ccee",
                                         "#aa3377", "#bbbbbb", "#009988", "#ee7733", "#000000"};
  constexpr size_t kN = sizeof(kPalette) / sizeof(kPalette[0]);
  return std::string("'") + kPalette[i % kN] + "'";
}

}  // namespace idm::viz
