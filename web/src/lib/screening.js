// Screening before the session (docs/web.md "Screening"): a check that this
// browser can run the lab (WebGL for the 3D view, WebSocket for the robot
// connection, a short throughput probe against GET /api/probe), then the
// study's consent text when it has one. And the end page's way back to the
// crowd platform: the study's completion redirect with the code filled in.
import { post } from './api.js';

const $ = (id) => document.getElementById(id);
export const PROBE_BYTES = 256 * 1024;
// below this the lab still runs, with fewer frames: the page says so
export const SLOW_MBIT_S = 2;
// seconds the end page waits before following the completion redirect
export const REDIRECT_DELAY_S = 5;

function hasWebGL() {
  try {
    const c = document.createElement('canvas');
    const gl = c.getContext('webgl2') || c.getContext('webgl');
    if (!gl) return false;
    gl.getExtension('WEBGL_lose_context')?.loseContext();
    return true;
  } catch {
    return false;
  }
}

// What this browser can do: { ok, problems: [text], mbitS, slow }.
export async function browserCheck() {
  const problems = [];
  if (!hasWebGL())
    problems.push('It has no WebGL (3D graphics), which the lab’s 3D view needs. Turn on hardware acceleration in the browser’s settings, or use a current Chrome, Firefox, Edge or Safari on a computer.');
  if (typeof WebSocket !== 'function') problems.push('It cannot open a WebSocket connection, which the lab uses to talk to the robot. Please use a current browser.');
  let mbitS = null;
  try {
    const t0 = performance.now();
    const res = await fetch(`/api/probe?bytes=${PROBE_BYTES}`, { cache: 'no-store', credentials: 'same-origin' });
    if (!res.ok) throw new Error(`HTTP ${res.status}`);
    const n = (await res.arrayBuffer()).byteLength;
    const s = Math.max((performance.now() - t0) / 1000, 0.001);
    mbitS = (n * 8) / s / 1e6;
  } catch (e) {
    problems.push(`It could not load data from the lab server (${e.message}). Check your internet connection and reload the page.`);
  }
  return { ok: problems.length === 0, problems, mbitS, slow: mbitS != null && mbitS < SLOW_MBIT_S };
}

function card(title, ...nodes) {
  const box = $('screen');
  $('screen-title').textContent = title;
  $('screen-body').replaceChildren(...nodes);
  box.hidden = false;
  $('wait').hidden = true;
  return box;
}
function para(text, cls) {
  const p = document.createElement('p');
  p.textContent = text;
  if (cls) p.className = cls;
  return p;
}

// Runs the screening for the participant page; true when the session may
// start. `st` is the /api/me/session answer (its `consent` field).
export async function runScreening(studyId, st, report = () => {}) {
  const check = await browserCheck();
  report({ check });
  if (!check.ok) {
    const box = card('This browser cannot run the robot lab', para('This browser cannot run the robot lab:', 'lead'), ...check.problems.map((t) => para(t, 'problem')));
    box.dataset.result = 'browser_unsupported';
    return false;
  }
  const consent = st.consent;
  if (consent && consent.state === 'declined') {
    declinedCard();
    return false;
  }
  if (consent && consent.state !== 'accepted') {
    const accepted = await askConsent(consent.text, check);
    if (!accepted) {
      try {
        await post('/api/me/consent', { study_id: studyId, accept: false });
      } catch {
        /* recorded already, or the server is gone: the page says goodbye either way */
      }
      declinedCard();
      return false;
    }
    try {
      await post('/api/me/consent', { study_id: studyId, accept: true });
    } catch (e) {
      card('Something went wrong', para(`Your answer could not be saved (${e.message}). Please reload the page.`));
      return false;
    }
  }
  $('screen').hidden = true;
  return true;
}

function declinedCard() {
  const box = card('Thank you', para('You chose not to take part, and nothing more will be recorded. You can close this page now.'), para('If you came from a recruiting site, please return the study there so someone else can take your place.', 'muted'));
  box.dataset.result = 'declined';
}

function askConsent(text, check) {
  return new Promise((resolve) => {
    const textBox = document.createElement('div');
    textBox.className = 'consent-text';
    textBox.id = 'consent-text';
    for (const part of text.split(/\n\s*\n/)) textBox.append(para(part.trim()));
    const nodes = [textBox];
    if (check.slow)
      nodes.push(para(`Your connection looks slow (about ${check.mbitS.toFixed(1)} Mbit/s). The lab still works, but the camera may update less often.`, 'note'));
    const buttons = document.createElement('div');
    buttons.className = 'buttons';
    const yes = document.createElement('button');
    yes.type = 'button';
    yes.id = 'consent-accept';
    yes.className = 'primary';
    yes.textContent = 'I agree, start the study';
    const no = document.createElement('button');
    no.type = 'button';
    no.id = 'consent-decline';
    no.textContent = 'I do not agree';
    buttons.append(yes, no);
    nodes.push(buttons);
    const box = card('Before you start', ...nodes);
    box.dataset.result = 'consent';
    yes.addEventListener('click', () => resolve(true), { once: true });
    no.addEventListener('click', () => resolve(false), { once: true });
    yes.focus();
  });
}

// The end page's button and automatic redirect to the study's completion
// URL (already filled in by the server). Once per page.
let redirectShown = false;
export function showCompletionRedirect(url) {
  if (!url || redirectShown) return;
  redirectShown = true;
  const link = $('end-redirect');
  link.href = url;
  $('end-redirect-line').hidden = false;
  let left = REDIRECT_DELAY_S;
  const note = $('end-redirect-note');
  const tick = () => {
    note.textContent = left > 0 ? `Taking you back in ${left} s…` : 'Taking you back…';
    if (left <= 0) {
      location.assign(url);
      return;
    }
    left -= 1;
    setTimeout(tick, 1000);
  };
  tick();
}
