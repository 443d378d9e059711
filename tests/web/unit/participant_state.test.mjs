// The participant page's session model: what is shown after each event.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { initialState, applyMessage, remainingAt, formatRemaining, instructions, taskText } from '../../../web/src/lib/participant_state.js';
import { backoffMs } from '../../../web/src/lib/live_socket.js';

const run = (msgs, s = initialState()) => msgs.reduce((st, m) => applyMessage(st, m, 1000), s);
const start = (feedback) => ({ type: 'session_start', session_id: 5, environment_id: 1, feedback, ends_at_ms: 61000 });

test('task loop: pickup asks for the label, the label ack clears it, the target section is highlighted', () => {
  let s = run([start('full'), { type: 'pickup_succeeded', object: 'cup', arm: 'right', demonstration_id: 9 }, { type: 'label_requested', object: 'cup', demonstration_id: 9 }]);
  assert.deepEqual(s.labelRequest, { object: 'cup', demonstrationId: 9 });
  assert.equal(s.pickups, 1);
  s = run([{ type: 'ack', op: 'label', id: 3, text: 'mug' }, { type: 'placement_target', object: 'cup', section: 4 }], s);
  assert.equal(s.labelRequest, null);
  assert.deepEqual(s.placementTarget, { object: 'cup', section: 4, label: 'mug' });
  s = run([{ type: 'placement_succeeded', object: 'cup', section: 4 }], s);
  assert.equal(s.placementTarget, null);
});

test('score flips only when it changes and never in the none condition', () => {
  let s = run([start('score'), { type: 'score', score: 100, delta: 100 }, { type: 'score', score: 100, delta: 0 }, { type: 'score', score: 150, delta: 50 }]);
  assert.equal(s.score, 150);
  assert.equal(s.scoreFlips, 2);
  s = run([start('none'), { type: 'score', score: 100, delta: 100 }]);
  assert.equal(s.score, 0);
  assert.equal(s.scoreFlips, 0);
});

test('feedback phrases are kept in the full condition only', () => {
  const fb = { type: 'feedback', text: 'Nice job!', kind: 'success' };
  assert.equal(run([start('full'), fb]).feedbackText, 'Nice job!');
  assert.equal(run([start('full'), fb]).feedbackSeq, 1);
  assert.equal(run([start('score'), fb]).feedbackText, '');
});

test('state events pose the arms; reachability turns a target red', () => {
  const pose = { position: { x: 0.5, y: -0.2, z: 1 }, orientation: { w: 1, x: 0, y: 0, z: 0 }, frame: 'base_link' };
  let s = run([{ type: 'state', sim_time: 1, scene_version: 2, arms: [{ arm: 'right', tool_pose: pose, opening: 0.08, closed: false, moving: false }], head: { pan: 0.1, tilt: 0.3 }, held_object: null }]);
  assert.equal(s.arms.right.pose.position.x, 0.5);
  assert.equal(s.head.tilt, 0.3);
  s = run([{ type: 'reachability', arm: 'right', reachable: false }], s);
  assert.equal(s.reachable.right, false);
  s = run([{ type: 'ack', op: 'set_gripper_target', arm: 'right', reachable: true }], s);
  assert.equal(s.reachable.right, true);
  assert.equal(run([{ type: 'reachability', arm: 'middle', reachable: false }], s).reachable.middle, undefined);
});

test('session end carries score, measures and completion code; the clock reads zero', () => {
  const s = run([start('score'), { type: 'session_end', reason: 'slot_ended', score: 240, measures: { successful_pickups: 3 }, completion_code: 'ABC123' }]);
  assert.equal(s.ended.completionCode, 'ABC123');
  assert.equal(s.ended.score, 240);
  assert.equal(s.ended.rank, null);
  const r = run([start('score'), { type: 'session_end', reason: 'slot_ended', score: 90, rank: 2, participants: 5 }]);
  assert.deepEqual([r.ended.rank, r.ended.participants], [2, 5]);
  assert.equal(remainingAt(s, 5000), 0);
});

test('remaining time follows the server end time, or counts down from time_remaining', () => {
  const s = run([start('none')]);
  assert.equal(remainingAt(s, 31000), 30000);
  assert.equal(remainingAt(s, 31000, 1000), 29000);
  assert.equal(remainingAt(s, 99000), 0);
  const t = applyMessage(initialState(), { type: 'time_remaining', remaining_ms: 90000 }, 1000);
  assert.equal(remainingAt(t, 11000), 80000);
  assert.equal(remainingAt(initialState(), 0), null);
  assert.equal(formatRemaining(80000), '01:20');
  assert.equal(formatRemaining(59001), '01:00');
  assert.equal(formatRemaining(null), '--:--');
});

test('instructions mention points only in conditions with a score', () => {
  const none = instructions('none').join(' ');
  assert.ok(!/point|score/i.test(none), none);
  for (const c of ['score', 'full']) assert.match(instructions(c).join(' '), /\+100.*\+50.*-10/);
});

test('unknown messages leave the state untouched; reconnection backs off up to 5 s', () => {
  const s = initialState();
  assert.equal(applyMessage(s, { type: 'nonsense' }), s);
  assert.equal(applyMessage(s, null), s);
  assert.deepEqual([0, 1, 2, 3, 4, 10].map(backoffMs), [500, 1000, 2000, 4000, 5000, 5000]);
});

const held = (object) => ({ type: 'state', sim_time: 1, scene_version: 2, arms: [], head: { pan: 0, tilt: 0 }, held_object: object });

test('task line: names the object by the participant\'s label, never the server\'s id', () => {
  let s = run([start('score'), held('cup'), { type: 'pickup_succeeded', object: 'cup', arm: 'right' }, { type: 'label_requested', object: 'cup' }]);
  assert.match(taskText(s), /holding an object/);
  s = run([{ type: 'ack', op: 'label', id: 3, text: 'blue mug' }, { type: 'placement_target', object: 'cup', section: 2 }], s);
  assert.match(taskText(s), /Put the "blue mug" in the highlighted yellow section/);
  assert.doesNotMatch(taskText(s), /cup/);
  s = run([{ type: 'placement_failed', object: 'cup', section: 1 }, held(null)], s);
  assert.equal(taskText(s), 'Pick up an object from the table.');
});

test('task line: an object that slipped before it was named says so, and the next pickup clears it', () => {
  let s = run([start('full'), held('cup'), { type: 'pickup_succeeded', object: 'cup', arm: 'right' }, { type: 'label_requested', object: 'cup' }, held('cup')]);
  assert.equal(s.slipped, null);
  s = run([held(null)], s);
  assert.deepEqual(s.slipped, { object: 'cup', label: null });
  assert.match(taskText(s), /slipped out of the gripper\. Please still tell us/);
  s = run([{ type: 'ack', op: 'label', id: 4, text: 'mug' }], s);
  assert.match(taskText(s), /The "mug" slipped out of the gripper before it was named, so there is no section/);
  s = run([held('ball'), { type: 'pickup_succeeded', object: 'ball', arm: 'left' }], s);
  assert.equal(s.slipped, null);
  // still held when named: a target and no slip message
  s = run([{ type: 'label_requested', object: 'ball' }, held('ball'), { type: 'ack', op: 'label', id: 5, text: 'ball' }, { type: 'placement_target', object: 'ball', section: 0 }], s);
  assert.equal(s.slipped, null);
  assert.match(taskText(s), /Put the "ball"/);
});

test('camera models are kept per camera', () => {
  const m = { type: 'camera_model', camera: 'head', width: 640, height: 480, fx: 525, fy: 525, cx: 319.5, cy: 239.5, pose: { position: { x: 0, y: 0, z: 1 }, orientation: { w: 1, x: 0, y: 0, z: 0 } } };
  const s = run([start('none'), m, { ...m, camera: 'right_forearm', fx: 320 }]);
  assert.equal(s.cameraModels.head.fx, 525);
  assert.equal(s.cameraModels.right_forearm.fx, 320);
});
