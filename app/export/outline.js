// A room of its own outline (an L-shaped bar, a room with a notch): appended to the viewer's module only then
// (app/export/viewer.py). The floor is the outline's polygon instead of its bounding box's plane, and the
// half-metre grid is cut where it leaves the outline (DATA.floorGrid: x0, y0, x1, y1 per line, z-up).
{
  const corners = DATA.outline; // counter-clockwise, z-up (x, y pairs)
  const shape = new THREE.Shape();
  for (let i = 0; i < corners.length; i += 2) (i ? shape.lineTo : shape.moveTo).call(shape, corners[i], corners[i + 1]);
  floor.geometry.dispose();
  floor.geometry = new THREE.ShapeGeometry(shape); // in x-y, as the plane was: the same turn lays it on the floor
  const lines = [];
  const flat = DATA.floorGrid;
  for (let i = 0; i < flat.length; i += 4) lines.push(flat[i], 0.003, -flat[i + 1], flat[i + 2], 0.003, -flat[i + 3]);
  gridGeometry.setAttribute("position", new THREE.Float32BufferAttribute(lines, 3));
  window.snippetViewer.floorOutline = () => corners.slice();
}
