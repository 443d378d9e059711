// The 3D control view (three.js): the PR2 drawn from boxes and cylinders and
// posed from the `state` events (tool poses, head pan/tilt), the table with
// its six sections and the highlighted target, the segmented object clouds,
// and one 6-DOF interactive marker per gripper (arrows move, rings rotate;
// red when the target is unreachable). Everything is in base_link (x forward,
// y left, z up, metres); three.js's up axis is set to +z.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { TransformControls } from 'three/examples/jsm/controls/TransformControls.js';

export const TABLE = { xNear: 0.3, xFar: 0.9, yRight: -0.55, yLeft: 0.55, topZ: 0.7, thickness: 0.04, rows: 2, cols: 3 };

// Section k = row * 3 + column; row 0 nearer the robot; column 0 on the
// robot's right (negative y). Returns {x0, x1, y0, y1}.
export function sectionBounds(k) {
  const row = Math.floor(k / TABLE.cols);
  const col = k % TABLE.cols;
  const dx = (TABLE.xFar - TABLE.xNear) / TABLE.rows;
  const dy = (TABLE.yLeft - TABLE.yRight) / TABLE.cols;
  return { x0: TABLE.xNear + row * dx, x1: TABLE.xNear + (row + 1) * dx, y0: TABLE.yRight + col * dy, y1: TABLE.yRight + (col + 1) * dy };
}

const UPPER_ARM = 0.4; // m, shoulder to elbow (PR2)
const FOREARM = 0.321; // m, elbow to wrist
const WRIST_TO_TOOL = 0.18; // m, wrist flex to the tool frame
const SHOULDER = { x: -0.05, y: 0.188, z: 0.739675 + 0.3 }; // base_link at the demo torso lift

const mat = (color, extra = {}) => new THREE.MeshStandardMaterial({ color, roughness: 0.7, metalness: 0.1, ...extra });

function box(sx, sy, sz, material) {
  return new THREE.Mesh(new THREE.BoxGeometry(sx, sy, sz), material);
}
function cylinderZ(r, h, material) {
  const m = new THREE.Mesh(new THREE.CylinderGeometry(r, r, h, 20), material);
  m.rotation.x = Math.PI / 2; // three's cylinders run along y
  return m;
}

// A parallel gripper in its tool frame: palm behind the origin along -x,
// fingers along ±y separated by `opening`.
function makeGripper(material) {
  const g = new THREE.Group();
  const palm = box(0.08, 0.07, 0.05, material);
  palm.position.x = -0.1;
  g.add(palm);
  const fingers = [];
  for (const side of [1, -1]) {
    const f = box(0.07, 0.012, 0.025, material);
    f.position.set(-0.03, side * 0.04, 0);
    g.add(f);
    fingers.push(f);
  }
  g.userData.setOpening = (opening) => {
    const half = Math.max(0.006, Math.min(0.09, opening) / 2 + 0.006);
    fingers[0].position.y = half;
    fingers[1].position.y = -half;
  };
  return g;
}

function applyPose(obj, pose) {
  obj.position.set(pose.position.x, pose.position.y, pose.position.z);
  const q = pose.orientation;
  obj.quaternion.set(q.x, q.y, q.z, q.w).normalize();
}

// A link drawn as a cylinder between two points.
function setLink(mesh, a, b) {
  const d = new THREE.Vector3().subVectors(b, a);
  const len = Math.max(1e-4, d.length());
  mesh.position.copy(a).addScaledVector(d, 0.5);
  mesh.scale.set(1, len, 1);
  mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), d.normalize());
}

// Elbow of a two-link arm reaching from shoulder s to wrist w, bent away
// from the body and downwards (display only; the server does the real IK).
export function elbowPoint(s, w, side) {
  const d = new THREE.Vector3().subVectors(w, s);
  const dist = Math.min(d.length(), UPPER_ARM + FOREARM - 1e-3);
  const dir = d.clone().normalize();
  const a = (UPPER_ARM * UPPER_ARM - FOREARM * FOREARM + dist * dist) / (2 * dist);
  const h = Math.sqrt(Math.max(0, UPPER_ARM * UPPER_ARM - a * a));
  const hint = new THREE.Vector3(-0.2, side * 1.0, -0.35);
  const perp = hint.sub(dir.clone().multiplyScalar(hint.dot(dir)));
  if (perp.lengthSq() < 1e-8) perp.set(0, 0, -1);
  perp.normalize();
  return s.clone().addScaledVector(dir, a).addScaledVector(perp, h);
}

export class ControlScene {
  // canvas: the WebGL canvas; onTarget(arm, pose) is called while a marker is
  // dragged (throttled by the caller) and when the drag ends.
  constructor(canvas, { onTarget, interactive = true } = {}) {
    this.canvas = canvas;
    this.onTarget = onTarget;
    this.interactive = interactive;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(2, globalThis.devicePixelRatio || 1));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1b2030);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.05, 20);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(-0.55, -1.35, 2.05);
    this.orbit = new OrbitControls(this.camera, canvas);
    this.orbit.target.set(0.5, 0, 0.75);
    this.orbit.update();
    this.orbit.addEventListener('change', () => this.requestRender());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x303040, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.4);
    sun.position.set(1, -1, 3);
    this.scene.add(sun);
    this.buildTable();
    this.buildRobot();
    this.clouds = new THREE.Group();
    this.scene.add(this.clouds);
    this.markers = {};
    this.grippers = {};
    for (const arm of ['left', 'right']) this.buildArm(arm);
    this.dragging = null;
    this.dirty = true;
    this.resize();
    this.ro = new ResizeObserver(() => this.resize());
    this.ro.observe(canvas);
    const loop = () => {
      if (this.dirty) {
        this.dirty = false;
        this.renderer.render(this.scene, this.camera);
        this.frames = (this.frames || 0) + 1;
      }
      this.raf = requestAnimationFrame(loop);
    };
    this.raf = requestAnimationFrame(loop);
  }

  requestRender() {
    this.dirty = true;
  }

  resize() {
    const w = this.canvas.clientWidth || 640;
    const h = this.canvas.clientHeight || 480;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  buildTable() {
    const t = TABLE;
    const top = box(t.xFar - t.xNear, t.yLeft - t.yRight, t.thickness, mat(0x8a6a48));
    top.position.set((t.xNear + t.xFar) / 2, 0, t.topZ - t.thickness / 2);
    this.scene.add(top);
    for (const [x, y] of [[t.xNear + 0.03, t.yRight + 0.03], [t.xNear + 0.03, t.yLeft - 0.03], [t.xFar - 0.03, t.yRight + 0.03], [t.xFar - 0.03, t.yLeft - 0.03]]) {
      const leg = box(0.04, 0.04, t.topZ - t.thickness, mat(0x5a4630));
      leg.position.set(x, y, (t.topZ - t.thickness) / 2);
      this.scene.add(leg);
    }
    const floor = new THREE.Mesh(new THREE.PlaneGeometry(6, 6), mat(0x2a3042));
    this.scene.add(floor);
    // section boundary lines and one overlay per section
    const pts = [];
    const z = t.topZ + 0.002;
    for (let r = 0; r <= t.rows; ++r) {
      const x = t.xNear + (r * (t.xFar - t.xNear)) / t.rows;
      pts.push(new THREE.Vector3(x, t.yRight, z), new THREE.Vector3(x, t.yLeft, z));
    }
    for (let c = 0; c <= t.cols; ++c) {
      const y = t.yRight + (c * (t.yLeft - t.yRight)) / t.cols;
      pts.push(new THREE.Vector3(t.xNear, y, z), new THREE.Vector3(t.xFar, y, z));
    }
    const lines = new THREE.LineSegments(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: 0xffffff }));
    this.scene.add(lines);
    this.sections = [];
    for (let k = 0; k < t.rows * t.cols; ++k) {
      const b = sectionBounds(k);
      const m = new THREE.Mesh(
        new THREE.PlaneGeometry(b.x1 - b.x0 - 0.01, b.y1 - b.y0 - 0.01),
        new THREE.MeshBasicMaterial({ color: 0xffd400, transparent: true, opacity: 0.45, depthWrite: false }),
      );
      m.position.set((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2, z + 0.001);
      m.visible = false;
      this.scene.add(m);
      this.sections.push(m);
    }
  }

  buildRobot() {
    const grey = mat(0xd6d9de);
    const dark = mat(0x3b4150);
    const base = box(0.66, 0.66, 0.3, dark);
    base.position.set(-0.05 - 0.2, 0, 0.16);
    this.scene.add(base);
    const torso = box(0.24, 0.3, 0.75, grey);
    torso.position.set(-0.25, 0, 0.3 + 0.375 + 0.15);
    this.scene.add(torso);
    const shoulders = box(0.22, 0.5, 0.18, grey);
    shoulders.position.set(SHOULDER.x - 0.02, 0, SHOULDER.z);
    this.scene.add(shoulders);
    // head: pan about z, tilt about y, with the Kinect on top
    this.headPan = new THREE.Group();
    this.headPan.position.set(-0.067, 0, SHOULDER.z + 0.38);
    this.scene.add(this.headPan);
    this.headTilt = new THREE.Group();
    this.headPan.add(this.headTilt);
    const head = box(0.22, 0.3, 0.13, grey);
    this.headTilt.add(head);
    const kinect = box(0.06, 0.28, 0.04, dark);
    kinect.position.set(0.06, 0, 0.09);
    this.headTilt.add(kinect);
    const eye = box(0.02, 0.2, 0.05, mat(0x2e7dd7));
    eye.position.set(0.115, 0, 0);
    this.headTilt.add(eye);
  }

  buildArm(arm) {
    const side = arm === 'left' ? 1 : -1;
    const color = arm === 'left' ? 0x4aa3ff : 0xff9a3c;
    const linkMat = mat(0xc8ccd2);
    const shoulder = new THREE.Vector3(SHOULDER.x, side * SHOULDER.y, SHOULDER.z);
    const upper = new THREE.Mesh(new THREE.CylinderGeometry(0.05, 0.05, 1, 16), linkMat);
    const fore = new THREE.Mesh(new THREE.CylinderGeometry(0.04, 0.04, 1, 16), linkMat);
    const wristLink = new THREE.Mesh(new THREE.CylinderGeometry(0.03, 0.03, 1, 12), linkMat);
    const joint = new THREE.Mesh(new THREE.SphereGeometry(0.06, 16, 12), linkMat);
    joint.position.copy(shoulder);
    const elbow = new THREE.Mesh(new THREE.SphereGeometry(0.05, 16, 12), linkMat);
    this.scene.add(upper, fore, wristLink, joint, elbow);
    const gripper = makeGripper(mat(color));
    this.scene.add(gripper);
    this.grippers[arm] = { gripper, upper, fore, wristLink, elbow, shoulder, side };

    // the marker: a translucent copy of the gripper at the commanded target
    const ghostMat = new THREE.MeshBasicMaterial({ color, transparent: true, opacity: 0.35, depthWrite: false });
    const ghost = makeGripper(ghostMat);
    ghost.userData.material = ghostMat;
    ghost.userData.color = color;
    ghost.visible = false;
    this.scene.add(ghost);
    const marker = { ghost, initialised: false, reachable: true };
    if (this.interactive) {
      const move = new TransformControls(this.camera, this.canvas);
      move.setMode('translate');
      move.setSpace('world'); // arrows along base_link: forward, left, up
      move.setSize(0.9);
      move.showXY = move.showYZ = move.showXZ = false;
      move.attach(ghost);
      const turn = new TransformControls(this.camera, this.canvas);
      turn.setMode('rotate');
      turn.setSpace('local');
      turn.setSize(0.6);
      turn.attach(ghost);
      for (const [tc, other] of [[move, turn], [turn, move]]) {
        this.scene.add(tc.getHelper());
        tc.enabled = false;
        tc.getHelper().visible = false;
        tc.addEventListener('dragging-changed', (e) => {
          this.orbit.enabled = !e.value;
          other.enabled = !e.value && marker.initialised;
          this.dragging = e.value ? arm : null;
          if (!e.value) this.emitTarget(arm, true);
        });
        tc.addEventListener('objectChange', () => {
          this.emitTarget(arm, false);
          this.requestRender();
        });
        tc.addEventListener('change', () => this.requestRender());
      }
      marker.move = move;
      marker.turn = turn;
    }
    this.markers[arm] = marker;
  }

  emitTarget(arm, final) {
    const g = this.markers[arm].ghost;
    const pose = {
      position: { x: g.position.x, y: g.position.y, z: g.position.z },
      orientation: { w: g.quaternion.w, x: g.quaternion.x, y: g.quaternion.y, z: g.quaternion.z },
    };
    this.onTarget?.(arm, pose, final);
  }

  // state: the participant_state model.
  update(state) {
    if (state.head) {
      this.headPan.rotation.z = state.head.pan;
      this.headTilt.rotation.y = state.head.tilt;
    }
    for (const arm of ['left', 'right']) {
      const a = state.arms[arm];
      if (!a || !a.pose) continue;
      const g = this.grippers[arm];
      applyPose(g.gripper, a.pose);
      g.gripper.userData.setOpening(a.opening ?? 0.08);
      const tool = g.gripper.position.clone();
      const xAxis = new THREE.Vector3(1, 0, 0).applyQuaternion(g.gripper.quaternion);
      const wrist = tool.clone().addScaledVector(xAxis, -WRIST_TO_TOOL);
      const elbow = elbowPoint(g.shoulder, wrist, g.side);
      setLink(g.upper, g.shoulder, elbow);
      setLink(g.fore, elbow, wrist);
      setLink(g.wristLink, wrist, tool.clone().addScaledVector(xAxis, -0.13));
      g.elbow.position.copy(elbow);
      const m = this.markers[arm];
      if (!m.initialised) {
        applyPose(m.ghost, a.pose);
        m.ghost.userData.setOpening(0.08);
        m.ghost.visible = true;
        m.initialised = true;
        if (m.move) {
          m.move.enabled = m.turn.enabled = true;
          m.move.getHelper().visible = m.turn.getHelper().visible = true;
        }
      }
      this.setReachable(arm, state.reachable[arm]);
    }
    const target = state.placementTarget ? state.placementTarget.section : -1;
    this.sections.forEach((s, k) => (s.visible = k === target));
    this.requestRender();
  }

  setReachable(arm, reachable) {
    const m = this.markers[arm];
    m.reachable = reachable;
    m.ghost.userData.material.color.set(reachable ? m.ghost.userData.color : 0xff2020);
    m.ghost.userData.material.opacity = reachable ? 0.35 : 0.6;
  }

  // objects: decoded cloud objects [{id, positions, colors}].
  setClouds(objects) {
    for (const c of this.clouds.children) {
      c.geometry.dispose();
      c.material.dispose();
    }
    this.clouds.clear();
    for (const o of objects) {
      const geom = new THREE.BufferGeometry();
      geom.setAttribute('position', new THREE.BufferAttribute(o.positions, 3));
      geom.setAttribute('color', new THREE.BufferAttribute(o.colors, 3, true));
      const pts = new THREE.Points(geom, new THREE.PointsMaterial({ size: 0.006, vertexColors: true }));
      pts.userData.objectId = o.id;
      this.clouds.add(pts);
    }
    this.requestRender();
  }

  // Screen position (CSS px, relative to the canvas) of a base_link point.
  project(x, y, z) {
    const v = new THREE.Vector3(x, y, z).project(this.camera);
    return { x: ((v.x + 1) / 2) * this.canvas.clientWidth, y: ((1 - v.y) / 2) * this.canvas.clientHeight };
  }

  // Test and accessibility hook: the marker's origin and the screen direction
  // of its arrow along base_link's x, y or z, in CSS px per metre.
  markerAxisOnScreen(arm, axis) {
    const g = this.markers[arm].ghost;
    // the arrows are in base_link (world) axes
    const dir = new THREE.Vector3(axis === 'x' ? 1 : 0, axis === 'y' ? 1 : 0, axis === 'z' ? 1 : 0);
    const o = this.project(g.position.x, g.position.y, g.position.z);
    const p = this.project(g.position.x + dir.x * 0.1, g.position.y + dir.y * 0.1, g.position.z + dir.z * 0.1);
    return { origin: o, perMetre: { x: (p.x - o.x) * 10, y: (p.y - o.y) * 10 } };
  }

  hoveredHandle(arm) {
    const m = this.markers[arm];
    if (!m.move) return null;
    return m.move.axis ? `move:${m.move.axis}` : m.turn.axis ? `turn:${m.turn.axis}` : null;
  }

  markerPose(arm) {
    const g = this.markers[arm].ghost;
    return { position: { x: g.position.x, y: g.position.y, z: g.position.z } };
  }

  // Moves a marker by (dx, dy, dz) metres in base_link and sends the target
  // (keyboard control of the marker).
  nudge(arm, dx, dy, dz) {
    const g = this.markers[arm].ghost;
    if (!this.markers[arm].initialised) return;
    g.position.x += dx;
    g.position.y += dy;
    g.position.z += dz;
    this.emitTarget(arm, true);
    this.requestRender();
  }

  // Sets a marker's orientation (w-first quaternion, base_link) and sends the target.
  setMarkerOrientation(arm, q) {
    const m = this.markers[arm];
    if (!m.initialised) return;
    m.ghost.quaternion.set(q.x, q.y, q.z, q.w).normalize();
    this.emitTarget(arm, true);
    this.requestRender();
  }

  // Turns a marker about base_link's z axis by `rad` and sends the target.
  yaw(arm, rad) {
    const m = this.markers[arm];
    if (!m.initialised) return;
    m.ghost.quaternion.premultiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), rad));
    this.emitTarget(arm, true);
    this.requestRender();
  }

  dispose() {
    cancelAnimationFrame(this.raf);
    this.ro.disconnect();
    this.renderer.dispose();
  }
}

// A read-only viewer of clouds (demonstration browser, merge pairs): points,
// an optional gripper pose, orbit controls.
export class CloudViewer {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1b2030);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 20);
    this.camera.up.set(0, 0, 1);
    this.orbit = new OrbitControls(this.camera, canvas);
    this.orbit.addEventListener('change', () => this.render());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x303040, 2));
    this.content = new THREE.Group();
    this.scene.add(this.content);
    this.scene.add(new THREE.AxesHelper(0.05));
    this.resize();
  }

  resize() {
    const w = this.canvas.clientWidth || 480;
    const h = this.canvas.clientHeight || 360;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
  }

  clear() {
    this.content.traverse((o) => {
      o.geometry?.dispose();
      o.material?.dispose?.();
    });
    this.content.clear();
  }

  // objects: [{positions, colors}], tint: optional colour replacing the
  // points' colours (to tell two clouds apart).
  addCloud(objects, tint = null, offset = [0, 0, 0]) {
    for (const o of objects) {
      const geom = new THREE.BufferGeometry();
      geom.setAttribute('position', new THREE.BufferAttribute(o.positions, 3));
      if (!tint) geom.setAttribute('color', new THREE.BufferAttribute(o.colors, 3, true));
      const pts = new THREE.Points(geom, new THREE.PointsMaterial({ size: 0.004, vertexColors: !tint, color: tint ?? 0xffffff }));
      pts.position.set(...offset);
      this.content.add(pts);
    }
  }

  addGripper(pose) {
    const g = makeGripper(mat(0xff9a3c));
    applyPose(g, pose);
    g.userData.setOpening(0.06);
    this.content.add(g);
    const axes = new THREE.AxesHelper(0.08);
    axes.position.copy(g.position);
    axes.quaternion.copy(g.quaternion);
    this.content.add(axes);
  }

  frame() {
    const b = new THREE.Box3().setFromObject(this.content);
    if (b.isEmpty()) return this.render();
    const c = b.getCenter(new THREE.Vector3());
    const r = Math.max(0.05, b.getSize(new THREE.Vector3()).length());
    this.orbit.target.copy(c);
    this.camera.position.set(c.x - r * 0.9, c.y - r * 1.1, c.z + r * 0.9);
    this.orbit.update();
    this.render();
  }

  render() {
    this.renderer.render(this.scene, this.camera);
  }

  dispose() {
    this.clear();
    this.renderer.dispose();
  }
}
