// `oltsm`: the OLTSM command-line tool (issue 10). Talks to a server over
// HTTP/WebSocket (clients/client), runs the in-process evaluation
// (clients/eval) and the dataset tools (clients/dataset).
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <cstring>
#include <iostream>

#include "clients/dataset/dataset_cli.h"
#include "clients/oltsm/commands.h"
#include "clients/oltsm/perceive.h"

namespace {

std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace oltsm::tool;
  // `dataset ...` has its own parser (clients/dataset/dataset_cli.h).
  if (argc >= 2 && std::strcmp(argv[1], "dataset") == 0) return oltsm::dataset::RunDatasetCommand(argc - 1, argv + 1);
  // `perceive ...` too (clients/oltsm/perceive.h).
  if (argc >= 2 && std::strcmp(argv[1], "perceive") == 0) return oltsm::tool::RunPerceiveCommand(argc - 1, argv + 1);

  CLI::App app{"oltsm — object-level topological semantic maps: client, replay and evaluation"};
  app.require_subcommand(1);
  Common common;
  if (const char* t = std::getenv("OLTSM_TOKEN")) common.token = t;
  std::string format = "table";
  app.add_option("--server", common.server, "server base URL")->capture_default_str();
  app.add_option("--token", common.token, "bearer token (default: $OLTSM_TOKEN)");
  app.add_option("--format", format, "output: table or json")->check(CLI::IsMember({"table", "json"}));
  app.add_subcommand("dataset", "dataset tools: generate, import, stats, checksum (see `oltsm dataset --help`)");
  app.add_subcommand("perceive", "detector boxes + depth images to frames (see `oltsm perceive --help`)");

  ReplayArgs replay;
  std::string sessions_csv, robots_csv;
  auto* rp = app.add_subcommand("replay", "replay dataset sessions into a server as one or several robots");
  rp->add_option("--map", replay.map, "map name")->required();
  rp->add_option("--dataset", replay.dataset, "dataset folder")->required();
  rp->add_option("--sessions,--session", sessions_csv, "sessions, comma separated")->required();
  rp->add_option("--robots", robots_csv, "robot ids to split each session between (e.g. r1,r2)");
  rp->add_option("--split", replay.split, "halves | alternate")->check(CLI::IsMember({"halves", "alternate"}));
  rp->add_option("--segment", replay.segment, "frames per segment with --split alternate")->check(CLI::Range(1, 1000000));
  rp->add_option("--transport", replay.transport, "http | ws")->check(CLI::IsMember({"http", "ws"}));
  rp->add_flag("--realtime", replay.realtime, "send on the frames' schedule (default: as fast as possible)");
  rp->add_option("--batch", replay.batch, "frames per HTTP request")->check(CLI::Range(1, 64));
  rp->add_option("--limit", replay.limit, "frames per session (0 = all)")->check(CLI::NonNegativeNumber);
  rp->add_flag("--quiet", replay.quiet, "only the summary");

  LocalizeArgs loc;
  auto* lc = app.add_subcommand("localize", "localize windows of a dataset session against a map");
  lc->add_option("--map", loc.map, "map name")->required();
  lc->add_option("--dataset", loc.dataset, "dataset folder")->required();
  lc->add_option("--session", loc.session, "session")->required();
  lc->add_option("--window", loc.window, "frames per query")->check(CLI::Range(1, 64));
  lc->add_option("--at", loc.at, "frame index ending the first query");
  lc->add_option("--every", loc.every, "frames between queries")->check(CLI::NonNegativeNumber);
  lc->add_option("--count", loc.count, "number of queries")->check(CLI::Range(1, 100000));
  lc->add_flag("--heading-withheld", loc.heading_withheld, "send heading_known: false");

  std::string stats_map;
  auto* st = app.add_subcommand("stats", "a map's statistics (GET /v1/maps/{map}/stats)");
  st->add_option("map", stats_map, "map name")->required();

  std::string get_target;
  auto* gt = app.add_subcommand("get", "GET any API path, e.g. /v1/maps/demo/nodes?limit=5");
  gt->add_option("path", get_target, "path and query")->required();

  std::string create_map, classes_csv;
  bool if_absent = false;
  auto* cr = app.add_subcommand("create", "create a map (POST /v1/maps)");
  cr->add_option("map", create_map, "map name")->required();
  cr->add_option("--classes", classes_csv, "landmark classes, comma separated (default: the server's)");
  cr->add_flag("--if-absent", if_absent, "an existing map is not an error");

  std::string export_map, export_format = "json", export_out;
  auto* ex = app.add_subcommand("export", "export a map (GET /v1/maps/{map}/export)");
  ex->add_option("map", export_map, "map name")->required();
  ex->add_option("--as", export_format, "json | graphml | geojson")->check(CLI::IsMember({"json", "graphml", "geojson"}));
  ex->add_option("--out", export_out, "file (default: stdout)");

  std::string import_map, import_in;
  auto* im = app.add_subcommand("import", "import a map export (POST /v1/maps/{map}/import)");
  im->add_option("map", import_map, "map name")->required();
  im->add_option("--in", import_in, "export file")->required();

  EvalArgs ev;
  std::string queries_csv;
  auto* evc = app.add_subcommand("eval", "the evaluation of DESIGN §7 (in process, or ours through a server)");
  evc->add_option("--dataset", ev.dataset, "dataset folder")->required();
  evc->add_option("--base", ev.base, "mapping session")->required();
  evc->add_option("--queries", queries_csv, "query sessions, comma separated");
  evc->add_option("--out", ev.out, "report.json path")->capture_default_str();
  evc->add_option("--svg", ev.svg, "PR curves SVG path (default: next to --out)");
  evc->add_option("--max-queries", ev.max_queries, "windows per session (0 = all)")->check(CLI::NonNegativeNumber);
  evc->add_flag("--no-baselines", ev.no_baselines, "ours only");
  evc->add_flag("--no-loop-closure", ev.no_loop_closure,
                "map the base session without a place matcher (the server's --no-loop-closure)");
  evc->add_option("--server,--eval-server", ev.server, "ours through this running server (baselines stay in process)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitUsage;
  }
  common.format = format == "json" ? OutputFormat::kJson : OutputFormat::kTable;

  if (rp->parsed()) {
    replay.sessions = SplitComma(sessions_csv);
    replay.robots = SplitComma(robots_csv);
    return RunReplay(common, replay);
  }
  if (lc->parsed()) return RunLocalize(common, loc);
  if (st->parsed()) return RunGet(common, "/v1/maps/" + stats_map + "/stats");
  if (gt->parsed()) return RunGet(common, get_target);
  if (cr->parsed()) return RunCreateMap(common, create_map, SplitComma(classes_csv), if_absent);
  if (ex->parsed()) return RunExport(common, export_map, export_format, export_out);
  if (im->parsed()) return RunImport(common, import_map, import_in);
  if (evc->parsed()) {
    ev.queries = SplitComma(queries_csv);
    return RunEval(common, ev);
  }
  std::cerr << "the dataset subcommand is parsed first: run `oltsm dataset --help`\n";
  return kExitUsage;
}
