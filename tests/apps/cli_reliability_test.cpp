// Reliability through the real `idm` executable (docs/RELIABILITY.md): bad input is refused with
// exit code 1 and a message naming the file, the field and what was expected, and leaves nothing
// in the output folder that looks complete; ids and paths from data never lead outside the output
// folder; a soak of `idm annotate` over a mix of good and bad episodes, sharded and not.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/output_lock.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/formats/predictions.h"
#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::FilesUnder;
using idm::testing::Idm;
using idm::testing::IsTempName;
using idm::testing::ReadAll;
using idm::testing::SnapshotTree;
using idm::testing::TempDir;

// ---------------------------------------------------------------------------------------------
// Helpers

void WriteAll(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

void CopyTree(const std::string& from, const std::string& to) {
  fs::remove_all(to);
  fs::copy(from, to, fs::copy_options::recursive);
}

/// Nothing under `dir` looks complete: no COMPLETE marker, none of `final_names` (file names of
/// the command's final outputs), and no temporary file of an atomic write left behind.
void ExpectNothingComplete(const std::string& dir, const std::vector<std::string>& final_names) {
  for (const std::string& rel : FilesUnder(dir)) {
    const std::string name = fs::path(rel).filename().string();
    EXPECT_NE(name, "COMPLETE") << dir << ": " << rel;
    EXPECT_FALSE(IsTempName(rel)) << dir << ": temporary file left: " << rel;
    for (const auto& f : final_names) EXPECT_NE(name, f) << dir << ": " << rel;
  }
}

/// The files of a proprio_stats.h5 (the keys the toolkit writes), read for rewriting.
struct H5Data {
  std::vector<int64_t> shape;
  std::vector<double> values;
  bool int64 = false;
};
using H5Map = std::map<std::string, H5Data>;

H5Map ReadProprioKeys(const std::string& path) {
  const idm::h5::File f = idm::h5::File::Open(path);
  H5Map m;
  for (const char* key :
       {"timestamp", "state/joint/position", "state/effector/position", "action/joint/position",
        "action/effector/position", "idm/fps", "idm/occupancy", "idm/mask_corrupted"}) {
    if (!f.HasDataset(key)) continue;
    H5Data d;
    d.shape = f.Info(key).shape;
    d.values = f.ReadDouble(key);
    d.int64 = std::string(key) == "timestamp";
    m[key] = d;
  }
  return m;
}

void WriteProprioKeys(const std::string& path, const H5Map& m) {
  idm::h5::File f = idm::h5::File::Create(path);
  for (const auto& [key, d] : m) {
    if (d.int64) {
      std::vector<int64_t> v(d.values.begin(), d.values.end());
      f.Write(key, d.shape, idm::h5::Type::kInt64, v.data());
    } else {
      f.Write(key, d.shape, idm::h5::Type::kFloat64, d.values.data());
    }
  }
  f.Close();
}

/// Rewrites robot_mask.h5 with `T` masks of w x h filled with `value`.
void WriteMasks(const std::string& path, int64_t T, int w, int h, uint8_t value) {
  std::vector<uint8_t> v(static_cast<size_t>(T) * w * h, value);
  idm::h5::File f = idm::h5::File::Create(path);
  f.Write("mask", {T, h, w}, idm::h5::Type::kUint8, v.data());
  f.Close();
}

int64_t MaskFrames(const std::string& path) {
  return idm::h5::File::Open(path).Info("mask").shape.at(0);
}

// The synthetic data: one task, episode i = "100000" + i.
constexpr const char* kTask = "synth_000";
std::string Ep(int i) { return std::to_string(100000 + i); }

std::string Proprio(const std::string& root, int i) {
  return root + "/proprio_stats/" + kTask + "/" + Ep(i) + "/proprio_stats.h5";
}
std::string Video(const std::string& root, int i) {
  return root + "/observations/" + kTask + "/" + Ep(i) + "/videos/head_color.mp4";
}
std::string MaskFile(const std::string& root, int i, const std::string& masks = "masks") {
  return root + "/observations/" + kTask + "/" + Ep(i) + "/" + masks + "/robot_mask.h5";
}
std::string Complete(const std::string& root, int i) {
  return root + "/observations/" + kTask + "/" + Ep(i) + "/COMPLETE";
}

// A dataset (3 episodes, 32x32), a tiny trained run and its eval, made once per `idm` binary and
// shared by the test processes (ctest runs each test in its own process; the first one builds it
// under a lock). Tests only read it: every corruption goes to a copy (CopyData, CopyRun).
class CliReliability : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::error_code ec;
    const auto exe_time = fs::last_write_time(IDM_EXE, ec).time_since_epoch().count();
    const fs::path base = fs::path(IDM_BINARY_DIR) / "tests" / "cli_reliability_data";
    const std::string key =
        std::to_string(fs::file_size(IDM_EXE, ec)) + "_" + std::to_string(exe_time);
    fs::create_directories(base);
    const int lock = ::open((base / ".lock").c_str(), O_CREAT | O_RDWR, 0644);
    ASSERT_GE(lock, 0) << base;
    ASSERT_EQ(::flock(lock, LOCK_EX), 0);
    const std::string d = (base / key).string();
    if (!fs::exists(d + "/READY")) {
      for (const auto& e : fs::directory_iterator(base)) {
        if (e.is_directory()) fs::remove_all(e.path());  // data of an older binary, a failed try
      }
      CmdResult r = Idm("synth --out " + d + "/data --episodes 3 --tasks 1 --size 32x32 --seed 7");
      EXPECT_EQ(r.code, 0) << r.out;
      if (r.code == 0) {
        r = Idm("train --data " + d + "/data --preset tiny --out " + d +
                "/run --steps 2 --batch-size 2 --checkpoint-every 2 --split '' --threads 1 "
                "--workers 1 --device cpu");
        EXPECT_EQ(r.code, 0) << r.out;
      }
      if (r.code == 0) {
        r = Idm("eval --run " + d + "/run --data " + d + "/data --split '' --out " + d +
                "/eval --threads 1 --device cpu");
        EXPECT_EQ(r.code, 0) << r.out;
      }
      if (r.code == 0) std::ofstream(d + "/READY") << "ok";
    }
    ::flock(lock, LOCK_UN);
    ::close(lock);
    root_ = new std::string(d);
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(root_, nullptr);
    ASSERT_TRUE(fs::exists(*root_ + "/READY")) << "the suite's setup failed";
    tmp_ = std::make_unique<TempDir>("rel_case");
  }

  static std::string Root() { return *root_; }
  static std::string Data() { return Root() + "/data"; }
  static std::string Run() { return Root() + "/run"; }
  static std::string Pred() { return Root() + "/eval/predictions.h5"; }
  /// A fresh copy of the dataset in this test's folder.
  std::string CopyData(const std::string& name = "data") {
    const std::string to = Tmp(name);
    CopyTree(Data(), to);
    return to;
  }
  std::string CopyRun(const std::string& name = "run") {
    const std::string to = Tmp(name);
    CopyTree(Run(), to);
    return to;
  }
  std::string Tmp(const std::string& rel) const { return *tmp_ / rel; }

  std::string EvalCmd(const std::string& run, const std::string& data, const std::string& out) {
    return "eval --run " + run + " --data " + data + " --split '' --out " + out +
           " --threads 1 --device cpu";
  }
  /// Runs `idm eval` on bad input: exit 1, every needle in the output, nothing complete-looking
  /// (COMPLETE, metrics.json, predictions.h5, temporaries) left in `out`.
  CmdResult ExpectEvalFails(const std::string& run, const std::string& data, const std::string& out,
                            const std::vector<std::string>& needles) {
    CmdResult r = Idm(EvalCmd(run, data, out));
    EXPECT_EQ(r.code, 1) << r.out;
    for (const std::string& needle : needles) {
      EXPECT_TRUE(Contains(r.out, needle)) << "no '" << needle << "' in:\n" << r.out;
    }
    ExpectNothingComplete(out, {"metrics.json", "predictions.h5"});
    return r;
  }
  /// Runs `idm synth --robot urdf` (one 32x32 episode) on a bad robot: exit 1, every needle in the
  /// output, nothing complete-looking (COMPLETE, episodes.csv, synth_config.json, proprio,
  /// temporaries) left in `out`.
  CmdResult ExpectSynthFails(const std::string& urdf, const std::string& out,
                             const std::vector<std::string>& needles) {
    CmdResult r = Idm("synth --out " + out + " --episodes 1 --size 32x32 --robot " + urdf);
    EXPECT_EQ(r.code, 1) << r.out;
    for (const std::string& needle : needles) {
      EXPECT_TRUE(Contains(r.out, needle)) << "no '" << needle << "' in:\n" << r.out;
    }
    ExpectNothingComplete(out, {"episodes.csv", "synth_config.json", "proprio_stats.h5"});
    return r;
  }
  std::string AnnotateCmd(const std::string& run, const std::string& input,
                          const std::string& out) {
    return "annotate --run " + run + " --input " + input + " --out " + out +
           " --threads 1 --device cpu";
  }

  static std::string* root_;
  std::unique_ptr<TempDir> tmp_;
};
std::string* CliReliability::root_ = nullptr;

/// Annotate exits 1, names the episode as failed (stderr and the shard report) with a reason
/// containing every part of `reason`, writes the other episodes, and leaves the failed one
/// without a COMPLETE marker and without its labelled proprio.
void ExpectAnnotateFails(const CmdResult& r, const std::string& out, int bad,
                         const std::vector<std::string>& reason) {
  EXPECT_EQ(r.code, 1) << r.out;
  const std::string key = std::string(kTask) + "/" + Ep(bad);
  EXPECT_TRUE(Contains(r.out, "failed: " + key + ": ")) << r.out;
  EXPECT_TRUE(Contains(r.out, "2 episodes labelled")) << r.out;
  const std::string report = out + "/annotate/shard-0000-of-0001.json";
  ASSERT_TRUE(fs::exists(report)) << r.out;
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(report));
  ASSERT_EQ(j["failed"].size(), 1u) << j.dump(2);
  EXPECT_EQ(j["failed"][0]["episode"], Ep(bad));
  const std::string why = j["failed"][0]["reason"];
  for (const auto& part : reason) EXPECT_TRUE(Contains(why, part)) << why;
  EXPECT_EQ(j["written"].size(), 2u) << j.dump(2);
  EXPECT_FALSE(fs::exists(Complete(out, bad)));
  EXPECT_FALSE(fs::exists(Proprio(out, bad)));
  for (int i = 0; i < 3; ++i) {
    if (i != bad) {
      EXPECT_TRUE(fs::exists(Complete(out, i))) << i;
    }
  }
  for (const std::string& rel : FilesUnder(out)) EXPECT_FALSE(IsTempName(rel)) << rel;
}

// ---------------------------------------------------------------------------------------------
// Robot descriptions

TEST_F(CliReliability, MalformedUrdfIsRefusedByRobotAndSynth) {
  const std::string urdf = Tmp("bad.urdf");
  WriteAll(urdf, "<robot name=\"r\"><link name=\"a\"><visual></link>\n");  // not well formed
  CmdResult r = Idm("robot info --robot " + urdf);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, urdf)) << r.out;
  EXPECT_TRUE(Contains(r.out, "error: ")) << r.out;

  r = ExpectSynthFails(urdf, Tmp("s"), {urdf});

  // Well-formed XML that is not a robot of two 7-DoF arms: synth says what it needs.
  WriteAll(urdf,
           "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" "
           "type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/>"
           "<limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>\n");
  r = Idm("robot info --robot " + urdf);
  EXPECT_EQ(r.code, 0) << r.out;  // a valid (if small) robot
  r = ExpectSynthFails(urdf, Tmp("s2"), {urdf});
}

TEST_F(CliReliability, TruncatedUrdfIsRefusedByRobotAndSynth) {
  CmdResult r = Idm("robot export-builtin --out " + Tmp("robot"));
  ASSERT_EQ(r.code, 0) << r.out;
  std::string urdf;
  for (const auto& e : fs::recursive_directory_iterator(Tmp("robot"))) {
    if (e.path().extension() == ".urdf") urdf = e.path().string();
  }
  ASSERT_FALSE(urdf.empty()) << r.out;
  ASSERT_EQ(Idm("robot info --robot " + urdf).code, 0);
  fs::resize_file(urdf, fs::file_size(urdf) / 2);
  r = Idm("robot info --robot " + urdf);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, urdf)) << r.out;
  r = ExpectSynthFails(urdf, Tmp("s"), {urdf});
}

TEST_F(CliReliability, MissingMeshIsNamedUnlessAllowed) {
  ASSERT_EQ(Idm("robot export-builtin --out " + Tmp("robot")).code, 0);
  std::string urdf, mesh;
  for (const auto& e : fs::recursive_directory_iterator(Tmp("robot"))) {
    const std::string ext = e.path().extension().string();
    if (ext == ".urdf") urdf = e.path().string();
    if (mesh.empty() && e.is_regular_file() && ext != ".urdf" && ext != ".json" && ext != ".md") {
      mesh = e.path().string();
    }
  }
  ASSERT_FALSE(urdf.empty());
  ASSERT_FALSE(mesh.empty()) << "export-builtin wrote no mesh files";
  fs::remove(mesh);
  const std::string mesh_name = fs::path(mesh).filename().string();
  CmdResult r = Idm("robot info --robot " + urdf);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, mesh_name)) << r.out;
  EXPECT_TRUE(Contains(r.out, "--allow-missing-meshes")) << r.out;
  r = ExpectSynthFails(urdf, Tmp("s"), {mesh_name});
  // Allowed: a warning naming the mesh, and the robot loads.
  r = Idm("robot info --allow-missing-meshes --robot " + urdf);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, mesh_name)) << r.out;
}

// ---------------------------------------------------------------------------------------------
// Videos

TEST_F(CliReliability, TruncatedVideoIsFoundByCheckEvalAndAnnotate) {
  const std::string data = CopyData();
  const std::string video = Video(data, 1);
  fs::resize_file(video, fs::file_size(video) / 2);
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, video)) << r.out;
  EXPECT_TRUE(Contains(r.out, "1 with problems")) << r.out;

  r = ExpectEvalFails(Run(), data, Tmp("eval"), {video, "expected "});

  r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  ExpectAnnotateFails(r, Tmp("out"), 1, {video});
}

TEST_F(CliReliability, UnreadableVideoIsFoundByCheckEvalAndAnnotate) {
  const std::string data = CopyData();
  const std::string video = Video(data, 0);
  WriteAll(video, std::string(4096, '\x5a'));  // not a video at all
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, video)) << r.out;
  EXPECT_TRUE(Contains(r.out, "a readable video")) << r.out;
  r = ExpectEvalFails(Run(), data, Tmp("eval"), {video, "a readable video"});
  r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  ExpectAnnotateFails(r, Tmp("out"), 0, {video, "a readable video"});
}

// ---------------------------------------------------------------------------------------------
// Proprio (HDF5)

TEST_F(CliReliability, ProprioWithAMissingKey) {
  const std::string data = CopyData();
  const std::string h5 = Proprio(data, 2);
  H5Map m = ReadProprioKeys(h5);
  ASSERT_EQ(m.erase("state/joint/position"), 1u);
  WriteProprioKeys(h5, m);
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, h5 + ": state/joint/position: expected a dataset of shape")) << r.out;
  EXPECT_TRUE(Contains(r.out, "found missing")) << r.out;

  r = ExpectEvalFails(Run(), data, Tmp("eval"), {h5 + ": state/joint/position"});

  r = Idm("train --data " + data + " --preset tiny --out " + Tmp("run") +
          " --steps 1 --batch-size 1 --split '' --threads 1 --device cpu");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, h5 + ": state/joint/position")) << r.out;
  ExpectNothingComplete(Tmp("run"), {"checkpoint.json", "weights.pt", "log.jsonl"});

  r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  ExpectAnnotateFails(r, Tmp("out"), 2, {h5, "state/joint/position", "missing"});
}

TEST_F(CliReliability, ProprioWithWrongShapes) {
  const std::string data = CopyData();
  const std::string h5 = Proprio(data, 0);
  H5Map m = ReadProprioKeys(h5);
  const int64_t T = m.at("timestamp").shape.at(0);
  // 13 joint columns instead of 14.
  H5Data& joints = m.at("state/joint/position");
  std::vector<double> cut;
  for (int64_t t = 0; t < T; ++t) {
    for (int c = 0; c < 13; ++c) cut.push_back(joints.values[t * 14 + c]);
  }
  joints.values = cut;
  joints.shape = {T, 13};
  WriteProprioKeys(h5, m);
  const std::string want = h5 + ": state/joint/position: expected shape [" + std::to_string(T) +
                           ", 14] (left arm 7, right arm 7), found [" + std::to_string(T) + ", 13]";
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, want)) << r.out;
  r = ExpectEvalFails(Run(), data, Tmp("eval"), {want});
  r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  ExpectAnnotateFails(r, Tmp("out"), 0, {want});

  // Effector rows that disagree with the timestamps.
  const std::string data2 = CopyData("data2");
  const std::string h5b = Proprio(data2, 1);
  H5Map m2 = ReadProprioKeys(h5b);
  H5Data& eff = m2.at("state/effector/position");
  const int64_t T2 = eff.shape.at(0);
  eff.values.resize(static_cast<size_t>((T2 - 5) * 2));
  eff.shape = {T2 - 5, 2};
  WriteProprioKeys(h5b, m2);
  r = Idm(EvalCmd(Run(), data2, Tmp("eval2")));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(
      r.out, h5b + ": state/effector/position: expected shape [" + std::to_string(T2) + ", 2]"))
      << r.out;
  ExpectNothingComplete(Tmp("eval2"), {"metrics.json", "predictions.h5"});
}

TEST_F(CliReliability, NonFiniteStates) {
  const std::string data = CopyData();
  const std::string h5 = Proprio(data, 1);
  H5Map m = ReadProprioKeys(h5);
  m.at("state/joint/position").values[5 * 14 + 3] = std::numeric_limits<double>::quiet_NaN();
  WriteProprioKeys(h5, m);
  const std::string want =
      h5 + ": state/joint/position frame 5: expected finite values, found NaN in column 3";
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, want)) << r.out;
  r = ExpectEvalFails(Run(), data, Tmp("eval"), {want});
  r = Idm("train --data " + data + " --preset tiny --out " + Tmp("run") +
          " --steps 1 --batch-size 1 --split '' --threads 1 --device cpu");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, want)) << r.out;
  ExpectNothingComplete(Tmp("run"), {"checkpoint.json", "weights.pt", "log.jsonl"});
  r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  ExpectAnnotateFails(r, Tmp("out"), 1, {want});

  // inf in a gripper state.
  const std::string data2 = CopyData("data2");
  const std::string h5b = Proprio(data2, 2);
  H5Map m2 = ReadProprioKeys(h5b);
  m2.at("state/effector/position").values[2 * 2 + 1] = std::numeric_limits<double>::infinity();
  WriteProprioKeys(h5b, m2);
  r = Idm(EvalCmd(Run(), data2, Tmp("eval2")));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, h5b + ": state/effector/position frame 2: expected finite values, "
                                    "found inf in column 1"))
      << r.out;
  ExpectNothingComplete(Tmp("eval2"), {"metrics.json", "predictions.h5"});
}

// ---------------------------------------------------------------------------------------------
// Masks

TEST_F(CliReliability, MaskFrameSizeMismatch) {
  const std::string data = CopyData();
  const std::string masks = MaskFile(data, 2);
  WriteMasks(masks, MaskFrames(masks), 48, 40, 1);  // the video is 32x32
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "mask")) << r.out;
  EXPECT_TRUE(Contains(r.out, "48x40")) << r.out;
  r = ExpectEvalFails(Run(), data, Tmp("eval"), {"32x32", "48x40", "masks"});
  r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  ExpectAnnotateFails(r, Tmp("out"), 2, {"mask size", "32x32", "48x40"});

  // As many frames as the video is part of the contract too.
  const std::string data2 = CopyData("data2");
  const std::string masks2 = MaskFile(data2, 0);
  const int64_t T = MaskFrames(masks2);
  WriteMasks(masks2, T - 10, 32, 32, 1);
  r = ExpectEvalFails(Run(), data2, Tmp("eval2"), {masks2, std::to_string(T - 10)});
  r = Idm(AnnotateCmd(Run(), data2, Tmp("out2")));
  ExpectAnnotateFails(r, Tmp("out2"), 0, {"masks", std::to_string(T - 10)});
}

// Masks with no robot pixel in any frame are valid data (the arm can leave the view), but
// labels predicted without a visible arm are untrustworthy: annotate labels the episode, warns
// on stderr and records the warning in the shard report; eval counts its frames as heavy.
TEST_F(CliReliability, EmptyMasksForAWholeEpisode) {
  const std::string data = CopyData();
  const std::string masks = MaskFile(data, 1);
  const int64_t T = MaskFrames(masks);
  WriteMasks(masks, T, 32, 32, 0);
  CmdResult r = Idm(AnnotateCmd(Run(), data, Tmp("out")));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "3 episodes labelled")) << r.out;
  const std::string key = std::string(kTask) + "/" + Ep(1);
  EXPECT_TRUE(Contains(r.out, key)) << r.out;
  EXPECT_TRUE(Contains(r.out, "no robot pixel in any of its " + std::to_string(T) + " masks"))
      << r.out;
  const nlohmann::json j =
      nlohmann::json::parse(std::ifstream(Tmp("out") + "/annotate/shard-0000-of-0001.json"));
  ASSERT_TRUE(j.contains("warnings")) << j.dump(2);
  ASSERT_EQ(j["warnings"].size(), 1u) << j.dump(2);
  EXPECT_EQ(j["warnings"][0]["episode"], Ep(1));
  EXPECT_TRUE(Contains(j["warnings"][0]["reason"].get<std::string>(), "no robot pixel"));
  EXPECT_TRUE(fs::exists(Complete(Tmp("out"), 1)));

  // Eval: a warning, and without a stored occupancy (real data) the frames count as heavy.
  H5Map m = ReadProprioKeys(Proprio(data, 1));
  ASSERT_EQ(m.erase("idm/occupancy"), 1u);
  WriteProprioKeys(Proprio(data, 1), m);
  r = Idm(EvalCmd(Run(), data, Tmp("eval")));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(
      Contains(r.out, key + ": no robot pixel in any of its " + std::to_string(T) + " masks"))
      << r.out;
  const idm::Predictions p = idm::ReadPredictions(Tmp("eval") + "/predictions.h5");
  const int e = p.FindEpisode(kTask, Ep(1));
  ASSERT_GE(e, 0);
  const auto [begin, end] = p.EpisodeRows(e);
  ASSERT_EQ(end - begin, T);
  for (int64_t i = begin; i < end; ++i) ASSERT_EQ(p.occupancy[i], 0.0f) << i;
  const nlohmann::json metrics =
      nlohmann::json::parse(std::ifstream(Tmp("eval") + "/metrics.json"));
  EXPECT_GE(metrics["subsets"]["heavy"]["frames"].get<int64_t>(), T) << metrics.dump(2);
}

// ---------------------------------------------------------------------------------------------
// Episode index, predictions, checkpoints, configs

TEST_F(CliReliability, IndexRowNamingAMissingEpisode) {
  const std::string data = CopyData();
  const std::string csv = data + "/episodes.csv";
  std::string text = ReadAll(csv);
  ASSERT_FALSE(text.empty());
  // A row in the file's own format naming an episode that has no files.
  std::string row = text.substr(text.find('\n') + 1);
  row = row.substr(0, row.find('\n'));
  const size_t at = row.find(Ep(0));
  ASSERT_NE(at, std::string::npos) << row;
  row.replace(at, Ep(0).size(), "999999");
  if (text.back() != '\n') text += '\n';
  const std::string line = std::to_string(std::count(text.begin(), text.end(), '\n') + 1);
  WriteAll(csv, text + row + "\n");
  for (const std::string& cmd :
       {"dataset check " + data, "dataset info " + data, EvalCmd(Run(), data, Tmp("eval")),
        AnnotateCmd(Run(), data, Tmp("out")),
        "train --data " + data + " --preset tiny --out " + Tmp("run") +
            " --steps 1 --batch-size 1 --split '' --threads 1 --device cpu"}) {
    const CmdResult r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, csv + ": line " + line + " episode_id: expected an episode"))
        << cmd << "\n"
        << r.out;
    EXPECT_TRUE(Contains(r.out, "'999999'")) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "not found")) << cmd << "\n" << r.out;
  }
  ExpectNothingComplete(Tmp("eval"), {"metrics.json", "predictions.h5"});
  ExpectNothingComplete(Tmp("out"), {"proprio_stats.h5", "idm_predictions.h5"});
  ExpectNothingComplete(Tmp("run"), {"checkpoint.json", "weights.pt", "log.jsonl"});
}

TEST_F(CliReliability, PredictionsOfAnotherDataset) {
  // Another dataset: two tasks, so its episode 100001 is synth_001/100001, which ours lacks.
  const std::string other = Tmp("other");
  CmdResult r = Idm("synth --out " + other + " --episodes 2 --tasks 2 --size 32x32 --seed 9");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Idm(EvalCmd(Run(), other, Tmp("other_eval")));
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string pred = Tmp("other_eval") + "/predictions.h5";
  // Refused at the first episode that does not fit: one ours lacks, or one longer in it.
  const auto refused = [&](const std::string& out) {
    return Contains(out, "error: " + pred + ": ") && Contains(out, Data()) &&
           (Contains(out, "episodes: expected episodes of the dataset " + Data()) ||
            Contains(out, "frames/frame: expected frames < "));
  };
  for (const std::string& cmd :
       {"smooth --pred " + pred + " --data " + Data() + " --out " + Tmp("smooth"),
        "orient --pred " + pred + " --data " + Data() + " --out " + Tmp("orient"),
        "geomerr --pred " + pred + " --data " + Data() + " --out " + Tmp("geomerr"),
        "render --pred " + pred + " --data " + Data() + " --episode " + Ep(0) + " --out " +
            Tmp("render")}) {
    r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(refused(r.out)) << cmd << "\n" << r.out;
  }
  for (const char* d : {"smooth", "orient", "geomerr", "render"}) {
    EXPECT_TRUE(FilesUnder(Tmp(d)).empty()) << d;
  }
  // The report over an eval folder of the other dataset.
  r = Idm("report --eval " + Tmp("other_eval") + " --data " + Data() + " --out " + Tmp("report"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(refused(r.out)) << r.out;
  ExpectNothingComplete(Tmp("report"), {"index.html", "cases.html"});
}

TEST_F(CliReliability, CheckpointOfAnotherFormatVersion) {
  const std::string run = CopyRun();
  const nlohmann::json pointer = nlohmann::json::parse(std::ifstream(run + "/checkpoint.json"));
  const std::string state = run + "/" + pointer["dir"].get<std::string>() + "/state.json";
  nlohmann::json j = nlohmann::json::parse(std::ifstream(state));
  j["version"] = 99;
  WriteAll(state, j.dump(2));
  CmdResult r = Idm(EvalCmd(run, Data(), Tmp("eval")));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, state + ": version: expected an idm-checkpoint of format version 1"))
      << r.out;
  EXPECT_TRUE(Contains(r.out, "version 99")) << r.out;
  ExpectNothingComplete(Tmp("eval"), {"metrics.json", "predictions.h5"});
  r = Idm(AnnotateCmd(run, Data(), Tmp("out")));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, state)) << r.out;
  ExpectNothingComplete(Tmp("out"), {"proprio_stats.h5", "idm_predictions.h5"});
}

TEST_F(CliReliability, CheckpointOfAnotherModel) {
  // The weights of the tiny StableIDM under the config of another model.
  const std::string run = CopyRun();
  CmdResult r =
      Idm("train --data " + Data() + " --model resnet --preset tiny --out " + Tmp("resnet") +
          " --steps 1 --batch-size 1 --split '' --threads 1 --workers 1 --device cpu");
  ASSERT_EQ(r.code, 0) << r.out;
  fs::copy_file(Tmp("resnet") + "/model.json", run + "/model.json",
                fs::copy_options::overwrite_existing);
  // The checkpoint records the config its weights were trained with (state.json "model"): the
  // first field that differs is named.
  r = ExpectEvalFails(run, Data(), Tmp("eval"),
                      {"model.json: /model", "trained as (\"stableidm\")", "resnet"});
  // The same model with other layer sizes: the field and both values.
  const std::string run2 = CopyRun("run2");
  nlohmann::json m = nlohmann::json::parse(std::ifstream(run2 + "/model.json"));
  const int hidden = m["head_hidden"].get<int>();
  m["head_hidden"] = 24;
  WriteAll(run2 + "/model.json", m.dump(2));
  r = ExpectEvalFails(run2, Data(), Tmp("eval2"),
                      {"model.json: /head_hidden", "(" + std::to_string(hidden) + ")", "24"});
  // An edit the weight shapes survive (issue 18: image size, window) is refused as well.
  for (const std::string& field : {"image_width", "window"}) {
    const std::string run3 = CopyRun("run3_" + field);
    nlohmann::json c = nlohmann::json::parse(std::ifstream(run3 + "/model.json"));
    c[field] = c[field].get<int>() * 2;
    WriteAll(run3 + "/model.json", c.dump(2));
    ExpectEvalFails(run3, Data(), Tmp("eval3_" + field), {"model.json: /" + field, "trained with"});
  }
  // A checkpoint written before configs were recorded still loads.
  const std::string run4 = CopyRun("run4");
  const nlohmann::json pointer = nlohmann::json::parse(std::ifstream(run4 + "/checkpoint.json"));
  const std::string state_path = run4 + "/" + pointer["dir"].get<std::string>() + "/state.json";
  nlohmann::json state = nlohmann::json::parse(std::ifstream(state_path));
  ASSERT_TRUE(state.contains("model")) << state.dump();
  state.erase("model");
  WriteAll(state_path, state.dump(2));
  r = Idm(EvalCmd(run4, Data(), Tmp("eval4")));
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(CliReliability, TrainConfigsWithUnknownOrMistypedFields) {
  const std::string base = "train --data " + Data() + " --out " + Tmp("run") +
                           " --steps 1 --batch-size 1 --split '' --threads 1 --device cpu";
  struct Case {
    std::string file, text, flag;
    std::vector<std::string> want;
  };
  const std::vector<Case> cases = {
      {"o1.json", R"({"stpes": 3})", "--preset tiny --options", {"stpes"}},
      {"o2.json", R"({"steps": "three"})", "--preset tiny --options", {"steps", "an integer"}},
      {"o3.json", R"({"lr": [0.1]})", "--preset tiny --options", {"lr"}},
      {"o4.json", R"({"steps": 3,)", "--preset tiny --options", {"line"}},  // not JSON
      {"m1.json", R"({"model": "stableidm", "preset": "tiny", "windw": 4})", "--model", {"windw"}},
      {"m2.json",
       R"({"model": "stableidm", "preset": "tiny", "window": "four"})",
       "--model",
       {"window", "an integer"}},
  };
  for (const Case& c : cases) {
    const std::string file = Tmp(c.file);
    WriteAll(file, c.text);
    const CmdResult r = Idm(base + " " + c.flag + " " + file);
    EXPECT_EQ(r.code, 1) << c.text << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, file)) << c.text << "\n" << r.out;
    for (const auto& w : c.want) EXPECT_TRUE(Contains(r.out, w)) << c.text << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "expected ")) << c.text << "\n" << r.out;
    ExpectNothingComplete(Tmp("run"), {"checkpoint.json", "weights.pt", "log.jsonl"});
  }
}

// ---------------------------------------------------------------------------------------------
// Paths from data

/// Nothing was written next to `base` (the hostile targets are "<base>/../escaped*").
void ExpectNoEscape(const std::string& base) {
  for (const auto& e : fs::directory_iterator(fs::path(base).parent_path())) {
    EXPECT_FALSE(Contains(e.path().filename().string(), "escaped")) << e.path();
  }
}

TEST_F(CliReliability, EpisodeIdsInTheIndexCannotEscape) {
  for (const std::string& hostile :
       {std::string("../escaped"), Tmp("escaped_abs"), std::string("a/../../escaped")}) {
    const std::string data = CopyData();
    const std::string csv = data + "/episodes.csv";
    std::string text = ReadAll(csv);
    const size_t at = text.find(Ep(0));
    ASSERT_NE(at, std::string::npos);
    text.replace(at, Ep(0).size(), hostile);
    WriteAll(csv, text);
    for (const std::string& cmd :
         {"dataset check " + data, EvalCmd(Run(), data, Tmp("eval")),
          AnnotateCmd(Run(), data, Tmp("out")),
          "train --data " + data + " --preset tiny --out " + Tmp("run") +
              " --steps 1 --batch-size 1 --split '' --threads 1 --device cpu",
          "report --eval " + Root() + "/eval --data " + data + " --out " + Tmp("report")}) {
      const CmdResult r = Idm(cmd);
      EXPECT_EQ(r.code, 1) << hostile << ": " << cmd << "\n" << r.out;
      EXPECT_TRUE(Contains(r.out, csv)) << cmd << "\n" << r.out;
      EXPECT_TRUE(Contains(r.out, "episode_id")) << cmd << "\n" << r.out;
    }
    ExpectNoEscape(Tmp("out"));
    ExpectNothingComplete(Tmp("out"), {"proprio_stats.h5"});
    ExpectNothingComplete(Tmp("eval"), {"metrics.json", "predictions.h5"});
    fs::remove_all(Tmp("out"));
    fs::remove_all(Tmp("eval"));
  }
  EXPECT_FALSE(fs::exists(Tmp("escaped_abs")));
}

TEST_F(CliReliability, EpisodeIdsInATaskJsonCannotEscape) {
  const std::string data = CopyData();
  std::string info;
  for (const auto& e : fs::directory_iterator(data + "/task_info")) info = e.path().string();
  ASSERT_FALSE(info.empty());
  nlohmann::json j = nlohmann::json::parse(std::ifstream(info));
  ASSERT_TRUE(j.is_array() && !j.empty());
  j.push_back({{"episode_id", "../../escaped"}});
  WriteAll(info, j.dump(2));
  for (const std::string& cmd : {"dataset check " + data, EvalCmd(Run(), data, Tmp("eval")),
                                 AnnotateCmd(Run(), data, Tmp("out"))}) {
    const CmdResult r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, info)) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "episode_id")) << cmd << "\n" << r.out;
  }
  ExpectNoEscape(Tmp("out"));
}

TEST_F(CliReliability, EpisodeIdsInPredictionsCannotEscape) {
  idm::Predictions p = idm::ReadPredictions(Pred());
  ASSERT_GT(p.NumEpisodes(), 0);
  p.episode_id[0] = "../../escaped";
  // An eval folder (predictions.h5 + metrics.json) whose predictions name a hostile episode.
  const std::string eval = Tmp("hostile_eval");
  const std::string pred = eval + "/predictions.h5";
  fs::create_directories(eval);
  idm::WritePredictions(pred, p);
  // The metrics of an older eval (no predictions_file record), so the readers get as far as the
  // episode ids instead of refusing the pair (AnEvalsTwoFilesCommitTogether covers that).
  nlohmann::json metrics = nlohmann::json::parse(std::ifstream(Root() + "/eval/metrics.json"));
  metrics.erase("predictions_file");
  WriteAll(eval + "/metrics.json", metrics.dump(2));
  const std::string want = pred + ": episodes/id[0]: expected a path that stays inside";
  for (const std::string& cmd :
       {"smooth --pred " + pred + " --out " + Tmp("smooth") + " --fs 15",
        "smooth --pred " + pred + " --data " + Data() + " --out " + Tmp("smooth"),
        "orient --pred " + pred + " --data " + Data() + " --out " + Tmp("orient"),
        "geomerr --pred " + pred + " --data " + Data() + " --out " + Tmp("geomerr"),
        "render --pred " + pred + " --data " + Data() + " --episode " + Ep(0) + " --out " +
            Tmp("render"),
        "figures --eval " + eval + " --data " + Data() + " --out " + Tmp("figures"),
        "report --eval " + eval + " --data " + Data() + " --out " + Tmp("report")}) {
    const CmdResult r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, want)) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "'../../escaped'")) << cmd << "\n" << r.out;
  }
  // An episode flag naming a path is refused too.
  const CmdResult r = Idm("render --pred " + Pred() + " --data " + Data() +
                          " --episode ../../escaped --out " + Tmp("render"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "../../escaped")) << r.out;
  ExpectNoEscape(Tmp("render"));
  for (const char* d : {"smooth", "orient", "geomerr", "render", "figures", "report"}) {
    EXPECT_TRUE(FilesUnder(Tmp(d)).empty()) << d;
  }
}

TEST_F(CliReliability, CheckpointPointerCannotEscape) {
  const std::string run = CopyRun();
  WriteAll(run + "/checkpoint.json", R"({"step": 2, "dir": "../../etc"})");
  CmdResult r = Idm(EvalCmd(run, Data(), Tmp("eval")));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, run + "/checkpoint.json")) << r.out;
  EXPECT_TRUE(Contains(r.out, "../../etc")) << r.out;
  WriteAll(run + "/checkpoint.json", R"({"step": 2, "dir": "/etc"})");
  r = Idm(EvalCmd(run, Data(), Tmp("eval")));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "/etc")) << r.out;
  r = Idm("train --data " + Data() + " --preset tiny --out " + run +
          " --steps 2 --batch-size 2 --checkpoint-every 2 --split '' --threads 1 --workers 1 "
          "--device cpu --resume");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, run + "/checkpoint.json")) << r.out;
}

TEST_F(CliReliability, ReportFigurePathsCannotEscape) {
  const std::string figs = Tmp("figs");
  WriteAll(Tmp("secret.png"), "not for the report");
  for (const std::string& hostile : {std::string("../secret.png"), Tmp("secret.png")}) {
    WriteAll(figs + "/index.json",
             nlohmann::json({{"figures", {{{"title", "x"}, {"png", hostile}}}}}).dump());
    const CmdResult r = Idm("report --eval " + Root() + "/eval --data " + Data() + " --figures " +
                            figs + " --out " + Tmp("report"));
    EXPECT_EQ(r.code, 1) << hostile << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, figs + "/index.json")) << r.out;
    ExpectNothingComplete(Tmp("report"), {"index.html", "secret.png"});
  }
}

// ---------------------------------------------------------------------------------------------
// Soak: annotate over many episodes, some bad

TEST(CliSoak, AnnotateFinishesTheGoodEpisodesAndListsTheBadOnes) {
  TempDir dir("cli_soak");
  const std::string d = dir.path(), data = d + "/data", run = d + "/run";
  constexpr int kEpisodes = 36;
  CmdResult r = Idm("synth --out " + data + " --episodes " + std::to_string(kEpisodes) +
                    " --tasks 1 --size 32x32 --seed 11 --corrupt-fraction 0");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Idm("train --data " + data + " --preset tiny --out " + run +
          " --steps 2 --batch-size 2 --checkpoint-every 2 --split '' --threads 1 --workers 1 "
          "--device cpu");
  ASSERT_EQ(r.code, 0) << r.out;

  // The bad ones, each with a part of the reason annotate must give.
  std::map<int, std::string> bad;
  auto truncate_video = [&](int i) {
    fs::resize_file(Video(data, i), fs::file_size(Video(data, i)) / 3);
    bad[i] = Video(data, i);
  };
  auto garbage_video = [&](int i) {
    WriteAll(Video(data, i), std::string(2000, '\x01'));
    bad[i] = "a readable video";
  };
  auto missing_video = [&](int i) {
    fs::remove(Video(data, i));
    bad[i] = Video(data, i);
  };
  auto missing_key = [&](int i) {
    H5Map m = ReadProprioKeys(Proprio(data, i));
    m.erase("state/effector/position");
    WriteProprioKeys(Proprio(data, i), m);
    bad[i] = "state/effector/position";
  };
  auto wrong_shape = [&](int i) {
    H5Map m = ReadProprioKeys(Proprio(data, i));
    H5Data& j = m.at("state/joint/position");
    j.shape = {static_cast<int64_t>(j.values.size() / 7), 7};
    WriteProprioKeys(Proprio(data, i), m);
    bad[i] = "state/joint/position: expected shape";
  };
  auto nan_state = [&](int i) {
    H5Map m = ReadProprioKeys(Proprio(data, i));
    m.at("state/joint/position").values[20] = std::nan("");
    WriteProprioKeys(Proprio(data, i), m);
    bad[i] = "found NaN";
  };
  auto garbage_proprio = [&](int i) {
    WriteAll(Proprio(data, i), "not hdf5");
    bad[i] = Proprio(data, i);
  };
  auto mask_size = [&](int i) {
    WriteMasks(MaskFile(data, i), MaskFrames(MaskFile(data, i)), 16, 16, 1);
    bad[i] = "mask size";
  };
  auto no_masks = [&](int i) {
    fs::remove_all(fs::path(MaskFile(data, i)).parent_path());
    bad[i] = "masks";
  };
  auto incomplete = [&](int i) {
    fs::remove(Complete(data, i));
    bad[i] = "COMPLETE";
  };
  truncate_video(3);
  garbage_video(7);
  missing_video(30);
  missing_key(10);
  wrong_shape(14);
  nan_state(18);
  garbage_proprio(22);
  mask_size(25);
  no_masks(28);
  incomplete(33);
  // A missing proprio is allowed (annotation of raw videos): the episode is labelled.
  fs::remove(Proprio(data, 5));

  const std::string annotate =
      "annotate --run " + run + " --input " + data + " --threads 1 --device cpu --batch 64 --out ";
  r = Idm(annotate + d + "/all");
  EXPECT_EQ(r.code, 1) << r.out;
  const int good = kEpisodes - static_cast<int>(bad.size());
  EXPECT_TRUE(Contains(r.out, std::to_string(good) + " episodes labelled")) << r.out;
  EXPECT_TRUE(Contains(r.out, std::to_string(bad.size()) + " failed")) << r.out;
  const nlohmann::json rep =
      nlohmann::json::parse(std::ifstream(d + "/all/annotate/shard-0000-of-0001.json"));
  std::map<std::string, std::string> failed;
  for (const auto& f : rep["failed"]) failed[f["episode"]] = f["reason"];
  ASSERT_EQ(failed.size(), bad.size()) << rep.dump(2);
  for (const auto& [i, why] : bad) {
    ASSERT_TRUE(failed.count(Ep(i))) << i << "\n" << rep.dump(2);
    EXPECT_TRUE(Contains(failed[Ep(i)], why)) << i << ": " << failed[Ep(i)];
    EXPECT_TRUE(Contains(r.out, "failed: " + std::string(kTask) + "/" + Ep(i) + ": ")) << r.out;
    EXPECT_FALSE(fs::exists(Complete(d + "/all", i))) << i;
  }
  for (int i = 0; i < kEpisodes; ++i) {
    if (bad.count(i)) continue;
    EXPECT_TRUE(fs::exists(Complete(d + "/all", i))) << i;
    EXPECT_TRUE(fs::exists(Proprio(d + "/all", i))) << i;
    EXPECT_TRUE(fs::exists(Video(d + "/all", i))) << i;
  }
  EXPECT_EQ(rep["written"].size(), static_cast<size_t>(good));
  // The dataset written is valid: only complete episodes count, and they all check out.
  r = Idm("dataset check " + d + "/all");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, std::to_string(good) + " episodes checked, 0 with problems"))
      << r.out;

  // Three shards into one folder: the union equals the unsharded run, file by file.
  std::set<std::string> written, failed_sharded;
  for (int s = 0; s < 3; ++s) {
    r = Idm(annotate + d + "/sharded --shard " + std::to_string(s) + "/3");
    const nlohmann::json j = nlohmann::json::parse(
        std::ifstream(d + "/sharded/annotate/shard-000" + std::to_string(s) + "-of-0003.json"));
    EXPECT_EQ(r.code, j["failed"].empty() ? 0 : 1) << r.out;
    for (const auto& w : j["written"]) EXPECT_TRUE(written.insert(w.get<std::string>()).second);
    for (const auto& f : j["failed"]) failed_sharded.insert(f["episode"].get<std::string>());
  }
  std::set<std::string> written_all;
  for (const auto& w : rep["written"]) written_all.insert(w.get<std::string>());
  EXPECT_EQ(written, written_all);
  std::set<std::string> failed_all;
  for (const auto& [id, why] : failed) failed_all.insert(id);
  EXPECT_EQ(failed_sharded, failed_all);
  std::set<std::string> files_all, files_sharded;
  for (const auto& f : FilesUnder(d + "/all")) {
    if (!Contains(f, "annotate/")) files_all.insert(f);
  }
  for (const auto& f : FilesUnder(d + "/sharded")) {
    if (!Contains(f, "annotate/")) files_sharded.insert(f);
  }
  EXPECT_EQ(files_all, files_sharded);
  for (const auto& f : files_all) {
    EXPECT_EQ(ReadAll(d + "/all/" + f), ReadAll(d + "/sharded/" + f)) << f;
  }
}

// ---------------------------------------------------------------------------------------------
// One job per output folder (issue 18, item 1): a folder another job is writing is refused at
// once with the holder named, and nothing in it changes.

TEST_F(CliReliability, ASecondJobIntoABusyOutputFolderIsRefused) {
  auto expect_refused = [&](const std::string& cmd, const std::string& out) {
    const std::map<std::string, std::string> before = SnapshotTree(out);
    const CmdResult r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "in use by the test's job (pid")) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, out)) << r.out;
    EXPECT_EQ(SnapshotTree(out), before) << cmd;
  };
  const std::string run = Tmp("busy_run");
  {
    idm::OutputLock held(run, "the test's job");
    expect_refused("train --data " + Data() +
                       " --preset tiny --steps 2 --batch-size 2 --split '' --threads 1 "
                       "--workers 1 --device cpu --out " +
                       run,
                   run);
  }
  // Released: the same command runs.
  const CmdResult ok = Idm("train --data " + Data() +
                           " --preset tiny --steps 2 --batch-size 2 --split '' --threads 1 "
                           "--workers 1 --device cpu --out " +
                           run);
  EXPECT_EQ(ok.code, 0) << ok.out;
  EXPECT_FALSE(fs::exists(run + "/" + idm::OutputLock::kFileName));
  {
    const std::string out = Tmp("busy_synth");
    idm::OutputLock held(out, "the test's job");
    expect_refused("synth --out " + out + " --episodes 1 --size 32x32", out);
  }
  {
    const std::string out = Tmp("busy_eval");
    idm::OutputLock held(out, "the test's job");
    expect_refused(EvalCmd(Run(), Data(), out), out);
    expect_refused("eval --reference constant --data " + Data() + " --split '' --out " + out, out);
  }
  {
    const std::string enc = Tmp("busy_enc/encoder.pt");
    idm::OutputLock held(enc + ".work", "the test's job");
    expect_refused("pretrain --data " + Data() + " --out " + enc +
                       " --size 32x32 --epochs 1 --channels 8 --threads 1 --workers 1",
                   enc + ".work");
    EXPECT_FALSE(fs::exists(enc));
  }
  {
    // Shards of one corpus share the folder: only the same shard is refused.
    const std::string out = Tmp("busy_annotate");
    idm::OutputLock held(out, "the test's job", ".idm.lock.shard-0000-of-0002");
    expect_refused(AnnotateCmd(Run(), Data(), out) + " --shard 0/2", out);
    const CmdResult other = Idm(AnnotateCmd(Run(), Data(), out) + " --shard 1/2");
    EXPECT_EQ(other.code, 0) << other.out;
  }
}

TEST_F(CliReliability, ShardsAreParsedStrictly) {
  for (const std::string& bad :
       {"0/4294967297", "4294967297/2", "-1/2", "1/2x", "1/0", "2/2", "+1/2", "1//2", "1", "a/b"}) {
    const std::string out = Tmp("shard_" + std::to_string(std::hash<std::string>()(bad)));
    const CmdResult r = Idm(AnnotateCmd(Run(), Data(), out) + " --shard '" + bad + "'");
    EXPECT_EQ(r.code, 2) << bad << "\n" << r.out;  // a usage error
    EXPECT_TRUE(Contains(r.out, "--shard")) << r.out;
    EXPECT_TRUE(Contains(r.out, "i/N")) << r.out;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
}

TEST_F(CliReliability, WarningsGoToStderrNotStdout) {
  // An incomplete run evaluates with a warning: on stderr, so stdout holds only the results.
  const std::string run = CopyRun();
  fs::remove(run + "/COMPLETE");
  const std::string out = Tmp("eval"), stdout_file = Tmp("stdout.txt"),
                    stderr_file = Tmp("stderr.txt");
  const std::string cmd = std::string(IDM_EXE) + " " + EvalCmd(run, Data(), out) + " > " +
                          stdout_file + " 2> " + stderr_file;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadAll(stderr_file);
  EXPECT_TRUE(Contains(ReadAll(stderr_file), "is not complete")) << ReadAll(stderr_file);
  EXPECT_FALSE(Contains(ReadAll(stdout_file), "is not complete")) << ReadAll(stdout_file);
  EXPECT_TRUE(Contains(ReadAll(stdout_file), "metrics.json")) << ReadAll(stdout_file);
}

TEST_F(CliReliability, OutputsInsideAnInputDatasetAreRefused) {
  // Issue 18, item 7: outputs inside the input (or holding it), through ".." and symlinks too;
  // nothing in the dataset changes.
  const std::string data = CopyData();
  fs::create_directory_symlink(data, Tmp("data_link"));
  const std::map<std::string, std::string> before = SnapshotTree(data);
  const std::string train =
      " --preset tiny --steps 1 --batch-size 1 --split '' --threads 1 "
      "--workers 1 --device cpu";
  const std::vector<std::string> cmds = {
      AnnotateCmd(Run(), data, data + "/observations"),
      AnnotateCmd(Run(), data, Tmp("data_link") + "/labelled"),
      "train --data " + data + " --out " + data + train,
      "train --data " + data + " --out " + data + "/../data/run" + train,
      "train --data " + data + " --out " + Tmp("") + train,  // holds the dataset
      EvalCmd(Run(), data, data + "/eval"),
      "eval --reference constant --data " + data + " --split '' --out " + data + "/ref",
      "pretrain --data " + data + " --out " + data + "/enc.pt --size 32x32 --epochs 1",
  };
  for (const std::string& cmd : cmds) {
    const CmdResult r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "an output folder outside the input")) << cmd << "\n" << r.out;
    // The message names the input it would have written into (as resolved: the real path).
    EXPECT_TRUE(Contains(r.out, fs::weakly_canonical(data).filename().string())) << cmd << "\n"
                                                                                 << r.out;
  }
  EXPECT_EQ(SnapshotTree(data), before);
}

TEST_F(CliReliability, AnEvalsTwoFilesCommitTogether) {
  // Issue 18, item 5: a kill between the two renames of idm eval leaves the new predictions
  // beside the old metrics; the readers refuse that pair, and the next eval into the folder
  // removes the temporaries a killed one left.
  const std::string a = Tmp("eval_a"), b = Tmp("eval_b");
  ASSERT_EQ(Idm(EvalCmd(Run(), Data(), a)).code, 0);
  ASSERT_EQ(Idm("eval --reference constant --data " + Data() + " --split '' --out " + b).code, 0);
  const nlohmann::json m = nlohmann::json::parse(std::ifstream(a + "/metrics.json"));
  ASSERT_TRUE(m.contains("predictions_file")) << m.dump();
  fs::copy_file(b + "/predictions.h5", a + "/predictions.h5", fs::copy_options::overwrite_existing);
  for (const std::string& cmd :
       {"figures --eval " + a + " --data " + Data() + " --out " + Tmp("figures") +
            " --formats png --gallery 0",
        "report --eval " + a + " --data " + Data() + " --out " + Tmp("report")}) {
    const CmdResult r = Idm(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, "metrics.json: predictions_file.hash")) << r.out;
    EXPECT_TRUE(Contains(r.out, "rerun idm eval")) << r.out;
  }
  // A rerun of the eval into the folder makes a matching pair and removes stale temporaries.
  std::ofstream(a + "/.predictions.h5.tmp.99999.0") << "half";
  std::ofstream(a + "/.metrics.json.tmp.99999.1") << "half";
  fs::remove(a + "/metrics.json");
  ASSERT_EQ(Idm(EvalCmd(Run(), Data(), a)).code, 0);
  for (const std::string& rel : FilesUnder(a)) EXPECT_FALSE(IsTempName(rel)) << rel;
  const CmdResult r = Idm("report --eval " + a + " --data " + Data() + " --out " + Tmp("report2"));
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(CliReliability, ResumeNamesTheFieldAndTheFileThatDiffer) {
  // --resume with another option names that option and both values (it used to print the whole
  // options JSON); a deleted rng.pt is named as rng.pt (it used to be reported as optimizer.pt).
  const std::string run = Tmp("run");
  const std::string train = "train --data " + Data() +
                            " --preset tiny --steps 4 --checkpoint-every 2 --batch-size 2 "
                            "--split '' --threads 1 --workers 1 --device cpu --out " +
                            run;
  ASSERT_EQ(Idm(train).code, 0);
  const auto run_before = SnapshotTree(run);
  CmdResult r = Idm(train + " --resume --lr 0.5");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(SnapshotTree(run), run_before);  // refused before it wrote anything
  EXPECT_TRUE(Contains(r.out, "train.json: /lr")) << r.out;
  EXPECT_TRUE(Contains(r.out, "(0.001)")) << r.out;
  EXPECT_TRUE(Contains(r.out, "found 0.5")) << r.out;
  EXPECT_FALSE(Contains(r.out, "weight_decay")) << r.out;  // not the whole options
  // Back to the checkpoint of step 2, without its RNG state.
  fs::remove(run + "/COMPLETE");
  WriteAll(run + "/checkpoint.json", R"({"step": 2, "dir": "checkpoints/step-00000002"})");
  ASSERT_TRUE(fs::exists(run + "/checkpoints/step-00000002/rng.pt"));
  fs::remove(run + "/checkpoints/step-00000002/rng.pt");
  const auto rng_before = SnapshotTree(run);
  r = Idm(train + " --resume");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(SnapshotTree(run), rng_before);
  EXPECT_TRUE(Contains(r.out, "step-00000002/rng.pt")) << r.out;
  EXPECT_TRUE(Contains(r.out, "missing")) << r.out;
  EXPECT_FALSE(Contains(r.out, "optimizer.pt")) << r.out;
}

TEST_F(CliReliability, ImplausibleFrameRatesAreNamedWithTheirValue) {
  // NaN used to be reported as "found 1 values"; 1e-300 passed the check and failed later
  // without a file name.
  for (const double fps : {std::numeric_limits<double>::quiet_NaN(), 1e-300, 1e6}) {
    const std::string data =
        CopyData("fps_" + std::to_string(std::fpclassify(fps)) + (fps > 1 ? "_big" : ""));
    const std::string h5 = Proprio(data, 1);
    H5Map m = ReadProprioKeys(h5);
    m["idm/fps"] = {{1}, {fps}, false};
    WriteProprioKeys(h5, m);
    const CmdResult r = Idm("dataset check " + data);
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_TRUE(Contains(r.out, h5 + ": idm/fps")) << r.out;
    EXPECT_TRUE(Contains(r.out, "expected one frame rate in [0.01, 10000] Hz")) << r.out;
    EXPECT_FALSE(Contains(r.out, "1 values")) << r.out;
  }
}

TEST_F(CliReliability, AByteOrderMarkInTheEpisodeIndexIsAccepted) {
  // Spreadsheet exports start episodes.csv with a UTF-8 BOM; it used to give "expected an
  // 'episode_id' column, found columns 'episode_id,...'".
  const std::string data = CopyData();
  const std::string csv = data + "/episodes.csv";
  WriteAll(csv, "\xEF\xBB\xBF" + ReadAll(csv));
  const CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "3 episodes checked, 0 with problems")) << r.out;
}

TEST_F(CliReliability, MasksOfAnotherTypeAreRefused) {
  // Issue 18, item 4: a float32 mask used to become silently empty (check: 0 problems,
  // occupancy 0 everywhere); any dtype but uint8 is now a problem naming the file and dtype.
  for (const auto& [name, type] :
       std::vector<std::pair<std::string, idm::h5::Type>>{{"float32", idm::h5::Type::kFloat32},
                                                          {"float64", idm::h5::Type::kFloat64},
                                                          {"int64", idm::h5::Type::kInt64}}) {
    const std::string data = CopyData("data_" + name);
    const std::string masks = MaskFile(data, 1);
    const int64_t T = MaskFrames(masks);
    const int64_t n = T * 32 * 32;
    std::vector<double> d(static_cast<size_t>(n), 0.6);
    std::vector<float> f(d.begin(), d.end());
    std::vector<int64_t> i(static_cast<size_t>(n), 3);
    idm::h5::File h = idm::h5::File::Create(masks);
    const void* p = type == idm::h5::Type::kFloat32   ? static_cast<const void*>(f.data())
                    : type == idm::h5::Type::kFloat64 ? static_cast<const void*>(d.data())
                                                      : static_cast<const void*>(i.data());
    h.Write("mask", {T, 32, 32}, type, p);
    h.Close();
    const CmdResult r = Idm("dataset check " + data);
    EXPECT_EQ(r.code, 1) << name << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, masks + ": mask")) << r.out;
    EXPECT_TRUE(Contains(r.out, "uint8")) << r.out;
    EXPECT_TRUE(Contains(r.out, name + " [" + std::to_string(T) + ", 32, 32]")) << r.out;
    ExpectEvalFails(Run(), data, Tmp("eval_" + name), {masks, name});
  }
}

TEST_F(CliReliability, MaskLinkIdsAboveTheRobotsLinksAreFlagged) {
  // Issue 18, item 4: link ids above the robot's link count used to count as robot pixels but in
  // neither arm. dataset check lists the episode (file, frame, id, the robot's range); occupancy
  // refuses it unless told the masks are binary; a binary 0/255 mask passes both.
  const std::string data = CopyData();
  const std::string masks = MaskFile(data, 1);
  const int64_t T = MaskFrames(masks);
  std::vector<uint8_t> v(static_cast<size_t>(T) * 32 * 32, 0);
  for (size_t k = 0; k < v.size(); ++k) v[k] = k % 3 == 0 ? 200 : (k % 3 == 1 ? 5 : 0);
  idm::h5::File h = idm::h5::File::Create(masks);
  h.Write("mask", {T, 32, 32}, idm::h5::Type::kUint8, v.data());
  h.Close();
  const auto before = SnapshotTree(data);
  CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, masks + ": mask values frame 0")) << r.out;
  EXPECT_TRUE(Contains(r.out, "link id 200")) << r.out;
  EXPECT_TRUE(Contains(r.out, "1 with problems")) << r.out;
  // Without the robot check the same dataset passes (the ids are then not judged).
  EXPECT_EQ(Idm("dataset check --no-robot " + data).code, 0);
  const std::string out = Tmp("occ");
  r = Idm("occupancy --data " + data + " --out " + out + " --no-geometry");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "link id 200")) << r.out;
  EXPECT_TRUE(Contains(r.out, "--mask-kind binary")) << r.out;
  EXPECT_FALSE(fs::exists(out + "/occupancy.csv"));
  r = Idm("occupancy --data " + data + " --out " + out + " --no-geometry --mask-kind binary");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(SnapshotTree(data), before);  // the inputs were only read
  // Binary masks (robot = 255) are not link ids: both accept them.
  WriteMasks(masks, T, 32, 32, 255);
  EXPECT_EQ(Idm("dataset check " + data).code, 0);
  EXPECT_EQ(Idm("occupancy --data " + data + " --out " + Tmp("occ2") + " --no-geometry").code, 0);
  // A robot that cannot load is named.
  r = Idm("dataset check --robot " + Tmp("none.urdf") + " " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "none.urdf")) << r.out;
}

TEST_F(CliReliability, DeclaredSizesAreBoundedByWhatTheFileHolds) {
  // Issue 18, item 2: a small proprio_stats.h5 whose joint dataset declares 10^7 rows (chunked,
  // nothing written) made `dataset check` allocate 2.4 GB and die with a bare bad_alloc; now it
  // is a problem of that episode, naming the file, the key and both sizes, and the check goes on.
  const std::string data = CopyData();
  const std::string h5 = Proprio(data, 1);
  {
    // Every dataset declares 10^7 rows (chunked, no chunk written), as in the report.
    idm::h5::File f = idm::h5::File::Create(h5);
    idm::h5::File::WriteOptions rows, joints, grippers;
    rows.chunk = {4096};
    joints.chunk = {1024, 14};
    grippers.chunk = {1024, 2};
    const int64_t T = 10000000;
    f.Write("timestamp", {T}, idm::h5::Type::kInt64, nullptr, rows);
    f.Write("state/joint/position", {T, 14}, idm::h5::Type::kFloat64, nullptr, joints);
    f.Write("action/joint/position", {T, 14}, idm::h5::Type::kFloat64, nullptr, joints);
    f.Write("state/effector/position", {T, 2}, idm::h5::Type::kFloat64, nullptr, grippers);
    f.Write("action/effector/position", {T, 2}, idm::h5::Type::kFloat64, nullptr, grippers);
    f.Close();
  }
  ASSERT_LT(fs::file_size(h5), 200000u);
  const CmdResult r = Idm("dataset check " + data);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, h5 + ": timestamp")) << r.out;
  EXPECT_TRUE(Contains(r.out, "declared [10000000]")) << r.out;
  EXPECT_TRUE(Contains(r.out, "bytes stored")) << r.out;
  EXPECT_TRUE(Contains(r.out, "3 episodes checked, 1 with problems")) << r.out;
  EXPECT_FALSE(Contains(r.out, "bad_alloc")) << r.out;
  // The same bound for a mask stack.
  const std::string data2 = CopyData("data2");
  {
    idm::h5::File f = idm::h5::File::Create(MaskFile(data2, 2));
    idm::h5::File::WriteOptions chunked;
    chunked.chunk = {1, 32, 32};
    f.Write("mask", {100000000, 32, 32}, idm::h5::Type::kUint8, nullptr, chunked);
    f.Close();
  }
  const CmdResult r2 = Idm("dataset check " + data2);
  EXPECT_EQ(r2.code, 1) << r2.out;
  EXPECT_TRUE(Contains(r2.out, MaskFile(data2, 2) + ": mask")) << r2.out;
  EXPECT_TRUE(Contains(r2.out, "declared [100000000, 32, 32]")) << r2.out;
}

TEST_F(CliReliability, ImplausibleModelSizesAreRefusedByField) {
  // A model.json asking for a 100000 x 100000 image (or a 10^9-wide layer) ended in a bare
  // std::bad_alloc naming no file.
  for (const auto& [field, value] : std::vector<std::pair<std::string, int>>{
           {"image_width", 100000}, {"head_hidden", 1000000000}}) {
    const std::string run = CopyRun("run_" + field);
    nlohmann::json c = nlohmann::json::parse(std::ifstream(run + "/model.json"));
    c[field] = value;
    WriteAll(run + "/model.json", c.dump(2));
    const CmdResult r = Idm(EvalCmd(run, Data(), Tmp("eval_" + field)));
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_TRUE(Contains(r.out, run + "/model.json: " + field)) << r.out;
    EXPECT_FALSE(Contains(r.out, "bad_alloc")) << r.out;
  }
}

}  // namespace
