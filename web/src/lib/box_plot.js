// Box plots of per-condition participant measures, like the paper's Fig. 9.
// Pure: quartiles and an SVG string (no DOM), so node's test runner checks them.

// Quartiles by linear interpolation between closest ranks (R type 7).
// Returns null for an empty list; non-finite values are ignored.
export function quartiles(values) {
  const v = values.filter((x) => Number.isFinite(x)).sort((a, b) => a - b);
  if (v.length === 0) return null;
  const q = (p) => {
    const h = (v.length - 1) * p;
    const lo = Math.floor(h);
    const hi = Math.ceil(h);
    return v[lo] + (h - lo) * (v[hi] - v[lo]);
  };
  const q1 = q(0.25);
  const q3 = q(0.75);
  const iqr = q3 - q1;
  // whiskers: the furthest data within 1.5 IQR; the rest are outliers
  const inside = v.filter((x) => x >= q1 - 1.5 * iqr && x <= q3 + 1.5 * iqr);
  return {
    n: v.length, min: v[0], q1, median: q(0.5), q3, max: v[v.length - 1],
    whiskerLow: inside[0], whiskerHigh: inside[inside.length - 1],
    outliers: v.filter((x) => x < q1 - 1.5 * iqr || x > q3 + 1.5 * iqr),
    mean: v.reduce((a, b) => a + b, 0) / v.length,
  };
}

const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);

// groups: [{name, values: [...]}]; returns an SVG document string.
export function boxPlotSvg(groups, { title = '', yLabel = '', width = 420, height = 300 } = {}) {
  const stats = groups.map((g) => ({ name: g.name, s: quartiles(g.values) }));
  const all = stats.flatMap((g) => (g.s ? [g.s.min, g.s.max] : []));
  let lo = Math.min(0, ...all);
  let hi = Math.max(1, ...all);
  if (hi - lo < 1e-9) hi = lo + 1;
  const pad = { l: 52, r: 12, t: 28, b: 40 };
  const ph = height - pad.t - pad.b;
  const pw = width - pad.l - pad.r;
  const y = (v) => pad.t + ph - ((v - lo) / (hi - lo)) * ph;
  const slot = pw / Math.max(1, stats.length);
  const out = [`<svg xmlns="http://www.w3.org/2000/svg" width="${width}" height="${height}" viewBox="0 0 ${width} ${height}" role="img" aria-label="${esc(title)}">`];
  out.push(`<rect width="${width}" height="${height}" fill="#ffffff"/>`);
  out.push(`<text x="${width / 2}" y="18" text-anchor="middle" font-size="14" fill="#111">${esc(title)}</text>`);
  for (let i = 0; i <= 4; ++i) {
    const v = lo + ((hi - lo) * i) / 4;
    out.push(`<line x1="${pad.l}" x2="${width - pad.r}" y1="${y(v)}" y2="${y(v)}" stroke="#ddd"/>`);
    out.push(`<text x="${pad.l - 6}" y="${y(v) + 4}" text-anchor="end" font-size="11" fill="#333">${+v.toFixed(2)}</text>`);
  }
  out.push(`<text transform="translate(14 ${pad.t + ph / 2}) rotate(-90)" text-anchor="middle" font-size="12" fill="#333">${esc(yLabel)}</text>`);
  stats.forEach((g, i) => {
    const cx = pad.l + slot * (i + 0.5);
    const bw = Math.min(60, slot * 0.5);
    out.push(`<text x="${cx}" y="${height - 16}" text-anchor="middle" font-size="12" fill="#111">${esc(g.name)}</text>`);
    if (!g.s) {
      out.push(`<text x="${cx}" y="${pad.t + ph / 2}" text-anchor="middle" font-size="11" fill="#666">no data</text>`);
      return;
    }
    const s = g.s;
    out.push(`<g class="box" data-median="${s.median}" data-n="${s.n}">`);
    out.push(`<line x1="${cx}" x2="${cx}" y1="${y(s.whiskerLow)}" y2="${y(s.whiskerHigh)}" stroke="#1d2330"/>`);
    out.push(`<rect x="${cx - bw / 2}" y="${y(s.q3)}" width="${bw}" height="${Math.max(1, y(s.q1) - y(s.q3))}" fill="#9cc3f5" stroke="#1d2330"/>`);
    out.push(`<line x1="${cx - bw / 2}" x2="${cx + bw / 2}" y1="${y(s.median)}" y2="${y(s.median)}" stroke="#c0392b" stroke-width="2"/>`);
    for (const w of [s.whiskerLow, s.whiskerHigh]) out.push(`<line x1="${cx - bw / 4}" x2="${cx + bw / 4}" y1="${y(w)}" y2="${y(w)}" stroke="#1d2330"/>`);
    for (const o of s.outliers) out.push(`<circle cx="${cx}" cy="${y(o)}" r="3" fill="none" stroke="#1d2330"/>`);
    out.push(`<text x="${cx}" y="${height - 4}" text-anchor="middle" font-size="10" fill="#555">n=${s.n}</text>`);
    out.push('</g>');
  });
  out.push('</svg>');
  return out.join('');
}

// sessions (GET /api/studies/{id}/sessions) grouped by condition:
// {pickups: [{name, values}], placementRate: [{name, values}]}. A participant
// with no placement has no placement rate (left out, not counted as 0).
export function measuresByCondition(sessions, conditions) {
  const pickups = [];
  const placementRate = [];
  for (const c of conditions) {
    const mine = sessions.filter((s) => s.condition_id === c.id && s.status !== 'active');
    pickups.push({ name: c.name, values: mine.map((s) => s.measures?.successful_pickups ?? 0) });
    placementRate.push({
      name: c.name,
      values: mine
        .map((s) => {
          const m = s.measures || {};
          const n = (m.successful_placements ?? 0) + (m.failed_placements ?? 0);
          return n > 0 ? m.successful_placements / n : NaN;
        })
        .filter(Number.isFinite),
    });
  }
  return { pickups, placementRate };
}
