-- Map file schema v2: published layout versions per component, so that a
-- component's layout version keeps growing across restarts (DESIGN §1).
-- Positions are derived from the edges and not stored.
CREATE TABLE layouts (
  component INTEGER PRIMARY KEY CHECK (component > 0),
  version   INTEGER NOT NULL CHECK (version >= 0)
) STRICT;
