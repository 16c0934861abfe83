-- The tables of the first release: meshes, scenes, their versions (each spec stored by its
-- top-level keys, every value once under its hash) and plans.
CREATE TABLE IF NOT EXISTS meshes (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, file_type TEXT NOT NULL, data BLOB NOT NULL,
    triangles INTEGER NOT NULL, bounds TEXT NOT NULL, watertight INTEGER NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS scenes (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, version INTEGER NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
CREATE TABLE IF NOT EXISTS versions (
    scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE, version INTEGER NOT NULL,
    spec TEXT NOT NULL, change TEXT NOT NULL, created REAL NOT NULL,
    status TEXT NOT NULL DEFAULT 'building', error TEXT,
    PRIMARY KEY (scene_id, version));
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY, scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE,
    version INTEGER NOT NULL, request TEXT NOT NULL, result TEXT NOT NULL, created REAL NOT NULL);
CREATE INDEX IF NOT EXISTS plans_by_scene ON plans (scene_id, created);
CREATE TABLE IF NOT EXISTS spec_parts (hash TEXT PRIMARY KEY, body TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS version_parts (
    scene_id TEXT NOT NULL, version INTEGER NOT NULL, position INTEGER NOT NULL, key TEXT NOT NULL,
    hash TEXT NOT NULL REFERENCES spec_parts(hash),
    PRIMARY KEY (scene_id, version, position),
    FOREIGN KEY (scene_id, version) REFERENCES versions(scene_id, version) ON DELETE CASCADE);
CREATE INDEX IF NOT EXISTS version_parts_by_hash ON version_parts (hash);
