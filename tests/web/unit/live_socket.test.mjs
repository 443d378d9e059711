// LiveSocket's frame acknowledgements (docs/protocol.md §1 frame_ack): which
// binary frames are acknowledged and with what, and that a socket with
// ackFrames sends one frame_ack per camera and cloud frame (a fake WebSocket class).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { LiveSocket, frameAckOf } from '../../../web/src/lib/live_socket.js';

function frame(kind, camera, seq, payload = 3) {
  const b = new ArrayBuffer(32 + payload);
  const v = new DataView(b);
  [0x47, 0x4c, 0x42, 0x46].forEach((c, i) => v.setUint8(i, c));
  v.setUint8(4, 1);
  v.setUint8(5, kind);
  v.setUint8(6, camera);
  v.setUint32(8, seq, true);
  v.setUint32(28, payload, true);
  return b;
}

test('frameAckOf reads camera and sequence of camera frames, the sequence of cloud frames', () => {
  assert.deepEqual(frameAckOf(frame(1, 0, 7)), { camera: 'head', seq: 7 });
  assert.deepEqual(frameAckOf(frame(1, 2, 4294967295)), { camera: 'right_forearm', seq: 4294967295 });
  // clouds count against the same window: acknowledged by kind
  assert.deepEqual(frameAckOf(frame(2, 0, 7)), { kind: 'clouds', seq: 7 });
  assert.equal(frameAckOf(frame(2, 1, 7)), null); // clouds come from the head camera only
  assert.equal(frameAckOf(frame(2, 0, 0)), null);
  assert.equal(frameAckOf(frame(3, 0, 7)), null); // unknown kind
  assert.equal(frameAckOf(frame(1, 9, 7)), null); // unknown camera
  assert.equal(frameAckOf(frame(1, 0, 0)), null); // sequences start at 1
  assert.equal(frameAckOf(new ArrayBuffer(10)), null);
  assert.equal(frameAckOf('text'), null);
});

test('a socket with ackFrames acknowledges each camera and cloud frame on arrival', () => {
  const sent = [];
  class FakeWs {
    constructor() {
      this.readyState = 1;
      FakeWs.last = this;
    }
    send(t) {
      sent.push(JSON.parse(t));
    }
    close() {}
  }
  const got = [];
  const s = new LiveSocket('ws://x/ws', { onBinary: (b) => got.push(b) }, { WebSocketImpl: FakeWs, ackFrames: true, heartbeatMs: 1e9 });
  s.connect();
  FakeWs.last.onmessage({ data: frame(1, 1, 5) });
  FakeWs.last.onmessage({ data: frame(2, 0, 6) });
  assert.equal(got.length, 2);
  assert.equal(sent.length, 2);
  assert.equal(sent[0].type, 'frame_ack');
  assert.equal(sent[0].camera, 'left_forearm');
  assert.equal(sent[0].seq, 5);
  assert.ok(Number.isInteger(sent[0].id));
  assert.deepEqual({ type: sent[1].type, kind: sent[1].kind, seq: sent[1].seq, camera: sent[1].camera }, { type: 'frame_ack', kind: 'clouds', seq: 6, camera: undefined });
  s.close();
  const plain = new LiveSocket('ws://x/ws', { onBinary: () => {} }, { WebSocketImpl: FakeWs, heartbeatMs: 1e9 });
  plain.connect();
  FakeWs.last.onmessage({ data: frame(1, 0, 1) });
  assert.equal(sent.length, 2); // without ackFrames nothing is sent
  plain.close();
});
