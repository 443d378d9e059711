// Projection of base_link points into a camera image with the server's
// camera model (`camera_model` event, docs/protocol.md): pinhole intrinsics
// fx, fy, cx, cy in pixels (u right, v down; integer values are pixel
// centres) and the optical frame's pose in base_link (x right, y down, z
// along the view; orientation a unit quaternion w, x, y, z). Pure: node's
// test runner checks it.

// Rotates v by the unit quaternion q (w-first) conjugated: the optical-frame
// coordinates of a base_link direction.
function rotateInverse(q, v) {
  // R^T v with R from q
  const { w, x, y, z } = q;
  const r00 = 1 - 2 * (y * y + z * z), r01 = 2 * (x * y - w * z), r02 = 2 * (x * z + w * y);
  const r10 = 2 * (x * y + w * z), r11 = 1 - 2 * (x * x + z * z), r12 = 2 * (y * z - w * x);
  const r20 = 2 * (x * z - w * y), r21 = 2 * (y * z + w * x), r22 = 1 - 2 * (x * x + y * y);
  return {
    x: r00 * v.x + r10 * v.y + r20 * v.z,
    y: r01 * v.x + r11 * v.y + r21 * v.z,
    z: r02 * v.x + r12 * v.y + r22 * v.z,
  };
}

// base_link point {x, y, z} (m) -> pixel {u, v}, or null when the point is
// not in front of the camera (closer than 1 cm along the optical axis).
export function projectPoint(model, p) {
  const t = model.pose.position;
  const c = rotateInverse(model.pose.orientation, { x: p.x - t.x, y: p.y - t.y, z: p.z - t.z });
  if (!(c.z > 0.01)) return null;
  return { u: model.fx * (c.x / c.z) + model.cx, v: model.fy * (c.y / c.z) + model.cy };
}

// The outline of an axis-aligned rectangle on the plane z (a table section:
// {x0, x1, y0, y1} in base_link) as image polylines: each edge sampled every
// `step` m; runs of points behind the camera split the outline.
export function projectRectangle(model, b, z, step = 0.02) {
  const corners = [
    [b.x0, b.y0], [b.x1, b.y0], [b.x1, b.y1], [b.x0, b.y1], [b.x0, b.y0],
  ];
  const lines = [];
  let cur = [];
  for (let k = 0; k + 1 < corners.length; ++k) {
    const [ax, ay] = corners[k];
    const [bx, by] = corners[k + 1];
    const n = Math.max(1, Math.ceil(Math.hypot(bx - ax, by - ay) / step));
    for (let i = k === 0 ? 0 : 1; i <= n; ++i) {
      const f = i / n;
      const q = projectPoint(model, { x: ax + (bx - ax) * f, y: ay + (by - ay) * f, z });
      if (q) cur.push(q);
      else if (cur.length) {
        lines.push(cur);
        cur = [];
      }
    }
  }
  if (cur.length) lines.push(cur);
  return lines.filter((l) => l.length >= 2);
}

// True when some point of the polylines lies inside the image.
export function outlineInImage(lines, width, height) {
  return lines.some((l) => l.some((p) => p.u >= -0.5 && p.u <= width - 0.5 && p.v >= -0.5 && p.v <= height - 0.5));
}
