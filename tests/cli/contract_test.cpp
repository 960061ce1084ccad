// The `verge` binary as a user's script sees it: every subcommand has --help, --json and
// -q; a bad flag exits 2; bad input exits 1 with a message naming the file; --json prints
// one JSON document that parses; -q leaves stderr empty on success. The binary is
// $VERGE_BIN when set (CI points it at the installed copy), else the build's bin/verge.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "support/test_support.hpp"
#include "verge/common/json.hpp"

namespace verge {
namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

std::string Binary() {
  const char* env = std::getenv("VERGE_BIN");
  return env != nullptr && *env != '\0' ? env : std::string(VERGE_BINARY_DIR) + "/bin/verge";
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string ReadAll(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Runs `verge ARGS...` with stdout and stderr captured to files.
Result Verge(const std::vector<std::string>& args) {
  static int counter = 0;
  const std::string dir = test::MakeTempDir("contract");
  const std::string out = dir + "/out" + std::to_string(counter) + ".txt";
  const std::string err = dir + "/err" + std::to_string(counter++) + ".txt";
  std::string cmd = Quote(Binary());
  for (const std::string& a : args) cmd += " " + Quote(a);
  cmd += " >" + Quote(out) + " 2>" + Quote(err) + " </dev/null";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadAll(out);
  r.err = ReadAll(err);
  return r;
}

const char* const kSubcommands[] = {"inspect", "mockup",   "view",  "simulate", "junctions",
                                    "measure", "localize", "bench", "calibrate"};

std::string Data(const std::string& rel) {
  return std::string(VERGE_SOURCE_DIR) + "/datasets/" + rel;
}

TEST(CliContract, EverySubcommandHasHelpJsonAndQuiet) {
  const Result top = Verge({"--help"});
  EXPECT_EQ(top.code, 0);
  for (const char* sub : kSubcommands) {
    SCOPED_TRACE(sub);
    EXPECT_NE(top.out.find(sub), std::string::npos);
    const Result help = Verge({sub, "--help"});
    EXPECT_EQ(help.code, 0) << help.err;
    EXPECT_NE(help.out.find("--json"), std::string::npos) << help.out;
    EXPECT_NE(help.out.find("-q,--quiet"), std::string::npos) << help.out;
  }
  EXPECT_EQ(Verge({"--version"}).code, 0);
}

TEST(CliContract, ABadFlagIsExitTwo) {
  for (const char* sub : kSubcommands) {
    SCOPED_TRACE(sub);
    const Result r = Verge({sub, "--no-such-flag"});
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("Run with --help"), std::string::npos) << r.err;
    // A subcommand with a required argument reports that first; the others name the flag.
    const std::string s = sub;
    if (s == "measure" || s == "localize" || s == "bench" || s == "calibrate") {
      EXPECT_NE(r.err.find("--no-such-flag"), std::string::npos) << r.err;
    }
  }
  EXPECT_EQ(Verge({}).code, 2);  // a subcommand is required
  EXPECT_EQ(Verge({"localize", "--simulation", "imagined"}).code, 2);
  EXPECT_EQ(Verge({"bench", "--simulation", "imagined"}).code, 2);
  EXPECT_EQ(Verge({"calibrate", "--simulation", "geometric"}).code, 2);
}

TEST(CliContract, BadInputIsExitOneNamingTheFile) {
  const std::string dir = test::MakeTempDir("contract_bad");
  const std::string missing = dir + "/missing.json";
  const std::string garbage = dir + "/garbage.obj";
  std::ofstream(garbage) << "v 1 2\nf 1 2 3 4 5\nthis is not a model\n";
  const std::vector<std::vector<std::string>> runs = {
      {"inspect", garbage},
      {"view", garbage, "--camera", Data("mockup/camera_nominal.yaml"), "--pose", "0,0,1,0,0,0"},
      {"view", Data("mockup/mockup.obj"), "--camera", missing, "--pose", "0,0,1,0,0,0"},
      {"simulate", missing, "--joints", "0,0,2,2", "--out", dir + "/sim"},
      {"junctions", "--image", missing, "--model", Data("mockup/mockup.obj"), "--camera",
       Data("mockup/camera_nominal.yaml"), "--pose", "0,0,1,0,0,0"},
      {"measure", missing},
      {"localize", missing},
      {"bench", "--sequence", missing, "--out", dir + "/bench"},
      {"calibrate", missing},
  };
  for (const std::vector<std::string>& args : runs) {
    SCOPED_TRACE(args[0]);
    const Result r = Verge(args);
    EXPECT_EQ(r.code, 1) << r.err;
    const bool names =
        r.err.find(missing) != std::string::npos || r.err.find(garbage) != std::string::npos;
    EXPECT_TRUE(names) << r.err;
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
  }
}

// One JSON document on stdout, nothing on stderr with -q.
Json QuietJson(const std::vector<std::string>& args) {
  std::vector<std::string> a = args;
  a.push_back("--json");
  a.push_back("-q");
  const Result r = Verge(a);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  try {
    return Json::parse(r.out);
  } catch (const std::exception& e) {
    ADD_FAILURE() << args[0] << ": stdout is not JSON (" << e.what() << "): " << r.out;
    return Json();
  }
}

TEST(CliContract, JsonParsesAndQuietIsQuiet) {
  const std::string dir = test::MakeTempDir("contract_json");
  EXPECT_GT(QuietJson({"inspect", Data("mockup/mockup.obj")})["junctions"].size(), 10u);
  EXPECT_GT(QuietJson({"mockup", "--out", dir + "/m.obj"})["triangles"].get<int>(), 100);
  EXPECT_EQ(QuietJson({"simulate", "--joints", "0,0,2,2", "--out", dir + "/sim"})["files"].size(),
            4u);
  const Json view =
      QuietJson({"view", Data("mockup/mockup.obj"), "--camera", Data("mockup/camera_nominal.yaml"),
                 "--pose", "-0.6,-1.2,0.3,-90,0,-20"});
  EXPECT_TRUE(view.contains("junctions"));
  const Json cal = QuietJson({"calibrate", "--simulation", "synthetic", "--views", "6",
                              "--mount-views", "8", "--out", dir + "/cal"});
  EXPECT_TRUE(cal.is_object());
  const Json walk = QuietJson({"localize", "--simulation", "geometric"});
  EXPECT_EQ(walk["stops"].size(), 8u);
  const Json bench =
      QuietJson({"bench", "--trials", "1", "--stops", "2", "--methods", "verging",
                 "--head-calibration", "truth", "--no-plots", "--out", dir + "/bench"});
  EXPECT_FALSE(bench["summaries"].empty()) << bench.dump().substr(0, 400);
}

}  // namespace
}  // namespace verge
