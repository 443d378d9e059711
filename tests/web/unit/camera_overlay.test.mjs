// Projection of the placement target into the camera image.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { projectPoint, projectRectangle, outlineInImage } from '../../../web/src/lib/camera_overlay.js';

// A camera 1 m above (0.6, 0, 0.7) looking straight down: optical z = -z of
// base_link, optical x = -y of base_link (image right = robot's right),
// optical y = -x (image down = towards the robot). That rotation's quaternion:
// R = [[0,-1,0],[-1,0,0],[0,0,-1]] -> w = 0, x = 1/sqrt2, y = -1/sqrt2, z = 0.
const down = {
  width: 640, height: 480, fx: 500, fy: 500, cx: 319.5, cy: 239.5,
  pose: { position: { x: 0.6, y: 0, z: 1.7 }, orientation: { w: 0, x: Math.SQRT1_2, y: -Math.SQRT1_2, z: 0 } },
};

test('a point straight below the camera lands on the principal point', () => {
  const p = projectPoint(down, { x: 0.6, y: 0, z: 0.7 });
  assert.ok(Math.abs(p.u - 319.5) < 1e-9 && Math.abs(p.v - 239.5) < 1e-9, JSON.stringify(p));
});

test('directions: robot-left is image-left, farther from the robot is image-up; 10 cm at 1 m = 50 px', () => {
  const left = projectPoint(down, { x: 0.6, y: 0.1, z: 0.7 });
  assert.ok(Math.abs(left.u - (319.5 - 50)) < 1e-9 && Math.abs(left.v - 239.5) < 1e-9);
  const far = projectPoint(down, { x: 0.7, y: 0, z: 0.7 });
  assert.ok(Math.abs(far.v - (239.5 - 50)) < 1e-9);
});

test('points behind the camera are not projected; an outline splits there', () => {
  assert.equal(projectPoint(down, { x: 0.6, y: 0, z: 2.0 }), null);
  const lines = projectRectangle(down, { x0: 0.3, x1: 0.6, y0: -0.55, y1: -0.18 }, 0.7);
  assert.equal(lines.length, 1);
  assert.ok(outlineInImage(lines, 640, 480));
  // a rectangle above the camera: nothing to draw
  assert.equal(projectRectangle(down, { x0: 0.3, x1: 0.6, y0: -0.5, y1: 0.5 }, 2.5).length, 0);
  // far off to the side: drawn but not in the image
  const off = projectRectangle(down, { x0: 0.3, x1: 0.6, y0: 5, y1: 6 }, 0.7);
  assert.equal(outlineInImage(off, 640, 480), false);
});
