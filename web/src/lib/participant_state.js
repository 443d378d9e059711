// The participant page's model of its session, driven only by grasplab.v1
// events (docs/protocol.md §3). Pure: no DOM, no sockets, so node's test
// runner checks it. The study rules (score, phrases) live in the server; this
// only shows what the server said.

export function initialState() {
  return {
    sessionId: null,
    environmentId: null,
    feedback: null, // 'none' | 'score' | 'full'
    endsAtMs: null,
    remainingMs: null,
    remainingAtMs: null, // local clock when remainingMs was set
    score: 0,
    scoreFlips: 0, // increments each time the score changes (drives the flip animation)
    lastDelta: 0,
    feedbackText: '',
    feedbackKind: '',
    feedbackSeq: 0,
    labelRequest: null, // {object, demonstrationId}
    placementTarget: null, // {object, section, label}
    taskLabel: null, // the participant's name for the object of the current task
    slipped: null, // {object, label}: the task's object left the gripper before it was named
    cameraModels: {}, // camera -> camera_model event (intrinsics, optical frame in base_link)
    arms: { left: null, right: null }, // {pose, opening, closed, moving}
    reachable: { left: true, right: true },
    head: { pan: 0, tilt: 0 },
    heldObject: null,
    offTable: false,
    pickups: 0,
    ended: null, // {reason, score, measures, completionCode}
    lastError: null,
    simTime: 0,
    sceneVersion: 0,
  };
}

// Applies one parsed JSON message (event, ack or error). Returns a new state.
export function applyMessage(state, msg, nowMs = Date.now()) {
  if (!msg || typeof msg.type !== 'string') return state;
  const s = { ...state };
  switch (msg.type) {
    case 'session_start':
      s.sessionId = msg.session_id;
      s.environmentId = msg.environment_id;
      s.feedback = msg.feedback;
      s.endsAtMs = msg.ends_at_ms ?? null;
      s.ended = null;
      break;
    case 'state':
      s.simTime = msg.sim_time;
      s.sceneVersion = msg.scene_version;
      s.arms = { ...s.arms };
      for (const a of msg.arms || [])
        if (a.arm === 'left' || a.arm === 'right')
          s.arms[a.arm] = { pose: a.tool_pose, opening: a.opening, closed: a.closed, moving: a.moving };
      if (msg.head) s.head = { pan: msg.head.pan, tilt: msg.head.tilt };
      s.heldObject = msg.held_object ?? null;
      // the object to be named is no longer held: it slipped (or was let go)
      if (s.labelRequest && !s.slipped && state.heldObject === s.labelRequest.object && s.heldObject !== s.labelRequest.object)
        s.slipped = { object: s.labelRequest.object, label: null };
      break;
    case 'camera_model':
      if (typeof msg.camera === 'string') s.cameraModels = { ...s.cameraModels, [msg.camera]: msg };
      break;
    case 'reachability':
      if (msg.arm === 'left' || msg.arm === 'right') s.reachable = { ...s.reachable, [msg.arm]: !!msg.reachable };
      break;
    case 'ack':
      if (msg.op === 'set_gripper_target' && (msg.arm === 'left' || msg.arm === 'right'))
        s.reachable = { ...s.reachable, [msg.arm]: !!msg.reachable };
      if (msg.op === 'label') {
        s.labelRequest = null;
        if (typeof msg.text === 'string') s.taskLabel = msg.text;
        if (s.slipped) s.slipped = { ...s.slipped, label: s.taskLabel };
      }
      if (msg.op === 'heartbeat' && typeof msg.time_remaining_ms === 'number') {
        s.remainingMs = msg.time_remaining_ms;
        s.remainingAtMs = nowMs;
      }
      break;
    case 'error':
      s.lastError = { op: msg.op, code: msg.code, message: msg.message, field: msg.field };
      break;
    case 'pickup_succeeded':
      s.pickups += 1;
      s.placementTarget = null;
      s.taskLabel = null;
      s.slipped = null;
      break;
    case 'label_requested':
      s.labelRequest = { object: msg.object, demonstrationId: msg.demonstration_id ?? null };
      break;
    case 'placement_target':
      s.labelRequest = null;
      s.slipped = null; // it was still held: there is a section to put it in
      s.placementTarget = { object: msg.object, section: msg.section, label: s.taskLabel };
      break;
    case 'placement_succeeded':
    case 'placement_failed':
      s.placementTarget = null;
      s.taskLabel = null;
      break;
    case 'score':
      if (s.feedback === 'none') break; // never shown without score
      if (msg.score !== s.score) s.scoreFlips += 1;
      s.score = msg.score;
      s.lastDelta = msg.delta ?? 0;
      break;
    case 'feedback':
      if (s.feedback !== 'full') break;
      s.feedbackText = String(msg.text ?? '');
      s.feedbackKind = msg.kind ?? '';
      s.feedbackSeq += 1;
      break;
    case 'off_table_warning':
      s.offTable = !!msg.active;
      break;
    case 'time_remaining':
      s.remainingMs = msg.remaining_ms;
      s.remainingAtMs = nowMs;
      break;
    case 'session_end':
      s.ended = {
        reason: msg.reason,
        score: msg.score ?? null,
        measures: msg.measures ?? null,
        completionCode: msg.completion_code ?? null,
        rank: Number.isInteger(msg.rank) ? msg.rank : null, // leaderboard standing, when the server sends it
        participants: Number.isInteger(msg.participants) ? msg.participants : null,
      };
      s.labelRequest = null;
      s.remainingMs = 0;
      s.remainingAtMs = nowMs;
      break;
    default:
      return state;
  }
  return s;
}

// Milliseconds left at `nowMs`: the server's ends_at_ms when known (the
// server clock is authoritative; `skewMs` = server - local), else the last
// time_remaining counted down locally. Never negative; null when unknown.
export function remainingAt(state, nowMs, skewMs = 0) {
  if (state.ended) return 0;
  if (state.endsAtMs != null) return Math.max(0, state.endsAtMs - (nowMs + skewMs));
  if (state.remainingMs == null) return null;
  return Math.max(0, state.remainingMs - (nowMs - state.remainingAtMs));
}

export function formatRemaining(ms) {
  if (ms == null) return '--:--';
  const total = Math.ceil(ms / 1000);
  const m = Math.floor(total / 60);
  const sec = total % 60;
  return `${String(m).padStart(2, '0')}:${String(sec).padStart(2, '0')}`;
}

// The instructions panel's paragraphs for a feedback level. The no-feedback
// version says nothing about points or scores (paper §4.2).
export function instructions(feedback) {
  const lines = [
    'Your job: pick up objects from the table with the robot\'s grippers, tell us what each object is, and put it down in the highlighted section of the table.',
    'Camera view (left): what the robot sees. Use the buttons to switch between the head camera and the two forearm cameras. The arrow keys turn the robot\'s head.',
    '3D view (right): each gripper has a control ring. Drag an arrow to move the gripper, drag a ring to turn it. Drag empty space to look around; scroll to zoom. A red gripper target cannot be reached.',
    'Open the gripper, move it around an object, close it, then lift the object up. When the robot holds an object, you will be asked what it is.',
    'After you name it, one table section lights up: carry the object there and open the gripper to put it down.',
  ];
  if (feedback === 'score' || feedback === 'full')
    lines.push('Points: +100 for each object you pick up, +50 for each object you put inside the highlighted section, -10 for each failed pickup. Try to get a high score!');
  return lines;
}

export const SECTION_COUNT = 6;

// The task line under the header. Names the object by the participant's own
// label (the server's object ids are ground truth and never shown).
export function taskText(s) {
  if (s.placementTarget) {
    const name = s.placementTarget.label || s.taskLabel;
    return `Put the ${name ? `"${name}"` : 'object'} in the highlighted yellow section of the table (outlined in the camera image too).`;
  }
  if (s.slipped && !s.labelRequest) {
    const name = s.slipped.label ? `"${s.slipped.label}"` : 'object';
    return `The ${name} slipped out of the gripper before it was named, so there is no section to put it in. Pick up an object again.`;
  }
  if (s.slipped) return 'The object slipped out of the gripper. Please still tell us what it was.';
  if (s.heldObject) return 'You are holding an object. Lift it up!';
  return 'Pick up an object from the table.';
}
