// The researcher pages: one page with hash routes. Every action is a call of
// the JSON API (docs/api.md); live views are spectator WebSockets
// (/ws?watch=<session id>, read-only).
import { api, get, post, patch, del, setCsrf, csrf, getBinary, ApiError } from './lib/api.js';
import { decodeFrameHeader, decodeCameraFrame, decodeCloudFrame, KIND_CAMERA } from './lib/frames.js';
import { LiveSocket, wsUrl } from './lib/live_socket.js';
import { initialState, applyMessage } from './lib/participant_state.js';
import { boxPlotSvg, measuresByCondition } from './lib/box_plot.js';
import { ControlScene, CloudViewer } from './lib/scene3d.js';

// The page's <main>. Every navigation swaps in a fresh element and each page
// function keeps the one it started with, so a page still loading (or
// re-rendering after an answer) when the researcher moves on writes into a
// detached element, never over the page that replaced it.
let currentMain = document.getElementById('main');
const nav = document.getElementById('nav');
let me = null;
let cleanups = [];

// ---- DOM helpers ------------------------------------------------------------------
function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v == null || v === false) continue;
    if (k.startsWith('on')) el.addEventListener(k.slice(2), v);
    else if (k === 'class') el.className = v;
    else if (k === 'html') el.innerHTML = v;
    else el.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) if (c != null && c !== false) el.append(c instanceof Node ? c : String(c));
  return el;
}
const fmtTime = (ms) => (ms == null ? '—' : new Date(ms).toLocaleString());
const errorText = (e) => (e instanceof ApiError ? `${e.message}${e.field ? ` (${e.field})` : ''}` : String(e));
function flash(text, kind = 'ok') {
  const el = document.getElementById('flash');
  el.textContent = text;
  el.className = `flash ${kind}`;
  el.hidden = !text;
}
function table(headers, rows, attrs = {}) {
  // wide tables scroll inside their box, never the page
  return h('div', { class: 'scroll-x' }, h('table', attrs, h('thead', {}, h('tr', {}, headers.map((x) => h('th', { scope: 'col' }, x)))), h('tbody', {}, rows)));
}
function field(label, input) {
  const id = input.id || `f-${Math.random().toString(36).slice(2, 8)}`;
  input.id = id;
  return h('div', { class: 'field' }, h('label', { for: id }, label), input);
}
function onCleanup(f) {
  cleanups.push(f);
}

// ---- routing ----------------------------------------------------------------------------
const routes = [
  [/^#?\/?$/, dashboard],
  [/^#\/login$/, loginPage],
  [/^#\/studies$/, studiesPage],
  [/^#\/studies\/(\d+)$/, studyPage],
  [/^#\/environments$/, environmentsPage],
  [/^#\/objects$/, objectsPage],
  [/^#\/live\/(\d+)$/, livePage],
  [/^#\/events\/(\d+)$/, eventsPage],
  [/^#\/demos$/, demosPage],
  [/^#\/demos\/(\d+)$/, demoPage],
  [/^#\/runs$/, runsPage],
  [/^#\/runs\/(\d+)$/, runPage],
  [/^#\/merge$/, mergePage],
];

async function route() {
  for (const f of cleanups) f();
  cleanups = [];
  const main = currentMain.cloneNode(false);
  currentMain.replaceWith(main);
  currentMain = main;
  flash('');
  const hash = location.hash.split('?')[0] || '#/';
  if (!me && hash !== '#/login') {
    try {
      const r = await get('/api/auth/me');
      me = r.user;
      setCsrf(r.csrf_token);
    } catch {
      location.hash = '#/login';
      return;
    }
  }
  renderNav();
  for (const [re, page] of routes) {
    const m = hash.match(re);
    if (m) {
      main.replaceChildren(h('p', { class: 'muted' }, 'Loading…'));
      try {
        await page(...m.slice(1).map(Number));
      } catch (e) {
        if (e instanceof ApiError && e.status === 401) {
          me = null;
          location.hash = '#/login';
          return;
        }
        main.replaceChildren(h('p', { class: 'error', role: 'alert' }, `Could not load this page: ${errorText(e)}`));
      }
      document.title = `grasplab — ${main.querySelector('h2')?.textContent ?? 'researcher'}`;
      return;
    }
  }
  main.replaceChildren(h('h2', {}, 'Not found'));
}

function renderNav() {
  const links = [
    ['#/', 'Dashboard'], ['#/studies', 'Studies'], ['#/environments', 'Environments'], ['#/objects', 'Objects'], ['#/demos', 'Demonstrations'],
    ['#/runs', 'Learning runs'], ['#/merge', 'Merge labels'],
  ];
  nav.replaceChildren(
    ...(me ? links.map(([href, t]) => h('a', { href, 'aria-current': location.hash === href ? 'page' : null }, t)) : []),
    me ? h('span', { class: 'who' }, `${me.username} (${me.role})`) : null,
    me ? h('button', { type: 'button', onclick: logout }, 'Sign out') : null,
  );
}

async function logout() {
  try {
    await post('/api/auth/logout', {});
  } catch {
    /* signed out either way */
  }
  me = null;
  location.hash = '#/login';
}

// ---- login ---------------------------------------------------------------------------------
async function loginPage() {
  const main = currentMain;
  const user = h('input', { name: 'username', autocomplete: 'username', required: true });
  const pass = h('input', { name: 'password', type: 'password', autocomplete: 'current-password', required: true });
  const err = h('p', { class: 'error', role: 'alert' });
  const form = h('form', { class: 'card narrow', id: 'login-form' }, h('h2', {}, 'Researcher sign-in'), field('User name or email', user), field('Password', pass), err, h('button', { type: 'submit', class: 'primary' }, 'Sign in'));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    err.textContent = '';
    try {
      const r = await post('/api/auth/login', { username: user.value, password: pass.value });
      if (r.user.role === 'participant') {
        err.textContent = 'This account is a participant account; researcher pages need a researcher account.';
        return;
      }
      me = r.user;
      location.hash = '#/';
    } catch (e) {
      err.textContent = e.status === 429 ? 'Too many failed sign-ins; try again later.' : e.status === 401 ? 'Wrong user name or password.' : errorText(e);
    }
  });
  main.replaceChildren(form);
  user.focus();
}

// ---- dashboard: live sessions with thumbnails, the queue ------------------------------------
function spectate(sessionId, { onFrame, onMessage, fps = 2, camera = 'head', quality = 50 }) {
  let busy = false;
  const sock = new LiveSocket(wsUrl(`/ws?watch=${sessionId}`), {
    onOpen: () => sock.send('select_camera', { camera, fps, quality }),
    onMessage: (m) => onMessage?.(m),
    onBinary: async (buf) => {
      try {
        const hdr = decodeFrameHeader(buf);
        if (hdr.kind === KIND_CAMERA) {
          if (busy) return; // latest-wins: skip while one decodes
          busy = true;
          const { jpeg } = decodeCameraFrame(buf);
          const bmp = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
          busy = false;
          onFrame?.(bmp, hdr);
        } else {
          onMessage?.({ type: '__clouds', objects: decodeCloudFrame(buf).objects });
        }
      } catch {
        busy = false;
      }
    },
  }, { shouldReconnect: () => false });
  sock.connect();
  return sock;
}

// The participant's delivered stream (the server's `stream` event, once a second).
function streamText(m) {
  const kbps = m.kbps >= 1000 ? `${(m.kbps / 1000).toFixed(1)} Mbit/s` : `${Math.round(m.kbps)} kbit/s`;
  return `${m.fps} fps · ${kbps} · quality ${m.quality} · ${m.grade}`;
}

function drawBitmap(canvas, bmp) {
  if (canvas.width !== bmp.width) canvas.width = bmp.width;
  if (canvas.height !== bmp.height) canvas.height = bmp.height;
  canvas.getContext('2d').drawImage(bmp, 0, 0);
  bmp.close();
  canvas.dataset.frames = String(Number(canvas.dataset.frames || 0) + 1);
}

async function dashboard() {
  const main = currentMain;
  const [envs, studies] = await Promise.all([get('/api/environments'), get('/api/studies')]);
  const live = envs.environments.filter((e) => e.busy && e.session_id);
  const cards = live.map((e) => {
    const c = h('canvas', { class: 'thumb', width: 320, height: 240, 'aria-label': `live camera of session ${e.session_id}` });
    const figures = h('span', { class: 'stream-figures', 'data-stream': '' }, 'stream: —');
    const sock = spectate(e.session_id, {
      onFrame: (b) => drawBitmap(c, b),
      fps: 2,
      onMessage: (m) => {
        if (m.type !== 'stream') return;
        figures.textContent = streamText(m);
        figures.dataset.stream = JSON.stringify({ fps: m.fps, kbps: m.kbps, quality: m.quality, grade: m.grade });
      },
    });
    onCleanup(() => sock.close());
    return h('figure', { class: 'live-card', 'data-session': e.session_id }, c, h('figcaption', {}, `${e.name}: session ${e.session_id} `, h('a', { href: `#/live/${e.session_id}` }, 'watch'), ' · ', h('a', { href: `#/events/${e.session_id}` }, 'events'), h('br'), figures));
  });
  const queues = [];
  for (const s of studies.studies.filter((x) => x.status === 'active')) {
    try {
      const q = await get(`/api/studies/${s.id}/queue`);
      queues.push(h('li', {}, `${s.name}: ${q.waiting.length} waiting, ${q.environments_free} of ${q.environments} environments free`));
    } catch {
      /* a study without queue access is skipped */
    }
  }
  main.replaceChildren(
    h('h2', {}, 'Dashboard'),
    h('section', {}, h('h3', {}, `Live sessions (${live.length})`), live.length ? h('div', { class: 'live-grid' }, cards) : h('p', { class: 'muted' }, 'No participant is in the lab right now.')),
    h('section', {}, h('h3', {}, 'Walk-in queue'), queues.length ? h('ul', {}, queues) : h('p', { class: 'muted' }, 'No active study.')),
    h('section', {}, h('h3', {}, 'Environments'), table(['id', 'name', 'object set', 'seed', 'busy'], envs.environments.map((e) => h('tr', {}, h('td', {}, e.id), h('td', {}, e.name), h('td', {}, e.object_set), h('td', {}, e.seed), h('td', {}, e.busy ? `session ${e.session_id ?? ''}` : 'free'))))),
  );
  const t = setTimeout(() => location.hash === '#/' && route(), 15000);
  onCleanup(() => clearTimeout(t));
}

// ---- studies ----------------------------------------------------------------------------------
async function studiesPage() {
  const main = currentMain;
  const list = await get('/api/studies');
  const name = h('input', { name: 'name', required: true, maxlength: 200 });
  const desc = h('textarea', { name: 'description', rows: 2, maxlength: 20000 });
  const len = h('input', { name: 'session_length_s', type: 'number', min: 60, max: 86400, value: 1200 });
  const anon = h('input', { name: 'anonymous_allowed', type: 'checkbox', checked: true });
  const active = h('input', { name: 'active', type: 'checkbox', checked: true });
  const conds = h('input', { name: 'default_conditions', type: 'checkbox', checked: true });
  const form = h('form', { class: 'card', id: 'new-study' }, h('h3', {}, 'New study'), field('Name', name), field('Description', desc), field('Session length (s)', len),
    h('label', { class: 'check' }, anon, ' one-time anonymous links allowed'), h('label', { class: 'check' }, active, ' active'),
    h('label', { class: 'check' }, conds, ' the three paper conditions (none / score / full)'), h('button', { type: 'submit', class: 'primary' }, 'Create study'));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      const r = await post('/api/studies', { name: name.value, description: desc.value, session_length_s: Number(len.value), anonymous_allowed: anon.checked, repeatable: true, status: active.checked ? 'active' : 'draft', default_conditions: conds.checked });
      location.hash = `#/studies/${r.study.id}`;
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  main.replaceChildren(
    h('h2', {}, 'Studies'),
    table(['id', 'name', 'status', 'session', 'conditions'], list.studies.map((s) => h('tr', {}, h('td', {}, s.id), h('td', {}, h('a', { href: `#/studies/${s.id}` }, s.name)), h('td', {}, s.status), h('td', {}, `${s.session_length_s} s`), h('td', {}, (s.conditions || []).length || '')))),
    form,
  );
}

function calendar(slots, days = 7) {
  // a week grid from the first slot's day (or today): one column per day
  const start = new Date(slots.length ? slots[0].start_ms : Date.now());
  start.setHours(0, 0, 0, 0);
  const cols = [];
  for (let d = 0; d < days; ++d) {
    const day0 = start.getTime() + d * 86400000;
    const mine = slots.filter((s) => s.start_ms >= day0 && s.start_ms < day0 + 86400000);
    cols.push(h('div', { class: 'cal-day' }, h('div', { class: 'cal-head' }, new Date(day0).toLocaleDateString(undefined, { weekday: 'short', month: 'short', day: 'numeric' })),
      mine.map((s) => h('div', { class: `cal-slot ${s.booked >= s.capacity ? 'full' : ''}`, title: `slot ${s.id}` },
        `${new Date(s.start_ms).toLocaleTimeString([], { hour: '2-digit', minute: '2-digit' })}–${new Date(s.end_ms).toLocaleTimeString([], { hour: '2-digit', minute: '2-digit' })}`,
        h('span', { class: 'cal-cap' }, ` ${s.booked ?? 0}/${s.capacity}`)))));
  }
  return h('div', { class: 'calendar', role: 'grid', 'aria-label': 'slot calendar' }, cols);
}

// Ends a participant's live session (status aborted; the participant's page
// says the researcher ended it) after a confirmation.
function endSessionButton(sessionId, after) {
  return h('button', {
    type: 'button', class: 'end-session', 'data-session': sessionId,
    onclick: async () => {
      if (!window.confirm(`End session ${sessionId} now? The participant is shown their end page and completion code.`)) return;
      try {
        await post(`/api/sessions/${sessionId}/end`, {});
        flash(`Session ${sessionId} was ended.`);
        after?.();
      } catch (e) {
        flash(errorText(e), 'error');
      }
    },
  }, 'End session');
}

async function studyPage(id) {
  const main = currentMain;
  const [{ study }, slots, links, sessions, assignments, participants] = await Promise.all([
    get(`/api/studies/${id}`), get(`/api/studies/${id}/slots`), get(`/api/studies/${id}/links`), get(`/api/studies/${id}/sessions?limit=1000`), get(`/api/studies/${id}/assignments`), get(`/api/studies/${id}/participants`),
  ]);
  const conditions = study.conditions || [];
  const condName = (cid) => conditions.find((c) => c.id === cid)?.name ?? cid;
  const reload = () => main.isConnected && studyPage(id).catch((e) => flash(errorText(e), 'error'));

  // status
  const status = h('select', { name: 'status' }, ['draft', 'active', 'closed'].map((s) => h('option', { value: s, selected: s === study.status }, s)));
  status.addEventListener('change', async () => {
    try {
      await patch(`/api/studies/${id}`, { status: status.value });
      flash(`Study is now ${status.value}.`);
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });

  // conditions
  const cname = h('input', { name: 'condition_name', required: true, maxlength: 200 });
  const cfb = h('select', { name: 'feedback' }, ['none', 'score', 'full'].map((f) => h('option', { value: f }, f)));
  const cform = h('form', { class: 'inline', id: 'new-condition' }, field('Condition name', cname), field('Feedback', cfb), h('button', { type: 'submit' }, 'Add condition'));
  cform.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      await post(`/api/studies/${id}/conditions`, { name: cname.value, feedback: cfb.value });
      reload();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  const counts = Object.fromEntries(assignments.assignments.map((a) => [a.condition_id, a.participants]));

  // slots
  const now = new Date(Date.now() + 3600000);
  now.setMinutes(0, 0, 0);
  const local = new Date(now.getTime() - now.getTimezoneOffset() * 60000).toISOString().slice(0, 16);
  const sstart = h('input', { name: 'start', type: 'datetime-local', value: local, required: true });
  const sdur = h('input', { name: 'duration_min', type: 'number', min: 1, max: 1440, value: 20 });
  const scount = h('input', { name: 'count', type: 'number', min: 1, max: 500, value: 6 });
  const sint = h('input', { name: 'interval_min', type: 'number', min: 1, max: 10080, value: 30 });
  const scap = h('input', { name: 'capacity', type: 'number', min: 1, max: 100, value: 1 });
  const sform = h('form', { class: 'inline', id: 'new-slots' }, field('First slot starts', sstart), field('Length (min)', sdur), field('Count', scount), field('Every (min)', sint), field('Capacity', scap), h('button', { type: 'submit' }, 'Create slots'));
  sform.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      const count = Number(scount.value);
      const body = { start_ms: new Date(sstart.value).getTime(), duration_s: Number(sdur.value) * 60, count, capacity: Number(scap.value) };
      if (count > 1) body.interval_s = Number(sint.value) * 60;
      const r = await post(`/api/studies/${id}/slots`, body);
      flash(`${r.slots.length} slots created.`);
      reload();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });

  // links
  const lcount = h('input', { name: 'link_count', type: 'number', min: 1, max: 1000, value: 5 });
  const newLinks = h('ul', { id: 'new-links', class: 'links' });
  const lform = h('form', { class: 'inline', id: 'new-links-form' }, field('How many links', lcount), h('button', { type: 'submit' }, 'Generate links'));
  lform.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      const r = await post(`/api/studies/${id}/links`, { count: Number(lcount.value) });
      newLinks.replaceChildren(h('li', { class: 'muted' }, 'Copy these now: a link is shown only once.'), ...r.links.map((l) => h('li', {}, h('code', { class: 'link-url' }, `${location.origin}${l.path}`))));
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });

  const crowd = crowdSection(study, reload);
  const streamLimits = streamSection(study, reload);
  const pidOf = (s) => (s.platform_pid ? `${s.platform_pid}${s.platform_session_id ? ` / ${s.platform_session_id}` : ''}` : '');

  // measures (paper Fig. 9)
  const m = measuresByCondition(sessions.sessions, conditions);
  const plots = h('div', { class: 'plots', id: 'measures' },
    h('figure', { html: boxPlotSvg(m.pickups, { title: 'Successful pickups per participant', yLabel: 'pickups' }) }),
    h('figure', { html: boxPlotSvg(m.placementRate, { title: 'Correct placement rate', yLabel: 'rate' }) }));

  const exports = h('div', { class: 'downloads' },
    h('a', { class: 'button', href: `/api/studies/${id}/export`, download: `study_${id}.tar.gz`, id: 'export-study' }, 'Whole study (.tar.gz)'),
    h('a', { class: 'button', href: `/api/studies/${id}/events.csv`, download: true }, 'Event log (CSV)'),
    h('a', { class: 'button', href: `/api/studies/${id}/metrics.csv`, download: true }, 'Participant measures (CSV)'));

  main.replaceChildren(
    h('h2', {}, study.name),
    h('p', {}, study.description || ''),
    h('p', {}, h('label', {}, 'Status ', status), ` · session length ${study.session_length_s} s · anonymous links ${study.anonymous_allowed ? 'allowed' : 'off'}`),
    h('section', {}, h('h3', {}, 'Conditions'), table(['id', 'name', 'feedback', 'participants'], conditions.map((c) => h('tr', {}, h('td', {}, c.id), h('td', {}, c.name), h('td', {}, c.feedback), h('td', {}, counts[c.id] ?? 0))), { id: 'conditions' }), cform),
    h('section', {}, h('h3', {}, 'Slots'), h('div', { class: 'scroll-x' }, calendar(slots.slots)), sform),
    crowd,
    streamLimits,
    h('section', {}, h('h3', {}, 'Participant links'), lform, newLinks,
      table(['link', 'created', 'expires', 'used', 'participant', 'completion code'], links.links.map((l) => h('tr', {}, h('td', {}, l.link_id), h('td', {}, fmtTime(l.created_at_ms)), h('td', {}, fmtTime(l.expires_at_ms)), h('td', {}, fmtTime(l.used_at_ms)), h('td', {}, l.user_id ?? ''), h('td', {}, l.completion_code ?? ''))))),
    h('section', {}, h('h3', {}, 'Participants and sessions'),
      table(['session', 'participant', 'platform id / session', 'condition', 'started', 'status', 'score', 'pickups', 'placements ok/failed', ''], sessions.sessions.map((s) => h('tr', { 'data-session': s.id }, h('td', {}, s.id), h('td', {}, s.user_id), h('td', { class: 'platform-id' }, pidOf(s)), h('td', {}, condName(s.condition_id)), h('td', {}, fmtTime(s.started_at_ms)), h('td', {}, s.status), h('td', {}, s.score), h('td', {}, s.measures.successful_pickups), h('td', {}, `${s.measures.successful_placements}/${s.measures.failed_placements}`),
        h('td', {}, s.status === 'active' ? [h('a', { href: `#/live/${s.id}` }, 'watch'), ' · ', endSessionButton(s.id, reload), ' · '] : null, h('a', { href: `#/events/${s.id}` }, 'events'), ' · ', h('a', { href: `#/demos?session_id=${s.id}` }, 'demos')))), { id: 'sessions' })),
    h('section', {}, h('h3', {}, 'Participant records (platform ids, consent)'),
      table(['participant', 'platform', 'platform id', 'platform study', 'platform session', 'attempt', 'consent'], participants.participants.map((p) => h('tr', { 'data-user': p.user_id }, h('td', {}, p.user_id), h('td', {}, p.platform), h('td', {}, p.platform_pid ?? ''), h('td', {}, p.platform_study_id ?? ''), h('td', {}, p.platform_session_id ?? ''), h('td', {}, p.attempt), h('td', {}, p.consent))), { id: 'participants' })),
    h('section', {}, h('h3', {}, 'Measures per condition'), plots),
    h('section', {}, h('h3', {}, 'Exports'), exports),
  );
}

// The study's crowd platform settings, its open link and its consent text
// (docs/web.md "Crowd platforms"). The platform adds its ids to the open
// link: this shows the link with the platform's placeholders.
const PLATFORM_QUERY = {
  prolific: '?PROLIFIC_PID={{%PROLIFIC_PID%}}&STUDY_ID={{%STUDY_ID%}}&SESSION_ID={{%SESSION_ID%}}',
  mturk: '', // MTurk's ExternalQuestion adds workerId, assignmentId and hitId itself
  generic: '?pid=PARTICIPANT_ID',
};
function crowdSection(study, reload) {
  const id = study.id;
  const platform = h('select', { name: 'platform' }, ['none', 'prolific', 'mturk', 'generic'].map((p) => h('option', { value: p, selected: p === study.platform }, p)));
  const redirect = h('input', { name: 'completion_redirect', type: 'url', maxlength: 2048, value: study.completion_redirect, placeholder: 'https://app.prolific.com/submissions/complete?cc={code}' });
  const rule = h('select', { name: 'repeat_rule' }, [['resume', 'resume own session'], ['refuse', 'refuse'], ['allow', 'allow a new session']].map(([v, t]) => h('option', { value: v, selected: v === study.repeat_rule }, t)));
  const consent = h('textarea', { name: 'consent_text', rows: 4, maxlength: 20000 }, study.consent_text);
  const form = h('form', { id: 'crowd-form', class: 'stack' }, field('Platform', platform), field('Completion redirect ({code}, {pid}, {study_id}, {session_id})', redirect), field('A returning platform id', rule), field('Consent text (empty: no consent step)', consent), h('button', { type: 'submit' }, 'Save crowd settings'));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      await patch(`/api/studies/${id}`, { platform: platform.value, completion_redirect: redirect.value, repeat_rule: rule.value, consent_text: consent.value });
      flash('Crowd settings saved.');
      reload();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  const openUrl = study.open_path ? `${location.origin}${study.open_path}${PLATFORM_QUERY[study.platform] ?? ''}` : null;
  const openButton = h('button', { type: 'button', id: 'create-open-link' }, study.open_path ? 'Replace the open link' : 'Create an open link');
  openButton.addEventListener('click', async () => {
    try {
      await post(`/api/studies/${id}/open-link`, {});
      reload();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  const closeButton = h('button', { type: 'button', id: 'close-open-link', hidden: !study.open_path }, 'Close the open link');
  closeButton.addEventListener('click', async () => {
    try {
      await del(`/api/studies/${id}/open-link`);
      reload();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  return h('section', { id: 'crowd' }, h('h3', {}, 'Crowd platform and screening'), form,
    h('p', {}, 'Open link (one participant per platform id): ', openUrl ? h('code', { id: 'open-link', class: 'link-url' }, openUrl) : h('span', { class: 'muted' }, 'none')),
    h('p', {}, openButton, ' ', closeButton));
}

// The limits of the participants' camera stream (docs/api.md "Stream
// limits"): empty = the server's. The server adapts each participant's
// frame rate and JPEG quality to their connection within them.
function streamSection(study, reload) {
  const limits = study.stream_limits || {};
  const inputs = {};
  const spec = [['min_fps', 'Lowest frame rate (fps)', 1, 30], ['max_fps', 'Highest frame rate (fps)', 1, 30], ['min_quality', 'Lowest JPEG quality', 10, 95], ['max_quality', 'Highest JPEG quality', 10, 95]];
  for (const [name, , min, max] of spec) inputs[name] = h('input', { name, type: 'number', min, max, step: 1, value: limits[name] ?? '', placeholder: 'server default' });
  const form = h('form', { id: 'stream-form', class: 'stack' }, ...spec.map(([name, label, min, max]) => field(`${label}, ${min}..${max}`, inputs[name])), h('button', { type: 'submit' }, 'Save stream limits'));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const body = {};
    for (const [name] of spec) if (inputs[name].value !== '') body[name] = Number(inputs[name].value);
    try {
      await patch(`/api/studies/${study.id}`, { stream_limits: body });
      flash('Stream limits saved.');
      reload();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  return h('section', { id: 'stream-limits' }, h('h3', {}, 'Participants\' camera stream'),
    h('p', { class: 'muted' }, 'Each participant\'s frame rate and image quality follow their connection (latency first, then frame rate, then quality) within these limits; empty fields keep the server\'s.'), form);
}

// ---- environments -------------------------------------------------------------------------------
// The object set choices of an environment: the built-in sets, then the
// library's sets, then "a list of catalog names" (free text).
async function objectSetChoices() {
  try {
    const r = await get('/api/object-sets');
    return { builtin: r.builtin_sets?.length ? r.builtin_sets : ['default', 'property', 'all'], library: r.sets.map((x) => x.name) };
  } catch {
    return { builtin: ['default', 'property', 'all'], library: [] };
  }
}

async function environmentsPage() {
  const main = currentMain;
  const [envs, choices] = await Promise.all([get('/api/environments'), objectSetChoices()]);
  const name = h('input', { name: 'env_name', required: true, maxlength: 200 });
  const set = h('select', { name: 'object_set' },
    h('optgroup', { label: 'built-in sets' }, choices.builtin.map((b) => h('option', { value: b }, b))),
    choices.library.length ? h('optgroup', { label: 'library object sets' }, choices.library.map((b) => h('option', { value: b }, b))) : null,
    h('optgroup', { label: 'other' }, h('option', { value: '__list' }, 'a list of catalog names…')));
  const list = h('input', { name: 'object_list', maxlength: 200, placeholder: 'e.g. mug,bowl,sponge', hidden: true });
  set.addEventListener('change', () => {
    list.hidden = set.value !== '__list';
  });
  const seed = h('input', { name: 'seed', type: 'number', min: 0, value: 1 });
  const form = h('form', { class: 'inline', id: 'new-environment' }, field('Name', name), field('Object set', set), list, field('Seed', seed), h('button', { type: 'submit' }, 'Add environment'));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      const objectSet = set.value === '__list' ? list.value : set.value;
      await post('/api/environments', { name: name.value, object_set: objectSet, seed: Number(seed.value) });
      if (main.isConnected) environmentsPage();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  });
  if (!main.isConnected) return;
  main.replaceChildren(h('h2', {}, 'Environments'),
    table(['id', 'name', 'object set', 'seed', 'scene version', 'in pool', 'busy'], envs.environments.map((e) => h('tr', {}, h('td', {}, e.id), h('td', {}, e.name), h('td', {}, e.object_set), h('td', {}, e.seed), h('td', {}, e.scene_version), h('td', {}, e.in_pool ? 'yes' : 'no'), h('td', {}, e.busy ? h('a', { href: `#/live/${e.session_id}` }, `session ${e.session_id}`) : 'free')))), form);
}

// ---- object library --------------------------------------------------------------------------------------
// Uploads go through XMLHttpRequest for its upload progress events; an
// archive is sent as the body itself, a folder as multipart/form-data whose
// filenames are the files' paths in the folder.
function archiveType(fileName) {
  const n = fileName.toLowerCase();
  if (n.endsWith('.zip')) return 'application/zip';
  if (n.endsWith('.tar.gz') || n.endsWith('.tgz') || n.endsWith('.gz')) return 'application/gzip';
  if (n.endsWith('.tar')) return 'application/x-tar';
  return 'application/octet-stream';
}

function uploadObject(body, contentType, description, onProgress) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open('POST', `/api/objects${description ? `?description=${encodeURIComponent(description)}` : ''}`);
    xhr.setRequestHeader('X-CSRF-Token', csrf());
    if (contentType) xhr.setRequestHeader('Content-Type', contentType);
    xhr.responseType = 'text';
    xhr.upload.onprogress = (e) => onProgress(e.lengthComputable ? e.loaded / e.total : null, false);
    xhr.upload.onload = () => onProgress(1, true);
    xhr.onerror = () => reject(new ApiError(0, 'network', 'the upload did not reach the server'));
    xhr.onload = () => {
      let j = {};
      try {
        j = JSON.parse(xhr.responseText || '{}');
      } catch {
        /* not JSON (a proxy's page) */
      }
      if (xhr.status === 201) return resolve(j);
      const e = j.error || {};
      reject(new ApiError(xhr.status, e.code || 'http', e.message || `HTTP ${xhr.status}`, e.field));
    };
    xhr.send(body);
  });
}

const cm = (m) => (m * 100).toFixed(1);
const byteSize = (n) => (n < 1024 ? `${n} B` : n < 1048576 ? `${(n / 1024).toFixed(1)} KiB` : `${(n / 1048576).toFixed(1)} MiB`);
function objectLabel(o) {
  return `${o.name} v${o.version}`;
}

async function objectsPage() {
  const main = currentMain;
  const [objects, sets] = await Promise.all([get('/api/objects'), get('/api/object-sets')]);
  // each set with the objects it places and their problems
  const details = await Promise.all(sets.sets.map((s) => get(`/api/object-sets/${s.id}`).then((r) => r.set).catch((e) => ({ ...s, objects: [], problems: [errorText(e)] }))));
  const reload = () => main.isConnected && objectsPage().catch((e) => flash(errorText(e), 'error'));

  // upload
  const archive = h('input', { type: 'file', name: 'archive', accept: '.zip,.tar.gz,.tgz,.tar,application/zip,application/gzip' });
  const folder = h('input', { type: 'file', name: 'folder', webkitdirectory: true, multiple: true });
  const description = h('input', { name: 'description', maxlength: 255, placeholder: 'only when the upload holds several .json files' });
  const progress = h('progress', { id: 'upload-progress', max: 100, value: 0, hidden: true });
  const status = h('span', { id: 'upload-status', class: 'muted', 'aria-live': 'polite' });
  const uploadError = h('div', { id: 'upload-error', class: 'error', role: 'alert' });
  const uploadBtn = h('button', { type: 'submit', class: 'primary' }, 'Upload');
  const uploadForm = h('form', { class: 'card', id: 'object-upload' }, h('h3', {}, 'Upload an object'),
    h('p', { class: 'muted' }, 'A .zip or .tar.gz holding the object description (JSON) and the mesh and texture files it names, or the folder itself (docs/object-description.md).'),
    field('Archive (.zip, .tar.gz)', archive), field('or a folder', folder), field('Description file (optional)', description),
    h('div', {}, progress, ' ', status), uploadError, uploadBtn);
  uploadForm.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    uploadError.replaceChildren();
    let body;
    let type = null;
    if (archive.files.length) {
      const f = archive.files[0];
      body = f;
      type = archiveType(f.name);
    } else if (folder.files.length) {
      body = new FormData();
      for (const f of folder.files) body.append('files', f, f.webkitRelativePath || f.name);
    } else {
      uploadError.textContent = 'Choose an archive or a folder first.';
      return;
    }
    uploadBtn.disabled = true;
    progress.hidden = false;
    progress.value = 0;
    status.textContent = 'uploading…';
    try {
      const r = await uploadObject(body, type, description.value.trim(), (fraction, done) => {
        if (fraction != null) progress.value = Math.round(fraction * 100);
        status.textContent = done ? 'uploaded; checking and rendering the previews…' : `uploading… ${fraction == null ? '' : `${Math.round(fraction * 100)} %`}`;
      });
      const o = r.object;
      flash(`Added ${objectLabel(o)}${o.problems?.length ? ` (note: ${o.problems.join('; ')})` : ''}.`);
      reload();
    } catch (e) {
      if (e.status === 401) {
        me = null;
        location.hash = '#/login';
        return;
      }
      status.textContent = '';
      progress.hidden = true;
      uploadError.replaceChildren(h('strong', {}, 'The upload was refused: '), h('span', { class: 'error-message' }, e.message),
        e.field ? h('span', {}, ' — field ', h('code', { class: 'error-field' }, e.field)) : null);
    } finally {
      uploadBtn.disabled = false;
    }
  });

  // the library
  const objectRows = objects.objects.map((o) => h('tr', { 'data-object': o.id, 'data-name': o.name, 'data-version': o.version },
    h('td', {}, o.preview_urls?.length ? h('img', { class: 'object-preview', src: o.preview_urls[0], alt: `preview of ${objectLabel(o)}`, width: 96, height: 96, loading: 'lazy' }) : h('span', { class: 'muted' }, 'none')),
    h('td', {}, o.name), h('td', {}, `v${o.version}`),
    h('td', { class: 'object-size' }, `${cm(o.extent_m.x)} × ${cm(o.extent_m.y)} × ${cm(o.extent_m.z)} cm`),
    h('td', { class: 'object-mass' }, `${o.mass_kg.toFixed(3)} kg`), h('td', { class: 'object-hulls' }, o.hull_count),
    h('td', {}, `${o.file_count} (${byteSize(o.total_bytes)})`), h('td', {}, fmtTime(o.created_at_ms)),
    h('td', {}, h('button', {
      type: 'button', class: 'delete-object',
      onclick: async () => {
        if (!window.confirm(`Delete ${objectLabel(o)}? Sets that list it keep it from going.`)) return;
        try {
          await del(`/api/objects/${o.id}`);
          flash(`Deleted ${objectLabel(o)}.`);
          reload();
        } catch (e) {
          flash(errorText(e), 'error');
        }
      },
    }, 'Delete'))));

  // object sets
  const setName = h('input', { name: 'set_name', required: true, maxlength: 200 });
  const builtinBoxes = sets.builtin_objects.map((b) => h('label', { class: 'check' }, h('input', { type: 'checkbox', name: 'builtin', value: b }), ` ${b}`));
  const libraryBoxes = objects.objects.map((o) => h('label', { class: 'check' }, h('input', { type: 'checkbox', name: 'library', value: o.id }), ` ${objectLabel(o)}`));
  const setError = h('div', { id: 'set-error', class: 'error', role: 'alert' });
  const setPoses = h('select', { name: 'poses' },
    h('option', { value: 'upright' }, 'upright: every object stands as described'),
    h('option', { value: 'varied' }, "varied: each object lies as its description's resting rule allows"));
  const setForm = h('form', { class: 'card', id: 'new-object-set' }, h('h3', {}, 'New object set'), field('Name', setName), field('Resting poses', setPoses),
    h('fieldset', { class: 'set-library' }, h('legend', {}, 'Library objects'), libraryBoxes.length ? libraryBoxes : h('p', { class: 'muted' }, 'Upload an object first.')),
    h('fieldset', { class: 'set-builtin' }, h('legend', {}, 'Built-in objects'), h('div', { class: 'check-grid' }, builtinBoxes)),
    setError, h('button', { type: 'submit', class: 'primary' }, 'Create set'));
  setForm.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    setError.replaceChildren();
    const members = [
      ...[...setForm.querySelectorAll('input[name=library]:checked')].map((i) => ({ object_id: Number(i.value) })),
      ...[...setForm.querySelectorAll('input[name=builtin]:checked')].map((i) => ({ builtin: i.value })),
    ];
    try {
      const r = await post('/api/object-sets', { name: setName.value, members, poses: setPoses.value });
      flash(`Created the set ${r.set.name} (${r.set.objects.join(', ')}).`);
      reload();
    } catch (e) {
      setError.replaceChildren(h('span', { class: 'error-message' }, e.message), e.field ? h('span', {}, ' — field ', h('code', { class: 'error-field' }, e.field)) : null);
    }
  });
  const memberText = (m) => (m.builtin ? m.builtin : `${m.object_name} v${m.object_version}`);
  const setRows = details.map((s) => h('tr', { 'data-set': s.id, 'data-name': s.name },
    h('td', {}, s.name), h('td', {}, s.members.map(memberText).join(', ')), h('td', { class: 'set-objects' }, (s.objects || []).join(', ')), h('td', { class: 'set-poses' }, s.poses ?? 'upright'),
    h('td', { class: 'set-problems' }, s.problems?.length ? h('ul', {}, s.problems.map((p) => h('li', {}, p))) : h('span', { class: 'muted' }, 'none')),
    h('td', {}, h('button', {
      type: 'button', class: 'delete-set',
      onclick: async () => {
        if (!window.confirm(`Delete the object set ${s.name}?`)) return;
        try {
          await del(`/api/object-sets/${s.id}`);
          flash(`Deleted the set ${s.name}.`);
          reload();
        } catch (e) {
          flash(errorText(e), 'error');
        }
      },
    }, 'Delete'))));

  if (!main.isConnected) return;
  main.replaceChildren(h('h2', {}, 'Objects'), uploadForm,
    h('section', {}, h('h3', {}, `Object library (${objects.objects.length})`),
      objects.objects.length ? table(['preview', 'name', 'version', 'size', 'mass', 'convex hulls', 'files', 'uploaded', ''], objectRows, { id: 'objects' }) : h('p', { class: 'muted' }, 'No object uploaded yet.')),
    h('section', {}, h('h3', {}, 'Object sets'),
      details.length ? table(['name', 'members', 'scene objects', 'poses', 'problems', ''], setRows, { id: 'object-sets' }) : h('p', { class: 'muted' }, 'No object set yet.'),
      setForm));
}

// ---- live session viewer (read-only) ----------------------------------------------------------------
async function livePage(sessionId) {
  const main = currentMain;
  const { session } = await get(`/api/sessions/${sessionId}`);
  const cam = h('canvas', { class: 'live-camera', width: 640, height: 480, id: 'live-camera', 'aria-label': 'participant camera' });
  const sceneCanvas = h('canvas', { class: 'live-scene', id: 'live-scene' });
  const log = h('ol', { class: 'event-stream', id: 'live-events', 'aria-live': 'polite' });
  const score = h('span', { id: 'live-score' }, session.score);
  const figures = h('span', { id: 'live-stream', class: 'stream-figures' }, '—');
  const camSel = h('select', {}, ['head', 'left_forearm', 'right_forearm'].map((c) => h('option', { value: c }, c)));
  const endBtn = session.status === 'active' ? endSessionButton(sessionId, () => endBtn.remove()) : null;
  main.replaceChildren(h('h2', {}, `Live session ${sessionId} `, endBtn),
    h('p', {}, `participant ${session.user_id} · condition ${session.condition?.name ?? session.condition_id} (${session.condition?.feedback ?? ''}) · environment ${session.environment_id} · score `, score, ' · ', h('label', {}, 'camera ', camSel), ' · participant stream ', figures),
    h('div', { class: 'live-view' }, cam, sceneCanvas), h('h3', {}, 'Events'), log);
  const view = new ControlScene(sceneCanvas, { interactive: false });
  onCleanup(() => view.dispose());
  let st = initialState();
  const sock = spectate(sessionId, {
    fps: 10,
    quality: 60,
    onFrame: (b) => drawBitmap(cam, b),
    onMessage: (m) => {
      if (m.type === '__clouds') return view.setClouds(m.objects);
      st = applyMessage(st, m);
      if (m.type === 'state') return view.update(st);
      if (m.type === 'score') score.textContent = m.score;
      if (m.type === 'stream') {
        figures.textContent = streamText(m);
        return;
      }
      if (m.type === 'ack' || m.type === 'reachability' || m.type === 'camera_model') return;
      log.prepend(h('li', {}, `${new Date(m.t_ms || Date.now()).toLocaleTimeString()} ${m.type} ${JSON.stringify(Object.fromEntries(Object.entries(m).filter(([k]) => k !== 'type' && k !== 't_ms')))}`));
      while (log.children.length > 200) log.lastChild.remove();
      view.update(st);
    },
  });
  camSel.addEventListener('change', () => sock.send('select_camera', { camera: camSel.value, fps: 10, quality: 60 }));
  onCleanup(() => sock.close());
}

// ---- event log --------------------------------------------------------------------------------------------
async function eventsPage(sessionId) {
  const main = currentMain;
  const rows = h('tbody', {});
  let after = 0;
  const more = h('button', { type: 'button' }, 'Load more');
  const filter = h('input', { name: 'type_filter', placeholder: 'filter by type, e.g. pickup' });
  const load = async () => {
    const r = await get(`/api/sessions/${sessionId}/events?after_id=${after}&limit=500`);
    for (const e of r.events) {
      rows.append(h('tr', { 'data-type': e.type }, h('td', {}, e.id), h('td', {}, new Date(e.time_ms).toLocaleTimeString()), h('td', {}, e.type), h('td', {}, h('code', {}, JSON.stringify(e.payload)))));
      after = e.id;
    }
    more.hidden = r.events.length < 500;
    applyFilter();
  };
  const applyFilter = () => {
    for (const tr of rows.children) tr.hidden = !!filter.value && !tr.dataset.type.includes(filter.value);
  };
  filter.addEventListener('input', applyFilter);
  more.addEventListener('click', load);
  main.replaceChildren(h('h2', {}, `Event log of session ${sessionId}`), field('Type', filter),
    h('table', { id: 'event-log' }, h('thead', {}, h('tr', {}, ['id', 'time', 'type', 'payload'].map((x) => h('th', {}, x)))), rows), more);
  await load();
}

// ---- demonstrations -------------------------------------------------------------------------------------------
function pressureGrid(title, a) {
  if (!a || !a.values) return h('div', {}, `${title}: —`);
  const max = Math.max(1e-6, ...a.values);
  const rows = [];
  for (let r = 0; r < a.rows; ++r)
    rows.push(h('tr', {}, Array.from({ length: a.cols }, (_, c) => {
      const v = a.values[r * a.cols + c];
      const t = v / max;
      return h('td', { style: `background: rgb(${Math.round(255 * t)}, ${Math.round(80 * (1 - t))}, ${Math.round(200 * (1 - t))})`, title: `${v.toFixed(3)} N` }, v.toFixed(2));
    })));
  return h('figure', { class: 'pressure' }, h('figcaption', {}, `${title} (N)`), h('table', {}, rows));
}

async function demosPage() {
  const main = currentMain;
  const q = new URLSearchParams(location.hash.split('?')[1] || '');
  const studies = (await get('/api/studies')).studies;
  const study = h('select', { name: 'study_id' }, h('option', { value: '' }, 'all studies'), studies.map((s) => h('option', { value: s.id, selected: String(s.id) === q.get('study_id') }, s.name)));
  const cond = h('input', { name: 'condition_id', type: 'number', min: 1, value: q.get('condition_id') ?? '' });
  const user = h('input', { name: 'user_id', type: 'number', min: 1, value: q.get('user_id') ?? '' });
  const label = h('input', { name: 'label', maxlength: 100, value: q.get('label') ?? '' });
  const form = h('form', { class: 'inline', id: 'demo-filter' }, field('Study', study), field('Condition id', cond), field('Participant id', user), field('Object label', label), h('button', { type: 'submit' }, 'Filter'));
  const params = new URLSearchParams();
  for (const k of ['study_id', 'condition_id', 'user_id', 'label', 'session_id']) if (q.get(k)) params.set(k, q.get(k));
  form.addEventListener('submit', (ev) => {
    ev.preventDefault();
    const p = new URLSearchParams();
    if (study.value) p.set('study_id', study.value);
    if (cond.value) p.set('condition_id', cond.value);
    if (user.value) p.set('user_id', user.value);
    if (label.value) p.set('label', label.value);
    location.hash = `#/demos?${p}`;
  });
  params.set('limit', '500');
  const list = await get(`/api/demonstrations?${params}`);
  main.replaceChildren(h('h2', {}, 'Demonstrations'), form,
    table(['id', 'time', 'label', 'arm', 'participant', 'condition', 'session', 'points', 'image'], list.demonstrations.map((d) => h('tr', { 'data-demo': d.id },
      h('td', {}, h('a', { href: `#/demos/${d.id}` }, d.id)), h('td', {}, fmtTime(d.time_ms)), h('td', {}, d.label ?? h('em', {}, 'unlabelled')), h('td', {}, d.arm), h('td', {}, d.user_id), h('td', {}, d.condition_id), h('td', {}, d.session_id), h('td', {}, d.point_count), h('td', {}, d.image_bytes ? 'yes' : 'no'))), { id: 'demos' }),
    list.demonstrations.length ? null : h('p', { class: 'muted' }, 'No demonstration matches.'));
}

async function demoPage(id) {
  const main = currentMain;
  const [meta, cloud] = await Promise.all([api('GET', `/api/demonstrations/${id}`), getBinary(`/api/demonstrations/${id}/cloud`)]);
  const canvas = h('canvas', { class: 'cloud-view', id: 'demo-cloud' });
  const img = h('img', { id: 'demo-image', alt: 'head camera image at the moment of the pickup', src: `/api/demonstrations/${id}/image` });
  img.addEventListener('error', () => img.replaceWith(h('p', { class: 'muted' }, 'No head image stored.')));
  const pose = meta.gripper_pose || meta.pose;
  main.replaceChildren(h('h2', {}, `Demonstration ${id}: ${meta.label ?? 'unlabelled'}`),
    h('p', {}, `session ${meta.session_id} · participant ${meta.user_id} · condition ${meta.condition_id} · ${meta.arm} arm · ${fmtTime(meta.time_ms)} · `, h('a', { href: `/api/demonstrations/${id}/pcd`, download: true }, 'PCD')),
    h('div', { class: 'demo-view' }, canvas, img),
    h('div', { class: 'pressures' }, pressureGrid('left finger', meta.left_finger ?? meta.pressures?.left_finger), pressureGrid('right finger', meta.right_finger ?? meta.pressures?.right_finger)),
    h('details', {}, h('summary', {}, 'Metadata'), h('pre', {}, JSON.stringify(meta, null, 2))));
  const viewer = new CloudViewer(canvas);
  onCleanup(() => viewer.dispose());
  viewer.addCloud(decodeCloudFrame(cloud).objects);
  if (pose?.position) viewer.addGripper(pose);
  viewer.frame();
}

// ---- learning runs --------------------------------------------------------------------------------------------------
async function runsPage() {
  const main = currentMain;
  const [runs, models] = await Promise.all([get('/api/learning/runs'), get('/api/models')]);
  main.replaceChildren(h('h2', {}, 'Learning runs'),
    runs.runs.length ? table(['id', 'kind', 'status', 'created', 'finished', 'report'], runs.runs.map((r) => h('tr', {}, h('td', {}, h('a', { href: `#/runs/${r.id}` }, r.id)), h('td', {}, r.kind), h('td', {}, r.status), h('td', {}, fmtTime(r.created_at_ms)), h('td', {}, fmtTime(r.finished_at_ms)), h('td', {}, r.report_blob_bytes ? h('a', { href: `/api/learning/runs/${r.id}/report`, download: true }, 'archive') : '')))) : h('p', { class: 'muted' }, 'No learning run yet (grasplab learn writes them).'),
    h('h3', {}, 'Object models'),
    models.models.length ? table(['id', 'label', 'points', 'run', 'updated'], models.models.map((m) => h('tr', {}, h('td', {}, m.id), h('td', {}, m.label), h('td', {}, m.point_count), h('td', {}, m.parent_run_id ?? ''), h('td', {}, fmtTime(m.updated_at_ms))))) : h('p', { class: 'muted' }, 'No object model yet.'));
}

async function runPage(id) {
  const main = currentMain;
  const { run } = await get(`/api/learning/runs/${id}`);
  main.replaceChildren(h('h2', {}, `Learning run ${id} (${run.kind})`), h('p', {}, `status ${run.status} · created ${fmtTime(run.created_at_ms)} · finished ${fmtTime(run.finished_at_ms)}`),
    h('h3', {}, 'Parameters'), h('pre', {}, JSON.stringify(run.parameters, null, 2)), h('h3', {}, 'Report'), h('pre', { class: 'report' }, run.report_text || '(empty)'));
}

// ---- merge-pair labelling ---------------------------------------------------------------------------------------------
async function mergePage() {
  const main = currentMain;
  const pending = await get('/api/merge-pairs?label=unknown&limit=50');
  const labelled = await get('/api/merge-pairs?label=all&limit=1000');
  const done = labelled.merge_pairs.filter((p) => p.label !== 'unknown').length;
  if (!pending.merge_pairs.length) {
    main.replaceChildren(h('h2', {}, 'Merge labels'), h('p', { class: 'muted' }, `No candidate merge waits for a label (${done} labelled).`));
    return;
  }
  const p = pending.merge_pairs[0];
  const canvas = h('canvas', { class: 'cloud-view', id: 'merge-cloud' });
  const answer = async (label) => {
    try {
      await post(`/api/merge-pairs/${p.id}/label`, { label });
      flash(`Pair ${p.id} labelled ${label}.`);
      if (main.isConnected) mergePage();
    } catch (e) {
      flash(errorText(e), 'error');
    }
  };
  // the recovered registration of b onto a: a 4x4 row-major matrix, p_a = M [p_b; 1] (metres)
  const T = p.b_to_a?.matrix;
  const registered = Array.isArray(T) && T.length === 16;
  main.replaceChildren(h('h2', {}, 'Merge labels'),
    h('p', {}, `Pair ${p.id}: ${p.a.kind} ${p.a.id} (blue) and ${p.b.kind} ${p.b.id} (orange). Are they views of the same object? ${pending.merge_pairs.length} waiting, ${done} labelled.`),
    h('p', { id: 'merge-overlay', class: registered ? '' : 'muted', 'data-overlay': registered ? 'registration' : 'centroids' },
      registered
        ? 'Overlaid by the recovered registration: the orange cloud moved onto the blue one as the merge would place it.'
        : 'No registration stored with this pair (proposed before transforms were kept): the clouds are overlaid at their centroids, so their alignment says nothing about the merge.'),
    canvas,
    h('div', { class: 'answer' }, h('button', { type: 'button', class: 'primary', id: 'merge-yes', onclick: () => answer('yes') }, 'Yes, merge'), h('button', { type: 'button', id: 'merge-no', onclick: () => answer('no') }, 'No')),
    h('h3', {}, 'Merge metrics'),
    table(['metric', 'value'], Object.entries(p.metrics || {}).filter(([, v]) => typeof v === 'number').map(([k, v]) => h('tr', {}, h('td', {}, k), h('td', {}, v.toFixed(4)))), { id: 'merge-metrics' }));
  const [a, b] = await Promise.all([getBinary(p.a.cloud_path), getBinary(p.b.cloud_path)]);
  const viewer = new CloudViewer(canvas);
  onCleanup(() => viewer.dispose());
  const objsA = decodeCloudFrame(a).objects;
  const objsB = decodeCloudFrame(b).objects;
  if (registered)
    for (const o of objsB)
      for (let i = 0; i < o.positions.length; i += 3) {
        const [x, y, z] = [o.positions[i], o.positions[i + 1], o.positions[i + 2]];
        o.positions[i] = T[0] * x + T[1] * y + T[2] * z + T[3];
        o.positions[i + 1] = T[4] * x + T[5] * y + T[6] * z + T[7];
        o.positions[i + 2] = T[8] * x + T[9] * y + T[10] * z + T[11];
      }
  else {
    // no stored alignment: overlay the clouds at their centroids
    const centroid = (objs) => {
      const c = [0, 0, 0];
      let n = 0;
      for (const o of objs) for (let i = 0; i < o.positions.length; i += 3, ++n) for (let k = 0; k < 3; ++k) c[k] += o.positions[i + k];
      return n ? c.map((v) => v / n) : c;
    };
    const ca = centroid(objsA);
    const cb = centroid(objsB);
    for (const o of objsB) for (let i = 0; i < o.positions.length; i += 3) for (let k = 0; k < 3; ++k) o.positions[i + k] += ca[k] - cb[k];
  }
  viewer.addCloud(objsA, 0x4aa3ff);
  viewer.addCloud(objsB, 0xff9a3c);
  viewer.frame();
}

window.addEventListener('hashchange', route);
route();
window.grasplabResearcher = { route };
