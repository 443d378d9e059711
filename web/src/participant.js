// The participant page (paper Fig. 3): enter the study, then drive the robot
// over the grasplab.v1 WebSocket. Camera frames are decoded in a worker
// (createImageBitmap) and drawn with transferFromImageBitmap, newest frame
// only; DOM text is written only when it changes.
import { get, post, setCsrf, ApiError } from './lib/api.js';
import { LiveSocket, wsUrl } from './lib/live_socket.js';
import { initialState, applyMessage, remainingAt, formatRemaining, instructions, taskText } from './lib/participant_state.js';
import { ControlScene, sectionBounds, TABLE } from './lib/scene3d.js';
import { projectRectangle, outlineInImage } from './lib/camera_overlay.js';
import { KIND_CLOUDS } from './lib/frames.js';
import { runScreening, showCompletionRedirect } from './lib/screening.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const studyId = Number(params.get('study_id'));

let state = initialState();
let socket = null;
let scene = null;
let camera = 'head';
let skewMs = 0;
let endedShown = false;

// counters the browser tests read (window.grasplab)
const stats = { cameraFrames: 0, cameraSeq: 0, cloudFrames: 0, cloudPoints: 0, decodeErrors: 0, decodeMs: 0, lastFrameAt: 0, messages: [], overlay: null, targetRetries: 0 };

function setText(el, text) {
  if (el.textContent !== text) el.textContent = text;
}
function show(el, visible) {
  if (el.hidden === visible) el.hidden = !visible;
}

// ---- camera frames: worker decode, latest-wins per stream ------------------------
// Camera frames and object-cloud frames have a decoder (worker) each, so a
// cloud being decoded never holds up the camera view (latency first). Each
// stream has at most `depth` frames in its worker and keeps its own newest
// waiting frame while those decode: a cloud frame never displaces a camera
// frame or the other way round (the server renders a camera only when the
// scene changed, and a dropped camera frame would leave the view black
// until something moved).
const cameraCanvas = $('camera');
const bitmapCtx = cameraCanvas.getContext('bitmaprenderer');
const decoders = {};
let frameSeq = 0;
for (const kind of ['camera', 'clouds']) {
  // camera: up to three frames in the worker at once, so the frame rate is
  // not bounded by one decode's round trip through both event loops (on a
  // busy machine the page's task queue alone held a decoded frame
  // 100-300 ms: 4.6 fps decoded of 8.7 received with one); clouds: one
  const d = { worker: new Worker(new URL('./frame_worker.js', import.meta.url), { type: 'module' }), depth: kind === 'camera' ? 3 : 1, inFlight: 0, waiting: null, postedAt: new Map(), shownSeq: 0 };
  d.worker.onmessage = (ev) => onDecoded(d, ev.data);
  decoders[kind] = d;
}

// ---- the placement target in the camera image ------------------------------------
// The highlighted section's outline, projected with the camera model the
// server sent for the camera shown (camera_model events), on a transparent
// canvas over the camera image (same 640x480 pixel grid).
const overlay = $('camera-overlay');
const overlayCtx = overlay.getContext('2d');
let overlayKey = '';

function drawOverlay() {
  const target = state.placementTarget;
  const model = state.cameraModels[camera];
  const key = target && model ? `${target.section}|${camera}|${JSON.stringify(model.pose)}|${model.fx}` : '';
  if (key === overlayKey) return;
  overlayKey = key;
  if (model && (overlay.width !== model.width || overlay.height !== model.height)) {
    overlay.width = model.width;
    overlay.height = model.height;
  }
  overlayCtx.clearRect(0, 0, overlay.width, overlay.height);
  stats.overlay = null;
  if (!key) return;
  const lines = projectRectangle(model, sectionBounds(target.section), TABLE.topZ);
  overlayCtx.lineJoin = 'round';
  for (const [width, color] of [[7, 'rgba(0, 0, 0, 0.55)'], [3.5, '#ffd400']]) {
    overlayCtx.lineWidth = width;
    overlayCtx.strokeStyle = color;
    for (const l of lines) {
      overlayCtx.beginPath();
      l.forEach((p, i) => (i ? overlayCtx.lineTo(p.u + 0.5, p.v + 0.5) : overlayCtx.moveTo(p.u + 0.5, p.v + 0.5)));
      overlayCtx.stroke();
    }
  }
  stats.overlay = { section: target.section, camera, lines: lines.length, points: lines.reduce((n, l) => n + l.length, 0), inImage: outlineInImage(lines, overlay.width, overlay.height) };
}

function onCameraFrame() {
  drawOverlay();
}

// byte 5 of the GLBF header is the kind (lib/frames.js)
function frameStream(buffer) {
  return buffer.byteLength > 5 && new Uint8Array(buffer, 5, 1)[0] === KIND_CLOUDS ? 'clouds' : 'camera';
}

function submitFrame(buffer) {
  const d = decoders[frameStream(buffer)];
  if (d.inFlight >= d.depth) {
    d.waiting = buffer; // latest wins within its own stream
    return;
  }
  d.inFlight++;
  d.postedAt.set(++frameSeq, performance.now());
  d.worker.postMessage({ seq: frameSeq, buffer }, [buffer]);
}

function onDecoded(d, m) {
  d.inFlight--;
  // post -> decoded time of this stream's frames (ms, smoothed), for the tests
  const ms = performance.now() - (d.postedAt.get(m.seq) ?? performance.now());
  d.postedAt.delete(m.seq);
  if (m.kind === 'camera') {
    stats.decodeMs = stats.decodeMs ? 0.8 * stats.decodeMs + 0.2 * ms : ms;
    // frames decode side by side: never show an older one after a newer
    if (m.header.camera === camera && m.seq > d.shownSeq) {
      d.shownSeq = m.seq;
      if (cameraCanvas.width !== m.bitmap.width) cameraCanvas.width = m.bitmap.width;
      if (cameraCanvas.height !== m.bitmap.height) cameraCanvas.height = m.bitmap.height;
      bitmapCtx.transferFromImageBitmap(m.bitmap);
      stats.cameraFrames++;
      stats.cameraSeq = m.header.sequence;
      stats.lastFrameAt = performance.now();
      onCameraFrame(m.header);
    } else {
      m.bitmap.close();
    }
  } else if (m.kind === 'clouds') {
    stats.cloudFrames++;
    stats.cloudPoints = m.objects.reduce((n, o) => n + o.count, 0);
    scene?.setClouds(m.objects);
  } else {
    stats.decodeErrors++;
  }
  if (d.waiting) {
    const b = d.waiting;
    d.waiting = null;
    submitFrame(b);
  }
}

// ---- rendering of the state ------------------------------------------------------
let lastFlips = 0;
let lastFeedbackSeq = 0;
let feedbackTimer = null;

function render() {
  const s = state;
  const scoring = s.feedback === 'score' || s.feedback === 'full';
  show($('score-box'), scoring);
  if (scoring) {
    setText($('score'), String(s.score));
    if (s.scoreFlips !== lastFlips) {
      lastFlips = s.scoreFlips;
      const el = $('score');
      el.classList.remove('flip');
      void el.offsetWidth; // restart the animation
      el.classList.add('flip');
      el.dataset.flips = String(s.scoreFlips);
    }
  }
  if (s.feedback === 'full' && s.feedbackSeq !== lastFeedbackSeq) {
    lastFeedbackSeq = s.feedbackSeq;
    const el = $('feedback');
    setText(el, s.feedbackText);
    el.className = `feedback visible ${s.feedbackKind}`;
    clearTimeout(feedbackTimer);
    feedbackTimer = setTimeout(() => (el.className = 'feedback'), 6000);
  }
  if (s.offTable && s.feedback === 'full') {
    setText($('feedback'), "You're holding an object off of the table edge");
    $('feedback').className = 'feedback visible off_table';
  }
  // task line
  setText($('task'), taskText(s));
  $('task').classList.toggle('slipped', !!s.slipped);
  drawOverlay();
  // label prompt
  const wantLabel = !!s.labelRequest && !s.ended;
  if (wantLabel && $('label-prompt').hidden) {
    show($('label-prompt'), true);
    $('label-input').value = '';
    setText($('label-error'), '');
    $('label-input').focus();
  } else if (!wantLabel) {
    show($('label-prompt'), false);
  }
  if (wantLabel) {
    setText($('label-note'), s.slipped ? 'It slipped out of the gripper, but the pickup counts: please still name it.' : '');
    show($('label-note'), !!s.slipped);
  }
  for (const arm of ['left', 'right']) {
    if (!s.reachable[arm]) {
      setText($('reach-msg'), `The ${arm} gripper target cannot be reached (shown red). Move it closer.`);
      break;
    }
    setText($('reach-msg'), '');
  }
  scene?.update(s);
  tick();
  if (s.ended) showEnd();
}

function tick() {
  // the clock text changes at most once a second; setText skips equal writes
  setText($('remaining'), formatRemaining(remainingAt(state, Date.now(), skewMs)));
}
setInterval(tick, 500);

function onMessage(msg) {
  stats.messages.push(msg.type);
  if (stats.messages.length > 500) stats.messages.splice(0, 250);
  if (msg.type === 'ack' && msg.op === 'heartbeat' && msg.server_time_ms) skewMs = msg.server_time_ms - Date.now();
  if (msg.type === 'error' && msg.op === 'label') setText($('label-error'), msg.message || 'Please try another name.');
  if (msg.type === 'ack' || msg.type === 'error') onTargetReply(msg);
  if (msg.type === 'stream') showConnection(msg);
  state = applyMessage(state, msg);
  if (msg.type === 'session_start') socket.send('select_camera', { camera, fps: 30, quality: 75 });
  render();
}

// ---- connection quality (the server's `stream` event, docs/protocol.md §3) -------------
const GRADE_TEXT = { good: 'Good connection', fair: 'Fair connection: the image is simplified to keep it smooth', poor: 'Poor connection: the view may lag' };
function showConnection(msg) {
  const box = $('conn-quality');
  if (!box || !GRADE_TEXT[msg.grade]) return;
  stats.stream = msg;
  box.hidden = false;
  box.dataset.grade = msg.grade;
  box.title = `${GRADE_TEXT[msg.grade]} (${msg.fps} frames/s, ${Math.round(msg.kbps)} kbit/s, image quality ${msg.quality})`;
  setText($('conn-fps'), `${Math.round(msg.fps)} fps`);
  setText($('conn-grade'), msg.grade);
}

// ---- end page ---------------------------------------------------------------------
async function showEnd() {
  if (endedShown) return;
  endedShown = true;
  socket?.close();
  const e = state.ended || {};
  show($('end'), true);
  show($('instructions'), false);
  show($('label-prompt'), false);
  setText($('end-reason'), e.reason === 'aborted' ? 'The researcher ended your session.' : ['slot_ended', 'finished', 'ended'].includes(e.reason) ? 'Your session is over.' : 'The session has ended.');
  setText($('end-pickups'), String(e.measures?.successful_pickups ?? state.pickups));
  if (e.completionCode) {
    setText($('end-code'), e.completionCode);
    show($('end-code-line'), true);
  }
  if (state.feedback !== 'none' && e.score != null) {
    setText($('end-score'), String(e.score));
    show($('end-score-line'), true);
    if (e.rank != null) {
      setText($('end-rank'), `#${e.rank} of ${e.participants ?? e.rank}`);
      show($('end-rank-line'), true);
    } else try {
      const lb = await get(`/api/studies/${studyId}/leaderboard?limit=100`);
      const me = lb.leaderboard.find((r) => r.you);
      setText($('end-rank'), me ? `#${me.rank} of ${lb.leaderboard.length}` : `not in the top ${lb.leaderboard.length}`);
      show($('end-rank-line'), true);
    } catch {
      /* the leaderboard is optional on the end page */
    }
  }
  // the code (when the live message had none) and the study's completion redirect
  try {
    const st = await get(`/api/me/session?study_id=${studyId}`);
    const code = st.completion_code || st.session?.completion_code;
    if (code && !e.completionCode) {
      setText($('end-code'), code);
      show($('end-code-line'), true);
    }
    showCompletionRedirect(st.completion_redirect);
  } catch {
    /* keep the page as it is */
  }
}

// gripper orientation presets (w-first quaternions, base_link): "down" turns
// the tool's approach axis x to -z (fingers still close along y)
const PRESETS = {
  down: { w: Math.SQRT1_2, x: 0, y: Math.SQRT1_2, z: 0 },
  forward: { w: 1, x: 0, y: 0, z: 0 },
};

// ---- controls -----------------------------------------------------------------------
// The latest target the participant gave each arm, and the id of the command
// that carried it. A target the server could not take (`busy`: its command
// queue was full; `rate_limited`) or that could not be sent (the socket was
// reconnecting) is sent again, so the gripper never stops short of a marker
// the participant let go of. Only the latest target is retried.
const wantedTarget = { left: null, right: null };
const targetIds = new Map(); // command id -> arm, for the retry decision
const retryTimers = { left: 0, right: 0 };
function sendTarget(arm, pose) {
  wantedTarget[arm] = { id: null, pose };
  const id = socket?.send('set_gripper_target', { arm, position: pose.position, orientation: pose.orientation, frame: 'base_link' });
  if (id == null) return retryTarget(arm, 500);
  wantedTarget[arm].id = id;
  targetIds.set(id, arm);
  if (targetIds.size > 256) targetIds.delete(targetIds.keys().next().value);
}
function retryTarget(arm, delayMs) {
  clearTimeout(retryTimers[arm]);
  retryTimers[arm] = setTimeout(() => {
    if (wantedTarget[arm] && state.sessionId != null) sendTarget(arm, wantedTarget[arm].pose);
  }, delayMs);
}
function onTargetReply(msg) {
  if (msg.op !== 'set_gripper_target' || !targetIds.has(msg.id)) return;
  const arm = targetIds.get(msg.id);
  targetIds.delete(msg.id);
  if (msg.type === 'error' && (msg.code === 'busy' || msg.code === 'rate_limited') && wantedTarget[arm]?.id === msg.id) {
    stats.targetRetries += 1;
    retryTarget(arm, msg.code === 'busy' ? 150 : 400);
  }
}
let lastTargetAt = { left: 0, right: 0 };
function onTarget(arm, pose, final) {
  const now = performance.now();
  if (!final && now - lastTargetAt[arm] < 100) return; // 10 Hz while dragging
  lastTargetAt[arm] = now;
  sendTarget(arm, pose);
}

function selectCamera(name) {
  camera = name;
  for (const b of document.querySelectorAll('[data-camera]')) b.setAttribute('aria-pressed', String(b.dataset.camera === name));
  socket?.send('select_camera', { camera: name, fps: 30, quality: 75 });
}

// Closing the instructions is remembered per session (a reload keeps them closed).
const instructionsKey = () => `grasplab.instructions-closed.${state.sessionId}`;
function setInstructions(visible) {
  show($('instructions'), visible);
  try {
    if (state.sessionId != null) {
      if (visible) sessionStorage.removeItem(instructionsKey());
      else sessionStorage.setItem(instructionsKey(), '1');
    }
  } catch {
    /* storage disabled: they open again on reload */
  }
  $('toggle-instructions').setAttribute('aria-expanded', String(visible));
  socket?.send('instructions', { visible });
  if (!visible) $('camera').focus();
  else $('close-instructions').focus();
}

function wireControls() {
  for (const b of document.querySelectorAll('[data-camera]')) b.addEventListener('click', () => selectCamera(b.dataset.camera));
  for (const b of document.querySelectorAll('[data-action]'))
    b.addEventListener('click', () => socket?.send('gripper', { arm: b.dataset.arm, action: b.dataset.action }));
  $('toggle-instructions').addEventListener('click', () => setInstructions($('instructions').hidden));
  $('close-instructions').addEventListener('click', () => setInstructions(false));
  $('label-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const text = $('label-input').value.trim();
    if (!text) {
      setText($('label-error'), 'Please type a name.');
      return;
    }
    socket?.send('label', { text });
  });
  for (const b of document.querySelectorAll('[data-preset]'))
    b.addEventListener('click', () => scene?.setMarkerOrientation(b.dataset.arm, PRESETS[b.dataset.preset]));
  $('scene').addEventListener('keydown', (ev) => {
    if (!scene) return;
    const arm = document.querySelector('input[name="key-arm"]:checked')?.value ?? 'right';
    const step = ev.shiftKey ? 0.05 : 0.01;
    const moves = { ArrowUp: [step, 0, 0], ArrowDown: [-step, 0, 0], ArrowLeft: [0, step, 0], ArrowRight: [0, -step, 0], PageUp: [0, 0, step], PageDown: [0, 0, -step] };
    if (moves[ev.key]) {
      ev.preventDefault();
      ev.stopPropagation();
      scene.nudge(arm, ...moves[ev.key]);
    } else if (ev.key === 'q' || ev.key === 'e') {
      ev.preventDefault();
      ev.stopPropagation();
      scene.yaw(arm, ((ev.key === 'q' ? 1 : -1) * Math.PI) / 12);
    } else if (ev.key === '1' || ev.key === '2') {
      document.querySelector(`input[name="key-arm"][value="${ev.key === '1' ? 'left' : 'right'}"]`).checked = true;
    }
  });
  document.addEventListener('keydown', (ev) => {
    const t = ev.target;
    if (t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA' || t.id === 'scene')) return;
    if (!$('instructions').hidden || !$('end').hidden) {
      if (ev.key === 'Escape' && !$('instructions').hidden) setInstructions(false);
      return;
    }
    const steps = { ArrowLeft: [1, 0], ArrowRight: [-1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] }[ev.key];
    if (steps) {
      ev.preventDefault();
      socket?.send('head', { pan_steps: steps[0], tilt_steps: steps[1] });
    }
  });
}

// ---- entering the study -------------------------------------------------------------
function banner(text, kind = 'warn') {
  const el = $('conn-banner');
  setText(el, text);
  el.className = `banner ${kind}`;
  show(el, !!text);
}

async function enter() {
  if (!Number.isInteger(studyId) || studyId <= 0) {
    showWait('This page needs a study link. Please open the link you were given.');
    return;
  }
  try {
    const me = await get('/api/auth/me');
    setCsrf(me.csrf_token);
  } catch (e) {
    showWait('You are not signed in. Please open the link you were given again.');
    return;
  }
  let screened = false;
  for (let i = 0; i < 720; ++i) {
    let st;
    try {
      st = await get(`/api/me/session?study_id=${studyId}`);
    } catch (e) {
      showWait(`The study cannot be opened (${e.message}).`);
      return;
    }
    if (st.state === 'ended') {
      state = { ...state, ended: { reason: 'ended', completionCode: st.completion_code ?? null, score: st.session?.score ?? null } };
      state.feedback = 'none';
      showEnd();
      return;
    }
    // screening once, before the session: browser check, consent (lib/screening.js)
    if (!screened) {
      screened = true;
      if (!(await runScreening(studyId, st, (r) => (stats.screening = r)))) return;
    }
    if (st.state === 'wait') {
      showWait(`Your slot starts in ${formatRemaining((st.seconds_until_start ?? 0) * 1000)}. This page opens it by itself.`);
      await new Promise((r) => setTimeout(r, 5000));
      continue;
    }
    if (st.state === 'none') {
      // no booking: the walk-in queue hands over the next free environment
      if (!(await waitInQueue())) return;
    }
    break;
  }
  let entered;
  try {
    entered = await post(`/api/studies/${studyId}/enter`, {});
  } catch (e) {
    if (e instanceof ApiError && e.code === 'outside_slot') showWait('Your slot has not started yet, or it is over.');
    else showWait(`The lab cannot be entered right now (${e.message}). Please try again in a minute.`);
    return;
  }
  show($('wait'), false);
  state = { ...state, feedback: entered.condition?.feedback ?? state.feedback, sessionId: entered.session?.id ?? null };
  if (entered.seconds_remaining != null) {
    state.remainingMs = entered.seconds_remaining * 1000;
    state.remainingAtMs = Date.now();
  }
  $('instructions-text').replaceChildren(
    ...instructions(state.feedback).map((t) => {
      const p = document.createElement('p');
      p.textContent = t;
      return p;
    }),
  );
  let closedBefore = false;
  try {
    closedBefore = state.sessionId != null && sessionStorage.getItem(instructionsKey()) === '1';
  } catch {
    /* storage disabled */
  }
  show($('instructions'), !closedBefore);
  $('toggle-instructions').setAttribute('aria-expanded', String(!closedBefore));
  if (closedBefore) $('camera').focus();
  else $('close-instructions').focus();
  scene = new ControlScene($('scene'), { onTarget });
  render();
  connect();
}

// Joins the study's walk-in queue (or finds this tab's earlier entry) and
// polls it until an environment is assigned. False when that failed.
async function waitInQueue() {
  const key = `grasplab.queue.${studyId}`;
  let entryId = Number(sessionStorage.getItem(key)) || null;
  try {
    const q = await post(`/api/studies/${studyId}/queue`, {});
    entryId = q.queue.entry_id;
    sessionStorage.setItem(key, String(entryId));
  } catch (e) {
    if (!(e instanceof ApiError && e.status === 409 && entryId)) {
      showWait(`The lab cannot be entered right now (${e.message}).`);
      return false;
    }
  }
  for (let i = 0; i < 3600; ++i) {
    let q;
    try {
      q = (await get(`/api/queue/${entryId}`)).queue;
    } catch (e) {
      showWait(`Your place in the queue was lost (${e.message}). Please reload the page.`);
      sessionStorage.removeItem(key);
      return false;
    }
    if (q.status === 'assigned') {
      sessionStorage.removeItem(key);
      return true;
    }
    if (q.status !== 'waiting') {
      showWait('You left the queue. Reload the page to join it again.');
      sessionStorage.removeItem(key);
      return false;
    }
    showWait(`The robot is busy with another participant. You are number ${q.position} in the queue (about ${formatRemaining((q.estimated_wait_s ?? 0) * 1000)} to wait). This page starts by itself.`);
    await new Promise((r) => setTimeout(r, 2000));
  }
  return false;
}

function showWait(text) {
  setText($('wait-text'), text);
  show($('wait'), true);
  show($('instructions'), false);
}

function connect() {
  socket = new LiveSocket(
    wsUrl('/ws'),
    {
      onMessage,
      onBinary: submitFrame,
      // the camera subscription is per connection: renew it on every (re)connection
      onOpen: () => socket.send('select_camera', { camera, fps: 30, quality: 75 }),
      onStatus: (status, d) => {
        if (status === 'open') banner('');
        else if (status === 'reconnecting') banner(`The connection to the robot was lost. Reconnecting${d.attempt ? ` (attempt ${d.attempt})` : ''}…`);
        else if (status === 'replaced') banner('This session was opened in another window or tab. Close this one.', 'error');
        else if (status === 'ended') {
          banner('');
          if (!state.ended) state = applyMessage(state, { type: 'session_end', reason: 'ended' });
          render();
        } else if (status === 'failed') {
          banner('The connection to the robot was lost.', 'error');
          if (!state.ended) {
            state = applyMessage(state, { type: 'session_end', reason: 'ended' });
            render();
          }
        }
      },
    },
    { shouldReconnect: () => !state.ended && (remainingAt(state, Date.now(), skewMs) ?? 1) > 0, ackFrames: true },
  );
  socket.connect();
}

window.grasplab = {
  stats,
  get state() {
    return state;
  },
  get socket() {
    return socket;
  },
  get scene() {
    return scene;
  },
  // test hook: hand binary frames to the page exactly as the socket does,
  // all in one task (a burst, as after a queue hand-off)
  receiveFrames(buffers) {
    for (const b of buffers) submitFrame(b);
  },
  // test hook: break the connection (as a network drop would)
  dropConnection() {
    socket?.ws?.close(4999, 'test drop');
  },
};

wireControls();
enter();
