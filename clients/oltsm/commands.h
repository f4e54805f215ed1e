#pragma once
// The `oltsm` tool's subcommands (issue 10). Each returns the process exit
// code: 0 ok, 1 the server (or the evaluation) said no, 2 usage.

#include <string>
#include <vector>

namespace oltsm::tool {

inline constexpr int kExitOk = 0;
inline constexpr int kExitRefused = 1;
inline constexpr int kExitUsage = 2;

enum class OutputFormat { kTable, kJson };

struct Common {
  std::string server = "http://127.0.0.1:8080";
  std::string token;  // --token, else $OLTSM_TOKEN
  OutputFormat format = OutputFormat::kTable;
};

struct ReplayArgs {
  std::string map;
  std::string dataset;
  std::vector<std::string> sessions;
  std::vector<std::string> robots;  // empty: each session as its own robot id
  std::string split = "halves";     // halves | alternate (segments of `segment` frames)
  int segment = 100;
  std::string transport = "http";   // http | ws
  bool realtime = false;            // else as fast as possible
  int batch = 1;                    // frames per HTTP request (≤ 64)
  int limit = 0;                    // frames per session (0 = all)
  bool quiet = false;
};

struct LocalizeArgs {
  std::string map;
  std::string dataset;
  std::string session;
  int window = 40;         // frames per query (≤ 64)
  int every = 0;           // frames between queries; 0 = one query at --at
  int at = -1;             // last frame index of the (first) query; -1 = window − 1
  int count = 1;           // queries
  bool heading_withheld = false;
};

struct EvalArgs {
  std::string dataset;
  std::string base;
  std::vector<std::string> queries;
  std::string out = "report.json";
  std::string svg;          // default: <out without .json>.pr.svg
  std::string server;       // non-empty: ours through this server (baselines in process)
  int max_queries = 0;
  bool no_baselines = false;
  bool no_loop_closure = false;
};

int RunReplay(const Common& common, const ReplayArgs& args);
int RunLocalize(const Common& common, const LocalizeArgs& args);
// GET `target` and print the answer.
int RunGet(const Common& common, const std::string& target);
// POST /v1/maps {"name": map, "landmark_classes"?}; an existing map is fine
// when `if_absent`.
int RunCreateMap(const Common& common, const std::string& map, const std::vector<std::string>& classes,
                 bool if_absent);
int RunExport(const Common& common, const std::string& map, const std::string& format, const std::string& out);
int RunImport(const Common& common, const std::string& map, const std::string& in);
int RunEval(const Common& common, const EvalArgs& args);

// Prints a JSON answer as `format` asks (table: one "key: value" per leaf,
// arrays of objects as rows).
void PrintJson(const std::string& body, OutputFormat format);

}  // namespace oltsm::tool
