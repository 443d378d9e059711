// Decodes binary frames off the main thread: camera JPEGs become
// ImageBitmaps, cloud frames become typed arrays; both are transferred (no
// copy) back to the page. The page runs one worker per stream (camera,
// clouds), posts at most a few frames at once (decodes overlap; each reply
// carries the page's post number) and keeps only the newest pending frame
// of each stream (latest-wins, like the server).
import { decodeFrameHeader, decodeCameraFrame, decodeCloudFrame, KIND_CAMERA } from './lib/frames.js';

self.onmessage = async (ev) => {
  const { seq, buffer } = ev.data;
  try {
    const header = decodeFrameHeader(buffer);
    if (header.kind === KIND_CAMERA) {
      const { jpeg } = decodeCameraFrame(buffer);
      const bitmap = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
      self.postMessage({ seq, kind: 'camera', header, bitmap }, [bitmap]);
    } else {
      const { objects } = decodeCloudFrame(buffer);
      const transfer = [];
      for (const o of objects) transfer.push(o.positions.buffer, o.colors.buffer);
      self.postMessage({ seq, kind: 'clouds', header, objects }, transfer);
    }
  } catch (e) {
    self.postMessage({ seq, kind: 'error', message: String(e && e.message ? e.message : e) });
  }
};
