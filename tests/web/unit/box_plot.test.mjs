// Per-condition measures and their box plots (paper Fig. 9).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { quartiles, boxPlotSvg, measuresByCondition } from '../../../web/src/lib/box_plot.js';

test('quartiles by linear interpolation, outliers beyond 1.5 IQR', () => {
  const q = quartiles([1, 2, 3, 4, 5, 6, 7, 8, 100]);
  assert.equal(q.median, 5);
  assert.equal(q.q1, 3);
  assert.equal(q.q3, 7);
  assert.deepEqual(q.outliers, [100]);
  assert.equal(q.whiskerHigh, 8);
  assert.equal(quartiles([]), null);
  assert.equal(quartiles([NaN, 2]).n, 1);
});

test('measures grouped by condition; unfinished sessions and empty placement rates left out', () => {
  const conditions = [{ id: 1, name: 'none' }, { id: 2, name: 'score' }];
  const m = (p, ok, fail) => ({ successful_pickups: p, failed_pickups: 0, successful_placements: ok, failed_placements: fail });
  const sessions = [
    { condition_id: 1, status: 'completed', measures: m(3, 1, 1) },
    { condition_id: 1, status: 'active', measures: m(9, 9, 0) },
    { condition_id: 2, status: 'completed', measures: m(5, 0, 0) },
    { condition_id: 2, status: 'aborted', measures: m(1, 3, 1) },
  ];
  const r = measuresByCondition(sessions, conditions);
  assert.deepEqual(r.pickups, [{ name: 'none', values: [3] }, { name: 'score', values: [5, 1] }]);
  assert.deepEqual(r.placementRate, [{ name: 'none', values: [0.5] }, { name: 'score', values: [0.75] }]);
});

test('the SVG has one box per condition with data, labels escaped', () => {
  const svg = boxPlotSvg([{ name: 'a<b', values: [1, 2, 3] }, { name: 'empty', values: [] }], { title: 'Pickups' });
  assert.match(svg, /^<svg/);
  assert.equal((svg.match(/class="box"/g) || []).length, 1);
  assert.match(svg, /data-median="2"/);
  assert.match(svg, /a&lt;b/);
  assert.match(svg, /no data/);
});
