-- Map file schema v3: no index of nodes by last_seen. No query reads nodes
-- in that order, and every observation moves a node's entry in it (its old
-- leaf and the newest one written again): two of the 16 pages a frame wrote
-- on average (docs/STORAGE.md "Write volume").
DROP INDEX nodes_by_last_seen;
