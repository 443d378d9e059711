// Binary frame decoding (docs/protocol.md §4) as the pages do it.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import {
  decodeFrameHeader, decodeCameraFrame, decodeCloudFrame, encodeFrame, encodeCloudPayload, FrameError, KIND_CAMERA, KIND_CLOUDS,
} from '../../../web/src/lib/frames.js';

const jpeg = Uint8Array.from([0xff, 0xd8, 0xff, 0xe0, 1, 2, 3, 0xff, 0xd9]);

test('camera frame: header fields and the JPEG bytes come back', () => {
  const f = encodeFrame({ kind: KIND_CAMERA, cameraIndex: 2, sequence: 77, simTime: 12.5, sceneVersion: 9 }, jpeg);
  const { header, jpeg: out } = decodeCameraFrame(f.buffer);
  assert.equal(header.camera, 'right_forearm');
  assert.equal(header.sequence, 77);
  assert.equal(header.simTime, 12.5);
  assert.equal(header.sceneVersion, 9);
  assert.deepEqual([...out], [...jpeg]);
});

test('cloud frame: points come back in metres within a millimetre, colours exact', () => {
  const objects = [
    { id: 3, origin: [0.6, -0.1, 0.75], points: [[0.61, -0.12, 0.76, 255, 0, 10], [0.58, -0.05, 0.8, 1, 2, 3]] },
    { id: 0, origin: [0.4, 0.2, 0.72], points: [] },
  ];
  const f = encodeFrame({ kind: KIND_CLOUDS, sequence: 4 }, encodeCloudPayload(objects));
  const { header, objects: out } = decodeCloudFrame(f);
  assert.equal(header.kind, KIND_CLOUDS);
  assert.equal(out.length, 2);
  assert.equal(out[0].id, 3);
  assert.equal(out[0].count, 2);
  const p = out[0].positions;
  for (const [i, want] of [0.61, -0.12, 0.76, 0.58, -0.05, 0.8].entries()) assert.ok(Math.abs(p[i] - want) < 0.0011, `coord ${i}: ${p[i]} vs ${want}`);
  assert.deepEqual([...out[0].colors], [255, 0, 10, 1, 2, 3]);
  assert.equal(out[1].count, 0);
});

test('decoders refuse corrupt frames naming the part', () => {
  const good = encodeFrame({ kind: KIND_CAMERA }, jpeg);
  const expectField = (buf, field) => assert.throws(() => decodeCameraFrame(buf), (e) => e instanceof FrameError && e.field === field);
  expectField(good.slice(0, 20), 'header');
  const badMagic = good.slice(); badMagic[0] = 0x58; expectField(badMagic, 'magic');
  const badVersion = good.slice(); badVersion[4] = 2; expectField(badVersion, 'version');
  const badKind = good.slice(); badKind[5] = 9; expectField(badKind, 'kind');
  const badCamera = good.slice(); badCamera[6] = 3; expectField(badCamera, 'camera');
  const longer = new Uint8Array(good.length + 1); longer.set(good); expectField(longer, 'payload_length');
  const notJpeg = encodeFrame({ kind: KIND_CAMERA }, Uint8Array.from([1, 2, 3])); expectField(notJpeg, 'jpeg');
  // a cloud frame is not a camera frame and vice versa
  const cloud = encodeFrame({ kind: KIND_CLOUDS }, encodeCloudPayload([]));
  expectField(cloud, 'kind');
  assert.throws(() => decodeCloudFrame(good), (e) => e.field === 'kind');
});

test('cloud decoder checks counts and trailing bytes', () => {
  const payload = encodeCloudPayload([{ id: 1, origin: [0, 0, 0], points: [[0, 0, 0, 1, 1, 1]] }]);
  const trailing = new Uint8Array(payload.length + 2); trailing.set(payload);
  assert.throws(() => decodeCloudFrame(encodeFrame({ kind: KIND_CLOUDS }, trailing)), (e) => e.field === 'trailing');
  const truncated = payload.slice(0, payload.length - 2);
  assert.throws(() => decodeCloudFrame(encodeFrame({ kind: KIND_CLOUDS }, truncated)), (e) => e.field === 'colors');
  const many = new Uint8Array(2); new DataView(many.buffer).setUint16(0, 300, true);
  assert.throws(() => decodeCloudFrame(encodeFrame({ kind: KIND_CLOUDS }, many)), (e) => e.field === 'object_count');
  const huge = payload.slice(); new DataView(huge.buffer).setUint32(4, 500000, true);
  assert.throws(() => decodeCloudFrame(encodeFrame({ kind: KIND_CLOUDS }, huge)), (e) => e.field === 'point_count');
  const cam = encodeFrame({ kind: KIND_CLOUDS, cameraIndex: 1 }, payload);
  assert.throws(() => decodeFrameHeader(cam), (e) => e.field === 'camera');
});
