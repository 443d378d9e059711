// The grasplab.v1 WebSocket client (docs/protocol.md): request ids, a
// heartbeat, automatic reconnection with backoff while `shouldReconnect()`
// says the slot is still on, and the close codes 4000 (session over) and
// 4001 (replaced by a newer connection of the same participant).
// Text frames are parsed and handed to onMessage; binary frames go to
// onBinary as ArrayBuffers (decoding happens in the frame worker).
// With `ackFrames` every camera and cloud frame is acknowledged on arrival
// (`frame_ack`, docs/protocol.md §1): the server adapts the stream's JPEG
// quality and frame rate to what arrives (docs/protocol.md "Stream adaptation").

export const CLOSE_SESSION_ENDED = 4000;
export const CLOSE_REPLACED = 4001;

// Backoff before reconnection attempt `n` (0-based): 0.5 s doubling, at most 5 s.
export function backoffMs(n) {
  return Math.min(5000, 500 * 2 ** Math.min(n, 4));
}

const CAMERA_NAMES = ['head', 'left_forearm', 'right_forearm'];

// The frame_ack fields of a binary frame: {camera, seq} of a camera frame,
// {kind: 'clouds', seq} of an object-cloud frame (both count against the
// server's acknowledgement window), or null for anything else (GLBF header:
// byte 5 kind, byte 6 camera, bytes 8..11 sequence LE).
export function frameAckOf(buffer) {
  if (!(buffer instanceof ArrayBuffer) || buffer.byteLength < 32) return null;
  const v = new DataView(buffer);
  const kind = v.getUint8(5);
  const seq = v.getUint32(8, true);
  if (seq === 0) return null;
  if (kind === 2) return v.getUint8(6) === 0 ? { kind: 'clouds', seq } : null;
  if (kind !== 1) return null;
  const camera = CAMERA_NAMES[v.getUint8(6)];
  return camera ? { camera, seq } : null;
}

export class LiveSocket {
  // url: ws URL; handlers: {onOpen, onMessage, onBinary, onStatus(status, detail)}
  // status: 'connecting' | 'open' | 'reconnecting' | 'ended' | 'replaced' | 'failed'
  constructor(url, handlers, { shouldReconnect = () => true, heartbeatMs = 10000, WebSocketImpl, ackFrames = false } = {}) {
    this.ackFrames = ackFrames;
    this.url = url;
    this.h = handlers;
    this.shouldReconnect = shouldReconnect;
    this.heartbeatMs = heartbeatMs;
    this.WS = WebSocketImpl || globalThis.WebSocket;
    this.nextId = 1;
    this.attempt = 0;
    this.ws = null;
    this.closedByUs = false;
    this.timer = null;
    this.heartbeat = null;
    this.sent = 0;
  }

  connect() {
    this.closedByUs = false;
    this.h.onStatus?.(this.attempt === 0 ? 'connecting' : 'reconnecting', { attempt: this.attempt });
    let ws;
    try {
      ws = new this.WS(this.url);
    } catch (e) {
      this.scheduleReconnect();
      return;
    }
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      this.h.onStatus?.('open', {});
      this.h.onOpen?.();
      clearInterval(this.heartbeat);
      this.heartbeat = setInterval(() => this.send('heartbeat', {}), this.heartbeatMs);
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === 'string') {
        let msg;
        try {
          msg = JSON.parse(ev.data);
        } catch {
          return;
        }
        this.h.onMessage?.(msg);
      } else {
        if (this.ackFrames) {
          const ack = frameAckOf(ev.data);
          if (ack) this.send('frame_ack', ack);
        }
        this.h.onBinary?.(ev.data);
      }
    };
    ws.onclose = (ev) => {
      clearInterval(this.heartbeat);
      if (this.ws !== ws) return;
      this.ws = null;
      if (this.closedByUs) return;
      if (ev.code === CLOSE_SESSION_ENDED) {
        this.h.onStatus?.('ended', { code: ev.code, reason: ev.reason });
        return;
      }
      if (ev.code === CLOSE_REPLACED) {
        this.h.onStatus?.('replaced', { code: ev.code, reason: ev.reason });
        return;
      }
      this.scheduleReconnect();
    };
    ws.onerror = () => {};
  }

  scheduleReconnect() {
    if (!this.shouldReconnect()) {
      this.h.onStatus?.('failed', {});
      return;
    }
    const delay = backoffMs(this.attempt++);
    this.h.onStatus?.('reconnecting', { attempt: this.attempt, delayMs: delay });
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.connect(), delay);
  }

  // Sends a command; returns its id (null when not connected).
  send(type, fields) {
    if (!this.ws || this.ws.readyState !== 1) return null;
    const id = this.nextId++;
    this.ws.send(JSON.stringify({ type, id, ...fields }));
    this.sent++;
    return id;
  }

  isOpen() {
    return !!this.ws && this.ws.readyState === 1;
  }

  close() {
    this.closedByUs = true;
    clearTimeout(this.timer);
    clearInterval(this.heartbeat);
    if (this.ws) this.ws.close(1000, 'bye');
    this.ws = null;
  }
}

// ws:// or wss:// URL of `path` on the page's own host.
export function wsUrl(path, loc = globalThis.location) {
  const proto = loc.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${proto}//${loc.host}${path}`;
}
