// A small figure writer on gnuplot (`idm figures`, docs/FIGURES.md). No torch, no GL.
//
// Each figure NAME becomes, in one folder:
//   NAME.dat  the numbers, whitespace columns; blocks separated by two blank lines (gnuplot's
//             `index i`), each with a header comment naming its columns;
//   NAME.gp   a readable gnuplot script that a researcher can restyle and rerun there:
//               gnuplot NAME.gp                    -> NAME.png
//               gnuplot -e "term='pdf'" NAME.gp    -> NAME.pdf   (term: png, pdf or svg)
//             It sets the terminal itself from the variable `term` (pngcairo at 300 dpi,
//             pdfcairo, svg), all three at the same physical size (paper column width by
//             default: 3.5 in x 2.4 in, 8 pt fonts), text not enhanced (underscores print as
//             they are);
//   NAME.png, NAME.pdf, NAME.svg  made by running gnuplot on NAME.gp, once per format.
// Every file is written atomically: the data and script through WriteFileAtomic, the images to a
// temporary name in the folder that is renamed once gnuplot succeeded.
//
// gnuplot is found as $IDM_GNUPLOT, else `gnuplot` on PATH (Debian package gnuplot-nox).
// Strings from data (titles, method names) must enter scripts through GnuplotQuote.
#pragma once

#include <string>
#include <vector>

namespace idm::viz {

/// A gnuplot string literal for any text: single-quoted (no backslash escapes, no backquote
/// command substitution, no macros), a quote doubled, control characters (newlines, tabs)
/// replaced by spaces. E.g. a'b -> 'a''b'.
std::string GnuplotQuote(const std::string& text);

/// A number for a data file: shortest round-trip form (%.9g), "NaN" when not finite (gnuplot
/// skips NaN points).
std::string DatNumber(double value);

/// One block of a data file.
struct DataBlock {
  std::string title;                      ///< comment line above the block
  std::vector<std::string> columns;       ///< column names (spaces become '_')
  std::vector<std::vector<double>> rows;  ///< each with columns.size() values
  std::vector<std::string> notes;         ///< more comment lines (e.g. "method 0 = stableidm")
};

/// The text of a data file: "# <figure title>" then, per block, "# <block title>", notes,
/// "# col1 col2 ..." and the rows; blocks separated by two blank lines. Throws InternalError when
/// a row's size differs from the number of columns.
std::string FormatData(const std::string& figure_title, const std::vector<DataBlock>& blocks);

struct FigureSpec {
  std::string name;                ///< file stem: letters, digits, '_' and '-' only
  std::string title;               ///< first line of the .dat and the .gp (not drawn by itself)
  std::vector<std::string> about;  ///< comment lines at the top of the .gp (what is drawn)
  std::vector<DataBlock> blocks;   ///< NAME.dat
  /// gnuplot commands after the terminal setup; the variable `datafile` holds 'NAME.dat', and
  /// `font_pt` the font size (for `font sprintf(',%g', font_pt - 1)` and the like).
  std::string body;
  double width_in = 3.5, height_in = 2.4;
  double font_pt = 8;
  int png_dpi = 300;
};

/// The files of a figure, names relative to its folder ("" for a format not made).
struct FigureFiles {
  std::string dat, gp, png, pdf, svg;
  std::string warnings;  ///< what gnuplot printed on success (empty when nothing)
};

struct PlotOptions {
  std::string gnuplot;                                       ///< "" = $IDM_GNUPLOT, else "gnuplot"
  std::vector<std::string> formats = {"png", "pdf", "svg"};  ///< subset of png, pdf, svg
};

/// The whole NAME.gp text of a figure (header, terminal selection, body).
std::string FigureScript(const FigureSpec& spec);

/// Writes NAME.dat and NAME.gp into `dir` (created when missing) and makes the images.
/// Throws InputError when gnuplot is missing ("gnuplot" file, install gnuplot-nox), when it fails
/// (the .gp file, with gnuplot's messages) or writes no output, and for a bad name or format.
FigureFiles WriteFigure(const FigureSpec& spec, const std::string& dir,
                        const PlotOptions& options = {});

/// Runs gnuplot with `args` in folder `dir`; returns its combined stdout + stderr. Throws
/// InputError as WriteFigure for a missing gnuplot or a non-zero exit (`what` names the script).
std::string RunGnuplot(const std::string& dir, const std::vector<std::string>& args,
                       const std::string& what, const PlotOptions& options = {});

/// The gnuplot executable used (options.gnuplot, $IDM_GNUPLOT, or "gnuplot").
std::string GnuplotExecutable(const PlotOptions& options = {});

/// The formats of a comma list ("png,pdf,svg"); throws InputError("--formats", ...) for an
/// item other than png, pdf or svg, or an empty list.
std::vector<std::string> ParseFormats(const std::string& list);

/// Colour i (cycling after 10) of a colour-blind safe palette (Paul Tol's "bright", 7 colours,
/// then teal, orange and black) as a quoted gnuplot string, e.g. '#4477aa'.
std::string PaletteColour(size_t i);

}  // namespace idm::viz
