// The colours the viewer shares with the server's snapshots, defined once in rfvol.render and read from the service.

async function fetchPalette() {
  const response = await fetch("/viewer/palette.json");
  if (!response.ok) throw new Error(`GET /viewer/palette.json answered HTTP ${response.status}`);
  return response.json();
}

// { obstacles: ["#rrggbb", …], path, voxel_path, start, goal, via, bounds, background }
export const PALETTE = await fetchPalette();
