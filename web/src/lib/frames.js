// Decoders of grasplab.v1 binary frames (docs/protocol.md §4). Little-endian.
// Every decoder checks magic, version, kind, camera, payload length, counts
// within limits and no trailing bytes, and throws a FrameError naming the
// part that was wrong; it never reads past the buffer.

export const HEADER_BYTES = 32;
export const KIND_CAMERA = 1;
export const KIND_CLOUDS = 2;
export const CAMERAS = ['head', 'left_forearm', 'right_forearm'];
export const MAX_PAYLOAD = 32 * 1024 * 1024;
export const MAX_OBJECTS = 256;
export const MAX_POINTS = 400000;

export class FrameError extends Error {
  constructor(field, message) {
    super(`${field}: ${message}`);
    this.name = 'FrameError';
    this.field = field;
  }
}

function view(buffer) {
  if (buffer instanceof ArrayBuffer) return new DataView(buffer);
  if (ArrayBuffer.isView(buffer)) return new DataView(buffer.buffer, buffer.byteOffset, buffer.byteLength);
  throw new FrameError('frame', 'not binary data');
}

// {version, kind, camera (name), cameraIndex, sequence, simTime, sceneVersion, payloadLength}
export function decodeFrameHeader(buffer) {
  const dv = view(buffer);
  if (dv.byteLength < HEADER_BYTES) throw new FrameError('header', `short frame (${dv.byteLength} bytes)`);
  if (dv.getUint8(0) !== 0x47 || dv.getUint8(1) !== 0x4c || dv.getUint8(2) !== 0x42 || dv.getUint8(3) !== 0x46)
    throw new FrameError('magic', 'not GLBF');
  const version = dv.getUint8(4);
  if (version !== 1) throw new FrameError('version', `unsupported version ${version}`);
  const kind = dv.getUint8(5);
  if (kind !== KIND_CAMERA && kind !== KIND_CLOUDS) throw new FrameError('kind', `unknown kind ${kind}`);
  const cameraIndex = dv.getUint8(6);
  if (cameraIndex > 2 || (kind === KIND_CLOUDS && cameraIndex !== 0))
    throw new FrameError('camera', `bad camera ${cameraIndex}`);
  const payloadLength = dv.getUint32(28, true);
  if (payloadLength > MAX_PAYLOAD) throw new FrameError('payload_length', 'over 32 MiB');
  if (payloadLength !== dv.byteLength - HEADER_BYTES)
    throw new FrameError('payload_length', `header says ${payloadLength}, frame has ${dv.byteLength - HEADER_BYTES}`);
  const sceneVersion = Number(dv.getBigUint64(20, true));
  return {
    version, kind, cameraIndex, camera: CAMERAS[cameraIndex],
    sequence: dv.getUint32(8, true), simTime: dv.getFloat64(12, true), sceneVersion, payloadLength,
  };
}

// Camera frame: header + the JPEG bytes (a Uint8Array view, no copy).
export function decodeCameraFrame(buffer) {
  const header = decodeFrameHeader(buffer);
  if (header.kind !== KIND_CAMERA) throw new FrameError('kind', 'not a camera frame');
  const dv = view(buffer);
  const jpeg = new Uint8Array(dv.buffer, dv.byteOffset + HEADER_BYTES, header.payloadLength);
  if (jpeg.length < 3 || jpeg[0] !== 0xff || jpeg[1] !== 0xd8) throw new FrameError('jpeg', 'not a JPEG');
  return { header, jpeg };
}

// Cloud frame: header + objects [{id, count, origin [x,y,z], positions Float32Array(3n) in metres
// (base_link), colors Uint8Array(3n)}].
export function decodeCloudFrame(buffer) {
  const header = decodeFrameHeader(buffer);
  if (header.kind !== KIND_CLOUDS) throw new FrameError('kind', 'not a cloud frame');
  const dv = view(buffer);
  const end = dv.byteLength;
  let off = HEADER_BYTES;
  const need = (n, field) => {
    if (off + n > end) throw new FrameError(field, 'truncated');
  };
  need(2, 'object_count');
  const count = dv.getUint16(off, true);
  off += 2;
  if (count > MAX_OBJECTS) throw new FrameError('object_count', `${count} > ${MAX_OBJECTS}`);
  const objects = [];
  for (let k = 0; k < count; ++k) {
    need(2 + 4 + 12, 'object');
    const id = dv.getUint16(off, true);
    const n = dv.getUint32(off + 2, true);
    if (n > MAX_POINTS) throw new FrameError('point_count', `${n} > ${MAX_POINTS}`);
    const origin = [dv.getFloat32(off + 6, true), dv.getFloat32(off + 10, true), dv.getFloat32(off + 14, true)];
    off += 18;
    need(n * 6, 'positions');
    const positions = new Float32Array(3 * n);
    for (let i = 0; i < 3 * n; ++i) positions[i] = origin[i % 3] + dv.getInt16(off + 2 * i, true) / 1000;
    off += n * 6;
    need(n * 3, 'colors');
    const colors = new Uint8Array(dv.buffer.slice(dv.byteOffset + off, dv.byteOffset + off + 3 * n));
    off += n * 3;
    objects.push({ id, count: n, origin, positions, colors });
  }
  if (off !== end) throw new FrameError('trailing', `${end - off} bytes after the last object`);
  return { header, objects };
}

// Test and tool helper: encodes a frame the way the server does.
export function encodeFrame({ kind, cameraIndex = 0, sequence = 1, simTime = 0, sceneVersion = 0 }, payload) {
  const out = new Uint8Array(HEADER_BYTES + payload.length);
  const dv = new DataView(out.buffer);
  out.set([0x47, 0x4c, 0x42, 0x46], 0);
  dv.setUint8(4, 1);
  dv.setUint8(5, kind);
  dv.setUint8(6, cameraIndex);
  dv.setUint32(8, sequence, true);
  dv.setFloat64(12, simTime, true);
  dv.setBigUint64(20, BigInt(sceneVersion), true);
  dv.setUint32(28, payload.length, true);
  out.set(payload, HEADER_BYTES);
  return out;
}

// Test helper: a cloud payload from [{id, origin, points: [[x,y,z,r,g,b]...]}].
export function encodeCloudPayload(objects) {
  let size = 2;
  for (const o of objects) size += 18 + o.points.length * 9;
  const out = new Uint8Array(size);
  const dv = new DataView(out.buffer);
  dv.setUint16(0, objects.length, true);
  let off = 2;
  for (const o of objects) {
    dv.setUint16(off, o.id, true);
    dv.setUint32(off + 2, o.points.length, true);
    o.origin.forEach((v, i) => dv.setFloat32(off + 6 + 4 * i, v, true));
    off += 18;
    for (const p of o.points)
      for (let i = 0; i < 3; ++i, off += 2) dv.setInt16(off, Math.round((p[i] - o.origin[i]) * 1000), true);
    for (const p of o.points) for (let i = 3; i < 6; ++i) out[off++] = p[i];
  }
  return out;
}
