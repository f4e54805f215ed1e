-- Catalog schema v1: the maps of a data directory and their settings.
-- Append-only once landed: never edit this file; add 0002_... instead.
CREATE TABLE maps (
  name              TEXT PRIMARY KEY,
  created_unix_ms   INTEGER NOT NULL,
  north_reference   INTEGER NOT NULL CHECK (north_reference IN (0, 1)),  -- 0 magnetic, 1 true
  -- MappingThresholds, one column each.
  min_score          REAL NOT NULL,
  min_range_m        REAL NOT NULL,
  max_range_m        REAL NOT NULL,
  promote_frames     INTEGER NOT NULL,
  promote_span_s     REAL NOT NULL,
  knn                INTEGER NOT NULL,
  edge_max_range_m   REAL NOT NULL,
  v_max_mps          REAL NOT NULL,
  lost_after_frames  INTEGER NOT NULL,
  lost_after_s       REAL NOT NULL,
  loop_closure_every INTEGER NOT NULL,
  retire_belief      REAL NOT NULL,
  -- Optional geo-anchor: all four NULL or all four set.
  geo_node            INTEGER,
  geo_lat_deg         REAL,
  geo_lon_deg         REAL,
  geo_declination_deg REAL,
  CHECK ((geo_node IS NULL) = (geo_lat_deg IS NULL)
         AND (geo_node IS NULL) = (geo_lon_deg IS NULL)
         AND (geo_node IS NULL) = (geo_declination_deg IS NULL))
) STRICT;

-- Landmark classes (kind 0, position = ClassId) and dynamic classes (kind 1).
CREATE TABLE map_classes (
  map      TEXT NOT NULL REFERENCES maps(name) ON DELETE CASCADE,
  kind     INTEGER NOT NULL CHECK (kind IN (0, 1)),
  position INTEGER NOT NULL,
  name     TEXT NOT NULL,
  PRIMARY KEY (map, kind, position)
) STRICT, WITHOUT ROWID;

-- Detector class name -> landmark class name.
CREATE TABLE map_aliases (
  map            TEXT NOT NULL REFERENCES maps(name) ON DELETE CASCADE,
  detector_class TEXT NOT NULL,
  landmark_class TEXT NOT NULL,
  PRIMARY KEY (map, detector_class)
) STRICT, WITHOUT ROWID;
