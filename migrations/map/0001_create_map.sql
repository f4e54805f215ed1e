-- Map file schema v1 (one file per map): class table, robots, nodes, aliases,
-- edges, revision. Append-only once landed: never edit this file; add 0002_...
-- Never renumber stored enums: nodes.state 0 active, 1 retired.

-- Single-row values; 'revision' is bumped once per commit.
CREATE TABLE meta (
  key   TEXT PRIMARY KEY,
  value INTEGER NOT NULL
) STRICT, WITHOUT ROWID;
INSERT INTO meta (key, value) VALUES ('revision', 0);

-- The append-only class table: id = ClassId (0, 1, ...).
CREATE TABLE classes (
  id   INTEGER PRIMARY KEY CHECK (id >= 0),
  name TEXT NOT NULL UNIQUE
) STRICT;

-- Per robot: the last committed (boot_id, seq), session state, last seen.
CREATE TABLE robots (
  robot_id          TEXT PRIMARY KEY,
  boot_id           TEXT NOT NULL,
  last_seq          INTEGER NOT NULL,
  session_state     INTEGER NOT NULL,
  last_seen_sec     INTEGER NOT NULL,
  last_seen_nanosec INTEGER NOT NULL,
  pose_json         TEXT NOT NULL
) STRICT, WITHOUT ROWID;

-- N_i = {id, class, attributes} (core::Node). id is the per-map serial.
CREATE TABLE nodes (
  id                 INTEGER PRIMARY KEY CHECK (id > 0),
  class_id           INTEGER NOT NULL,
  colour             TEXT NOT NULL,
  mean_score         REAL NOT NULL,
  observations       INTEGER NOT NULL,
  first_seen_sec     INTEGER NOT NULL,
  first_seen_nanosec INTEGER NOT NULL,
  last_seen_sec      INTEGER NOT NULL,
  last_seen_nanosec  INTEGER NOT NULL,
  first_robot        TEXT NOT NULL,
  last_robot         TEXT NOT NULL,
  existence_belief   REAL NOT NULL,
  miss_passes        INTEGER NOT NULL,
  miss_sessions      INTEGER NOT NULL,
  state              INTEGER NOT NULL CHECK (state IN (0, 1)),
  extra_json         TEXT NOT NULL
) STRICT;
CREATE INDEX nodes_by_class ON nodes (class_id, state, id);
CREATE INDEX nodes_by_last_seen ON nodes (last_seen_sec, last_seen_nanosec);

-- A merged-away id and the node it was merged into (chains resolve).
CREATE TABLE node_aliases (
  alias    INTEGER PRIMARY KEY CHECK (alias > 0),
  survivor INTEGER NOT NULL CHECK (survivor > 0 AND survivor <> alias)
) STRICT;

-- E_ij stored once with i < j: d = p_j - p_i (metres, ENU), the symmetric
-- covariance's upper triangle, n_obs, rejected observations.
CREATE TABLE edges (
  i        INTEGER NOT NULL,
  j        INTEGER NOT NULL,
  dx       REAL NOT NULL,
  dy       REAL NOT NULL,
  dz       REAL NOT NULL,
  cov_xx   REAL NOT NULL,
  cov_xy   REAL NOT NULL,
  cov_xz   REAL NOT NULL,
  cov_yy   REAL NOT NULL,
  cov_yz   REAL NOT NULL,
  cov_zz   REAL NOT NULL,
  n_obs    INTEGER NOT NULL,
  rejected INTEGER NOT NULL,
  PRIMARY KEY (i, j),
  CHECK (0 < i AND i < j)
) STRICT, WITHOUT ROWID;
-- Edges by i are the primary key's prefix; edges by j:
CREATE INDEX edges_by_j ON edges (j, i);
