#include "core/map_settings.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

MapSettings Valid() {
  MapSettings s;
  s.name = "hall-1";
  s.landmark_classes = DefaultLandmarkClasses();
  s.dynamic_classes = {"person"};
  s.aliases = {{"fire hydrant", "fire_hydrant"}};
  return s;
}

// Aliases map detector names to the map's classes; dynamic classes never map.
TEST(MapSettingsTest, ClassifyAppliesAliases) {
  const MapSettings s = Valid();
  EXPECT_EQ(s.Classify("door").value, 0);
  EXPECT_EQ(s.Classify("fire hydrant").value, 1);
  EXPECT_FALSE(s.Classify("person").valid());
  EXPECT_TRUE(s.IsDynamic("person"));
  EXPECT_FALSE(s.Classify("unicorn").valid());
}

// Each invalid setting is refused naming its field.
TEST(MapSettingsTest, InvalidSettingsNameTheirField) {
  EXPECT_TRUE(ValidateMapSettings(Valid()).ok());
  MapSettings s = Valid();
  s.name = "Bad Name";
  EXPECT_EQ(ValidateMapSettings(s).field(), "/name");
  s = Valid();
  s.landmark_classes.push_back("door");
  EXPECT_EQ(ValidateMapSettings(s).field(), "/landmark_classes/10");
  s = Valid();
  s.aliases["x"] = "nothing";
  EXPECT_EQ(ValidateMapSettings(s).field(), "/aliases/x");
  s = Valid();
  s.dynamic_classes.push_back("door");
  EXPECT_EQ(ValidateMapSettings(s).field(), "/dynamic_classes/1");
  s = Valid();
  s.thresholds.min_score = 1.5;
  EXPECT_EQ(ValidateMapSettings(s).field(), "/thresholds/min_score");
  s = Valid();
  s.thresholds.max_range_m = 0.1;
  EXPECT_EQ(ValidateMapSettings(s).field(), "/thresholds/max_range_m");
}

}  // namespace
}  // namespace oltsm::core
