# oltsm::dataset — the dataset generator and the converters of the real
# recordings (DESIGN §7, docs/DATASETS.md). Depends on core only (types and
# frames); never on storage/, api/ or server/.
add_library(oltsm_dataset
  dataset_cli.cc
  dataset_io.cc
  generator.cc
  import_kitti.cc
  import_real.cc
  kitti_fit.cc
  random.cc
  sensor_model.cc
  stats.cc
  wire_json.cc
  world.cc
)
add_library(oltsm::dataset ALIAS oltsm_dataset)
target_include_directories(oltsm_dataset PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_dataset
  PUBLIC oltsm::core
  PRIVATE fmt::fmt nlohmann_json::nlohmann_json CLI11::CLI11 Eigen3::Eigen oltsm_warnings)
# Byte-identical output across compilers: no FMA contraction.
target_compile_options(oltsm_dataset PRIVATE -ffp-contract=off)

# Stand-alone tool with the same subcommands as `oltsm dataset ...`.
add_executable(oltsm-dataset main.cc)
target_link_libraries(oltsm-dataset PRIVATE oltsm::dataset oltsm_warnings)
