// oltsm-dataset: the `oltsm dataset ...` subcommands as their own tool.
#include "clients/dataset/dataset_cli.h"

int main(int argc, char** argv) { return oltsm::dataset::RunDatasetCommand(argc, argv); }
