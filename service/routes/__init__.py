"""One router per resource: meshes, scenes, obstacles, plans, inspection, drawing, health and the viewer."""
