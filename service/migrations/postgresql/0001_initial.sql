-- The tables of the first release, as in sqlite/0001: meshes, scenes, their versions (each
-- spec stored by its top-level keys, every value once under its hash) and plans. Times are
-- float8 seconds; plans.seq orders plans by insertion (SQLite's rowid).
CREATE TABLE meshes (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, file_type TEXT NOT NULL, data BYTEA NOT NULL,
    triangles INTEGER NOT NULL, bounds TEXT NOT NULL, watertight INTEGER NOT NULL, created DOUBLE PRECISION NOT NULL);
CREATE TABLE scenes (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, version INTEGER NOT NULL,
    created DOUBLE PRECISION NOT NULL, updated DOUBLE PRECISION NOT NULL);
CREATE TABLE versions (
    scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE, version INTEGER NOT NULL,
    spec TEXT NOT NULL, change TEXT NOT NULL, created DOUBLE PRECISION NOT NULL,
    status TEXT NOT NULL DEFAULT 'building', error TEXT,
    PRIMARY KEY (scene_id, version));
CREATE TABLE plans (
    seq BIGINT GENERATED ALWAYS AS IDENTITY UNIQUE,
    id TEXT PRIMARY KEY, scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE,
    version INTEGER NOT NULL, request TEXT NOT NULL, result TEXT NOT NULL, created DOUBLE PRECISION NOT NULL);
CREATE INDEX plans_by_scene ON plans (scene_id, created);
CREATE TABLE spec_parts (hash TEXT PRIMARY KEY, body TEXT NOT NULL);
CREATE TABLE version_parts (
    scene_id TEXT NOT NULL, version INTEGER NOT NULL, position INTEGER NOT NULL, key TEXT NOT NULL,
    hash TEXT NOT NULL REFERENCES spec_parts(hash),
    PRIMARY KEY (scene_id, version, position),
    FOREIGN KEY (scene_id, version) REFERENCES versions(scene_id, version) ON DELETE CASCADE);
CREATE INDEX version_parts_by_hash ON version_parts (hash);
