#include <fmt/format.h>

#include "clients/dataset/dataset_io.h"
#include "clients/dataset/importers.h"
#include "clients/dataset/kitti_fit.h"

namespace oltsm::dataset {

core::Status ImportKittiTracking(const std::string& from, const std::string& out, double score_threshold) {
  KittiFitOptions options;
  options.score_threshold = score_threshold;
  core::Result<KittiFit> fit = FitKittiTracking(from, options);
  if (!fit.ok()) return fit.status();
  OLTSM_RETURN_IF_ERROR(MakeDirs(out));
  OLTSM_RETURN_IF_ERROR(WriteFile(out + "/kitti_fit.json", KittiFitToJson(*fit)));
  OLTSM_RETURN_IF_ERROR(WriteFile(out + "/kitti_fit.md", KittiFitToMarkdown(*fit)));
  OLTSM_RETURN_IF_ERROR(WriteFile(out + "/kitti_fit.svg", KittiFitToSvg(*fit)));
  fmt::print("{}", KittiFitToMarkdown(*fit));
  return core::Status::Ok();
}

}  // namespace oltsm::dataset
