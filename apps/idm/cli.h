// The `idm` command line: a dispatch table of (name, RunXxx) like COLMAP's, each command a
// function RunXxx(argc, argv) that parses its own flags with CLI11 and returns an exit code.
//
// Exit codes: 0 success, 1 bad input or a failed job (the message names the file and field),
// 2 usage errors (unknown command or flag, missing or malformed argument).
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace idm {
class InputError;
}

namespace idm::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

using CommandFn = std::function<int(int argc, char** argv)>;

struct Command {
  std::string name;
  std::string summary;
  CommandFn run;
};

/// The top-level table (robot, demo, ...).
const std::vector<Command>& Commands();

/// `idm <command> ...`: dispatches to the command; prints the table for --help / no command.
int Main(int argc, char** argv);

/// Dispatches argv[1] over `table` (argv[0] is the program path, e.g. "idm robot").
int Dispatch(const std::string& program, const std::string& description,
             const std::vector<Command>& table, int argc, char** argv);

/// Parses argv with `app` and runs `body`; maps --help to 0, parse errors and bad flag values
/// (IsUsageError) to 2 (parse errors with a hint to --help), other idm::InputError and
/// exceptions to 1, with "error: <message>" on stderr.
int RunApp(CLI::App& app, int argc, char** argv, const std::function<int()>& body);

/// Whether an InputError is about a flag's value (exit 2) rather than about input data or files
/// (exit 1): its file is a flag ("--size"), or its field is a flag and its source the command
/// line or a command's options ("synth options").
bool IsUsageError(const InputError& e);

// Commands (cmd_*.cpp).
int RunRobot(int argc, char** argv);
int RunRobotInfo(int argc, char** argv);
int RunRobotRender(int argc, char** argv);
int RunRobotExportBuiltin(int argc, char** argv);
int RunDemo(int argc, char** argv);
int RunDataset(int argc, char** argv);
int RunSynth(int argc, char** argv);
int RunPerturb(int argc, char** argv);
int RunPretrain(int argc, char** argv);
int RunTrain(int argc, char** argv);
int RunEval(int argc, char** argv);
int RunModels(int argc, char** argv);
int RunAnnotate(int argc, char** argv);
int RunDatasetInfo(int argc, char** argv);
int RunDatasetCheck(int argc, char** argv);
int RunDatasetShow(int argc, char** argv);
int RunRender(int argc, char** argv);
int RunOccupancy(int argc, char** argv);
int RunMasks(int argc, char** argv);
int RunSensitivity(int argc, char** argv);
int RunSmooth(int argc, char** argv);
int RunCurves(int argc, char** argv);
int RunOrient(int argc, char** argv);
int RunGeomerr(int argc, char** argv);
int RunReplay(int argc, char** argv);
int RunFigures(int argc, char** argv);
int RunReport(int argc, char** argv);

}  // namespace idm::cli
