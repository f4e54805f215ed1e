#include "clients/dataset/dataset_cli.h"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "clients/dataset/generator.h"
#include "clients/dataset/importers.h"
#include "clients/dataset/stats.h"

namespace oltsm::dataset {
namespace {

int Report(const core::Status& status) {
  if (status.ok()) return 0;
  std::fprintf(stderr, "error: %s\n", status.ToString().c_str());
  return 1;
}

}  // namespace

int RunDatasetCommand(int argc, char** argv) {
  CLI::App app{"OLTSM datasets: generate synthetic sessions, import real recordings (docs/DATASETS.md)"};
  app.require_subcommand(1);

  GenerateOptions gen;
  std::string covariance = "auto";
  CLI::App* gen_cmd = app.add_subcommand("generate", "generate a synthetic dataset (docs/DATASETS.md)");
  gen_cmd->add_option("--world", gen.world, "hallway | hospital | campus")
      ->required()
      ->check(CLI::IsMember({"hallway", "hospital", "campus"}));
  gen_cmd->add_option("--seed", gen.seed, "seed")->required();
  gen_cmd->add_option("--out", gen.out_dir, "output folder")->required();
  gen_cmd->add_option("--sessions", gen.sessions, "sessions of the table to write (default all)")->delimiter(',');
  gen_cmd->add_option("--covariance", covariance, "auto (off for the campus) | on | off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  gen_cmd->add_option("--max-duration", gen.max_duration_s, "stop each session after this many seconds");
  gen_cmd->add_option("--rate-hz", gen.rate_hz, "frames per second instead of the session table's (same world, same route)")
      ->check(CLI::Range(0.001, 1000.0));

  std::string stats_in;
  bool stats_markdown = false;
  CLI::App* stats_cmd = app.add_subcommand("stats", "per-session statistics of a dataset folder");
  stats_cmd->add_option("--in", stats_in, "dataset folder")->required();
  stats_cmd->add_flag("--markdown", stats_markdown, "print a Markdown table");

  std::string sum_in;
  CLI::App* sum_cmd = app.add_subcommand("checksum", "FNV-1a 64 of a dataset folder's files");
  sum_cmd->add_option("--in", sum_in, "dataset folder")->required();

  std::string import_kind, from, out;
  std::uint64_t import_seed = 1;
  CLI::App* import_cmd = app.add_subcommand("import", "convert a real recording");
  import_cmd->add_option("kind", import_kind, "tum-fr2-desk | av2 | kitti-tracking")
      ->required()
      ->check(CLI::IsMember({"tum-fr2-desk", "av2", "kitti-tracking"}));
  import_cmd->add_option("--from", from, "source folder (../shared/data/...)")->required();
  import_cmd->add_option("--out", out, "output folder")->required();
  import_cmd->add_option("--seed", import_seed, "seed of the added noise");
  bool parked_vehicles = false;
  import_cmd->add_flag("--parked-vehicles", parked_vehicles,
                       "av2: parked vehicles (centre within 0.3 m over the log) as landmarks of class vehicle");
  double kitti_threshold = 2.0;
  import_cmd->add_option("--score-threshold", kitti_threshold, "kitti-tracking: PointRCNN logit threshold");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (gen_cmd->parsed()) {
    gen.covariance = covariance == "on" ? CovarianceMode::kOn
                                        : (covariance == "off" ? CovarianceMode::kOff : CovarianceMode::kAuto);
    return Report(GenerateDataset(gen));
  }
  if (stats_cmd->parsed()) {
    core::Result<DatasetStats> stats = ComputeStats(stats_in);
    if (!stats.ok()) return Report(stats.status());
    std::fputs((stats_markdown ? StatsToMarkdown(*stats) : StatsToText(*stats)).c_str(), stdout);
    return 0;
  }
  if (sum_cmd->parsed()) {
    core::Result<std::uint64_t> sum = DatasetChecksum(sum_in);
    if (!sum.ok()) return Report(sum.status());
    fmt::print("{:016x}\n", *sum);
    return 0;
  }
  if (import_cmd->parsed()) {
    if (import_kind == "kitti-tracking") return Report(ImportKittiTracking(from, out, kitti_threshold));
    if (import_kind == "tum-fr2-desk") return Report(ImportTumFr2Desk(from, out, import_seed));
    return Report(ImportAv2(from, out, import_seed, parked_vehicles));
  }
  return 2;
}

}  // namespace oltsm::dataset
