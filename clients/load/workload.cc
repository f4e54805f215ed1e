#include "clients/load/workload.h"

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>

namespace oltsm::load {

using nlohmann::json;

namespace {

// Reads the lines of `path` (not parsed); InvalidArgument when unreadable or empty.
core::Result<std::vector<std::string>> ReadLines(const std::string& path) {
  std::ifstream in(path);
  if (!in) return core::InvalidArgument("cannot read frames file " + path, "frames");
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty()) lines.push_back(std::move(line));
  }
  if (lines.empty()) return core::InvalidArgument("no frame in " + path, "frames");
  return lines;
}

core::Result<json> Parse(const std::string& text, const std::string& where) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    return core::InvalidArgument(where + ": " + e.what(), "frames");
  }
}

}  // namespace

core::Result<std::vector<RobotWork>> BuildRobotWork(const WorkloadOptions& options) {
  if (options.frames_files.empty()) return core::InvalidArgument("no frames file", "frames");
  std::vector<std::vector<std::string>> files;
  for (const std::string& path : options.frames_files) {
    auto lines = ReadLines(path);
    if (!lines.ok()) return lines.status();
    files.push_back(std::move(*lines));
  }
  const std::size_t f = files.size();
  std::vector<RobotWork> robots(options.robots);
  for (std::size_t k = 0; k < options.robots; ++k) {
    const std::vector<std::string>& lines = files[k % f];
    // Robots k, k+F, k+2F, ... share file k mod F; the j-th of them starts j/sharers of the way in.
    const std::size_t sharers = (options.robots - k % f + f - 1) / f;
    const std::size_t start = (k / f) * lines.size() / std::max<std::size_t>(sharers, 1);
    RobotWork& work = robots[k];
    work.robot_id = options.robot_prefix + std::to_string(k);
    work.bodies.reserve(options.frames_per_robot);
    std::size_t wrap = 0;
    std::int64_t seq = 0;
    for (std::size_t i = 0; i < options.frames_per_robot; ++i) {
      const std::size_t pos = (start + i) % lines.size();
      if (i > 0 && pos == 0) {
        ++wrap;  // back at the start of the session: a new boot, seq from 1
        seq = 0;
      }
      auto frame = Parse(lines[pos], options.frames_files[k % f] + " line " + std::to_string(pos + 1));
      if (!frame.ok()) return frame.status();
      std::string boot = work.robot_id + "-" + options.boot_suffix;
      if (wrap > 0) boot += "-w" + std::to_string(wrap);
      (*frame)["robot_id"] = work.robot_id;
      (*frame)["boot_id"] = boot;
      (*frame)["seq"] = ++seq;
      work.bodies.push_back(frame->dump());
    }
  }
  return robots;
}

core::Result<std::vector<std::string>> BuildLocalizeBodies(const std::string& frames_file, std::size_t count,
                                                           std::size_t span, std::size_t stride,
                                                           std::size_t every, std::size_t max_bytes,
                                                           const std::string& robot_id) {
  auto lines = ReadLines(frames_file);
  if (!lines.ok()) return lines.status();
  stride = std::max<std::size_t>(stride, 1);
  every = std::max<std::size_t>(every, 1);
  std::vector<std::string> bodies;
  for (std::size_t end = span; end <= lines->size() && bodies.size() < count; end += every) {
    json window = json::array();
    for (std::size_t i = end - span; i < end; i += stride) {
      auto frame = Parse((*lines)[i], frames_file + " line " + std::to_string(i + 1));
      if (!frame.ok()) return frame.status();
      (*frame)["robot_id"] = robot_id;
      window.push_back(std::move(*frame));
    }
    std::string body;
    while (!window.empty()) {
      json request = {{"frames", window}};
      if (window.back().contains("compass_heading_deg")) {
        request["compass_heading_deg"] = window.back()["compass_heading_deg"];
      }
      body = request.dump();
      if (body.size() <= max_bytes) break;
      window.erase(window.begin());  // drop the oldest until it fits
    }
    if (!window.empty()) bodies.push_back(std::move(body));
  }
  if (bodies.empty()) return core::InvalidArgument("no localization window fits in " + frames_file, "localize");
  return bodies;
}

}  // namespace oltsm::load
