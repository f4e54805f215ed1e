#pragma once
// `oltsm dataset ...` (docs/DATASETS.md): generate a synthetic dataset,
// import a real recording, or print a dataset's statistics.
//
//   dataset generate --world hallway|hospital|campus --seed N --out DIR [--sessions LH0,LH1]
//                    [--covariance auto|on|off]
//   dataset import tum-fr2-desk|av2|kitti-tracking --from DIR --out DIR
//   dataset stats --in DIR [--markdown]
//   dataset checksum --in DIR

namespace oltsm::dataset {

// Runs the subcommand in argv[1..] (argv[0] is the program or "dataset");
// returns the process exit code (0 ok, 1 failure, 2 usage). Prints to
// stdout/stderr.
int RunDatasetCommand(int argc, char** argv);

}  // namespace oltsm::dataset
