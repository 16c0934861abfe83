-- Build leases: the process building a version holds its lease and renews it; a lease that
-- expires (its process died) lets another process take the build over. expires is seconds
-- since 1970 on the database's own clock, so processes on machines whose clocks differ agree.
CREATE TABLE build_leases (
    scene_id TEXT NOT NULL, version INTEGER NOT NULL, owner TEXT NOT NULL, expires DOUBLE PRECISION NOT NULL,
    progress DOUBLE PRECISION NOT NULL DEFAULT 0,
    PRIMARY KEY (scene_id, version),
    FOREIGN KEY (scene_id, version) REFERENCES versions(scene_id, version) ON DELETE CASCADE);
