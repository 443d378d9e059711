// A throttling TCP proxy on 127.0.0.1 (browser tests and bench/live's slow
// link benchmark): every connection to it is forwarded to `target` with a
// bottleneck in each direction — a byte rate (token bucket, bytes/s), a
// one-way delay (half the round trip) and a bounded queue like a router's
// (`queueBytes`): while it is full the proxy stops reading, so TCP's flow
// control pushes back to the sender exactly as a slow home link does.
// Counts the bytes it delivered downstream (server -> client).
import net from 'node:net';

class Pipe {
  constructor(src, dst, rate, delayMs, queueBytes, onBytes) {
    Object.assign(this, { src, dst, rate, delayMs, queueBytes, onBytes });
    this.queue = []; // {buf, readyAt}
    this.queued = 0;
    this.tokens = 0;
    this.last = performance.now();
    src.on('data', (buf) => {
      this.queue.push({ buf, readyAt: performance.now() + this.delayMs });
      this.queued += buf.length;
      if (this.queued > this.queueBytes) src.pause();
    });
  }
  pump(now) {
    this.tokens = Math.min(this.tokens + ((now - this.last) / 1000) * this.rate, Math.max(16384, this.rate / 50));
    this.last = now;
    while (this.queue.length && this.queue[0].readyAt <= now && this.tokens >= 1) {
      const head = this.queue[0];
      const n = Math.min(head.buf.length, Math.floor(this.tokens));
      const part = head.buf.subarray(0, n);
      if (n === head.buf.length) this.queue.shift();
      else head.buf = head.buf.subarray(n);
      this.tokens -= n;
      this.queued -= n;
      this.onBytes?.(n);
      if (!this.dst.destroyed) this.dst.write(part);
    }
    if (!this.queue.length) this.tokens = Math.min(this.tokens, this.rate / 100); // no saving up while idle
    if (this.queued < this.queueBytes / 2 && this.src.isPaused()) this.src.resume();
  }
}

// downBps / upBps: bytes per second; rttMs: round trip added (split evenly).
export async function startThrottleProxy({ targetPort, downBps, upBps = downBps, rttMs = 0, queueBytes = 64 * 1024 }) {
  const pipes = new Set();
  const stats = { downBytes: 0, connections: 0 };
  const settings = { downBps, upBps, rttMs };
  const server = net.createServer((client) => {
    stats.connections++;
    const upstream = net.connect(targetPort, '127.0.0.1');
    client.setNoDelay(true);
    upstream.setNoDelay(true);
    const down = new Pipe(upstream, client, settings.downBps, settings.rttMs / 2, queueBytes, (n) => (stats.downBytes += n));
    const up = new Pipe(client, upstream, settings.upBps, settings.rttMs / 2, queueBytes, null);
    pipes.add(down);
    pipes.add(up);
    const end = () => {
      pipes.delete(down);
      pipes.delete(up);
      client.destroy();
      upstream.destroy();
    };
    client.on('error', end).on('close', end);
    upstream.on('error', end).on('close', end);
  });
  const timer = setInterval(() => {
    const now = performance.now();
    for (const p of pipes) p.pump(now);
  }, 2);
  await new Promise((r) => server.listen(0, '127.0.0.1', r));
  const port = server.address().port;
  return {
    port,
    base: `http://127.0.0.1:${port}`,
    stats,
    async close() {
      clearInterval(timer);
      for (const p of pipes) {
        p.src.destroy();
        p.dst.destroy();
      }
      await new Promise((r) => server.close(r));
    },
  };
}
