// The participant page's session model: what is shown after each event.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { initialState, applyMessage, remainingAt, formatRemaining, instructions } from '../../../web/src/lib/participant_state.js';
import { backoffMs } from '../../../web/src/lib/live_socket.js';

const run = (msgs, s = initialState()) => msgs.reduce((st, m) => applyMessage(st, m, 1000), s);
const start = (feedback) => ({ type: 'session_start', session_id: 5, environment_id: 1, feedback, ends_at_ms: 61000 });

test('task loop: pickup asks for the label, the label ack clears it, the target section is highlighted', () => {
  let s = run([start('full'), { type: 'pickup_succeeded', object: 'cup', arm: 'right', demonstration_id: 9 }, { type: 'label_requested', object: 'cup', demonstration_id: 9 }]);
  assert.deepEqual(s.labelRequest, { object: 'cup', demonstrationId: 9 });
  assert.equal(s.pickups, 1);
  s = run([{ type: 'ack', op: 'label', id: 3, text: 'mug' }, { type: 'placement_target', object: 'cup', section: 4 }], s);
  assert.equal(s.labelRequest, null);
  assert.deepEqual(s.placementTarget, { object: 'cup', section: 4 });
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
