#include "storage/catalog.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "storage/map_store.h"
#include "tests/storage/test_util.h"

namespace oltsm::storage {
namespace {

core::MapSettings Settings(const std::string& name) {
  core::MapSettings s;
  s.name = name;
  s.landmark_classes = {"door", "fire_hydrant", "sign"};
  s.aliases = {{"fire hydrant", "fire_hydrant"}, {"doorway", "door"}};
  s.dynamic_classes = {"person", "cart"};
  s.thresholds.min_score = 0.61;
  s.thresholds.knn = 5;
  s.thresholds.retire_belief = 0.15;
  s.thresholds.lost_after_s = 4.5;
  s.north_reference = core::NorthReference::kTrue;
  return s;
}

bool Exists(const std::string& p) { return ::access(p.c_str(), F_OK) == 0; }

// Every setting written at creation reads back equal, before and after a
// restart; the map file exists with its class table seeded.
TEST(CatalogTest, CreateGetListSurviveRestart) {
  const std::string dir = testing::FreshDir();
  core::MapSettings a = Settings("hall");
  a.geo_anchor = core::GeoAnchor{core::NodeId{3}, 48.1, 11.5, 2.5};
  {
    auto cat = Catalog::Open(dir);
    ASSERT_TRUE(cat.ok()) << cat.status().ToString();
    auto rec = (*cat)->CreateMap(a, 1234);
    ASSERT_TRUE(rec.ok()) << rec.status().ToString();
    EXPECT_EQ(rec->file_path, (*cat)->MapPath("hall"));
    EXPECT_TRUE(Exists(rec->file_path));
    ASSERT_TRUE((*cat)->CreateMap(Settings("atrium"), 99).ok());
  }
  auto cat = Catalog::Open(dir);
  ASSERT_TRUE(cat.ok());
  auto list = (*cat)->ListMaps();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 2u);
  EXPECT_EQ((*list)[0].settings.name, "atrium");
  const MapRecord& h = (*list)[1];
  EXPECT_EQ(h.settings.name, "hall");
  EXPECT_EQ(h.created_unix_ms, 1234);
  EXPECT_EQ(h.settings.landmark_classes, a.landmark_classes);
  EXPECT_EQ(h.settings.aliases, a.aliases);
  EXPECT_EQ(h.settings.dynamic_classes, a.dynamic_classes);
  EXPECT_EQ(h.settings.north_reference, core::NorthReference::kTrue);
  EXPECT_DOUBLE_EQ(h.settings.thresholds.min_score, 0.61);
  EXPECT_EQ(h.settings.thresholds.knn, 5);
  EXPECT_DOUBLE_EQ(h.settings.thresholds.retire_belief, 0.15);
  EXPECT_DOUBLE_EQ(h.settings.thresholds.lost_after_s, 4.5);
  EXPECT_EQ(h.settings.thresholds.promote_frames, a.thresholds.promote_frames);
  ASSERT_TRUE(h.settings.geo_anchor.has_value());
  EXPECT_EQ(h.settings.geo_anchor->node, core::NodeId{3});
  EXPECT_DOUBLE_EQ(h.settings.geo_anchor->lon_deg, 11.5);
  EXPECT_DOUBLE_EQ(h.settings.geo_anchor->declination_deg, 2.5);
  EXPECT_FALSE((*list)[0].settings.geo_anchor.has_value());

  auto got = (*cat)->GetMap("hall");
  ASSERT_TRUE(got.ok());
  auto store = MapStore::Open(got->file_path);
  ASSERT_TRUE(store.ok());
  auto loaded = (*store)->Load();
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ(loaded->class_table, a.landmark_classes);
  EXPECT_EQ(loaded->revision, 0);
}

// Creating a map twice is AlreadyExists; unknown maps are NotFound; a bad
// name is InvalidArgument.
TEST(CatalogTest, DuplicateUnknownAndBadNames) {
  auto cat = Catalog::Open(testing::FreshDir());
  ASSERT_TRUE(cat.ok());
  ASSERT_TRUE((*cat)->CreateMap(Settings("hall"), 1).ok());
  auto again = (*cat)->CreateMap(Settings("hall"), 2);
  EXPECT_EQ(again.status().code(), core::StatusCode::kAlreadyExists);
  EXPECT_EQ((*cat)->GetMap("nope").status().code(), core::StatusCode::kNotFound);
  EXPECT_EQ((*cat)->DeleteMap("nope").code(), core::StatusCode::kNotFound);
  EXPECT_EQ((*cat)->CreateMap(Settings("../evil"), 1).status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ((*cat)->GetMap("hall")->created_unix_ms, 1);
}

// Deleting removes the row and the file with its -wal/-shm; the name can be
// reused and starts empty.
TEST(CatalogTest, DeleteRemovesRowAndFiles) {
  const std::string dir = testing::FreshDir();
  auto cat = Catalog::Open(dir);
  ASSERT_TRUE(cat.ok());
  auto rec = (*cat)->CreateMap(Settings("hall"), 1);
  ASSERT_TRUE(rec.ok());
  {
    auto store = MapStore::Open(rec->file_path);
    ASSERT_TRUE(store.ok());
    WriteBatch b;
    b.delta.upserted_nodes.push_back(testing::MakeNode(1, 0));
    ASSERT_TRUE((*store)->Apply({b}).ok());
  }
  ASSERT_TRUE((*cat)->DeleteMap("hall").ok());
  EXPECT_FALSE(Exists(rec->file_path));
  EXPECT_FALSE(Exists(rec->file_path + "-wal"));
  EXPECT_FALSE(Exists(rec->file_path + "-shm"));
  EXPECT_EQ((*cat)->GetMap("hall").status().code(), core::StatusCode::kNotFound);
  ASSERT_TRUE((*cat)->CreateMap(Settings("hall"), 2).ok());
  auto store = MapStore::Open(rec->file_path);
  ASSERT_TRUE(store.ok());
  EXPECT_EQ((*store)->Load()->graph.node_count(), 0u);
}

}  // namespace
}  // namespace oltsm::storage
