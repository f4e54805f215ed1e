#pragma once
// Strong ID types (STYLE.md "Naming"): a NodeId is not a ClassId is not a seq.

#include <compare>
#include <cstdint>
#include <functional>
#include <string>

namespace oltsm::core {

// Per-map serial number of a node, in insertion order, starting at 1.
// 0 means "no node". A merged-away id stays an alias of its survivor.
struct NodeId {
  std::int64_t value = 0;
  bool valid() const { return value > 0; }
  auto operator<=>(const NodeId&) const = default;
};

// Index into the map's append-only class table (0 = first registered class).
struct ClassId {
  std::int32_t value = -1;
  bool valid() const { return value >= 0; }
  auto operator<=>(const ClassId&) const = default;
};

// A connected component of the map, named by its oldest (smallest) node id,
// so the name survives merges: the merged component keeps the older frame.
struct ComponentId {
  std::int64_t value = 0;
  auto operator<=>(const ComponentId&) const = default;
};

// ROS-style stamp {sec, nanosec}.
struct Stamp {
  std::int64_t sec = 0;
  std::uint32_t nanosec = 0;
  double seconds() const { return static_cast<double>(sec) + 1e-9 * static_cast<double>(nanosec); }
  static Stamp FromSeconds(double s) {
    auto whole = static_cast<std::int64_t>(s);
    if (static_cast<double>(whole) > s) --whole;
    auto ns = static_cast<std::int64_t>((s - static_cast<double>(whole)) * 1e9 + 0.5);
    if (ns >= 1000000000) {
      ++whole;
      ns -= 1000000000;
    }
    return Stamp{whole, static_cast<std::uint32_t>(ns)};
  }
  auto operator<=>(const Stamp&) const = default;
};

}  // namespace oltsm::core

template <>
struct std::hash<oltsm::core::NodeId> {
  std::size_t operator()(const oltsm::core::NodeId& id) const noexcept {
    return std::hash<std::int64_t>{}(id.value);
  }
};
template <>
struct std::hash<oltsm::core::ClassId> {
  std::size_t operator()(const oltsm::core::ClassId& id) const noexcept {
    return std::hash<std::int32_t>{}(id.value);
  }
};
