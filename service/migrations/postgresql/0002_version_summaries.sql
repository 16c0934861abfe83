-- What listing shows of a version without loading its meshes (grid shape, obstacles as planned).
ALTER TABLE versions ADD COLUMN summary TEXT;
