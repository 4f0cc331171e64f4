// The people of one frame result (tracks JSONL, DESIGN.md) as the inspector and the panorama's
// click see them. Pure: no DOM, so tests run it in Node.

export const mod = (a, n) => ((a % n) + n) % n;

/** Ground range ρ (m) and bearing θ (degrees, 0 = ahead, > 0 to the left) of a robot-frame point
 *  (x forward, y left): ρ = √(x² + y²), θ = atan2(y, x). */
export function rangeBearing(x, y) {
  return { range: Math.hypot(x, y), bearing: (Math.atan2(y, x) * 180) / Math.PI };
}

export function trackKind(t) {
  return t.is_target ? "target" : t.confirmed ? "confirmed" : "tentative";
}

// a click this close to a track's neck or ankle picks it when the track has no box (it coasts)
const POINT_PICK = 1 / 40; // of the width
const BOX_MARGIN = 1 / 200;

/** The id of the track under image point (u, v) in a frame W pixels wide, or null. Boxes wrap
 *  (u1 may exceed W); among several hits the one whose centre is nearest wins. */
export function trackAt(tracks, u, v, W) {
  let best = null, bestD = Infinity;
  const m = W * BOX_MARGIN;
  for (const t of tracks || []) {
    let d = Infinity;
    if (t.box) {
      const [u0, v0, u1, v1] = t.box;
      const du = mod(u - u0 + m, W); // u relative to the box's left edge, the short way round
      if (du <= u1 - u0 + 2 * m && v >= v0 - m && v <= v1 + m) {
        d = Math.hypot(du - m - (u1 - u0) / 2, v - (v0 + v1) / 2);
      }
    }
    for (const p of [t.neck, t.ankle]) {
      if (!p) continue;
      const du = Math.min(mod(u - p[0], W), mod(p[0] - u, W));
      const dp = Math.hypot(du, v - p[1]);
      if (dp <= W * POINT_PICK) d = Math.min(d, dp);
    }
    if (d < bestD) { best = t.id; bestD = d; }
  }
  return best;
}

/** The next (dir > 0) or previous track id after `current` in id order, wrapping; the first
 *  one when nothing is selected; null when the frame has nobody. */
export function cycle(tracks, current, dir) {
  const ids = (tracks || []).map((t) => t.id).sort((a, b) => a - b);
  if (!ids.length) return null;
  const i = ids.indexOf(current);
  if (i < 0) return dir < 0 ? ids[ids.length - 1] : ids[0];
  return ids[mod(i + (dir < 0 ? -1 : 1), ids.length)];
}

const f = (x, nd = 2) => (x == null || !Number.isFinite(x) ? "–" : Number(x).toFixed(nd));

/** 1σ semi-axes (m) and orientation (degrees) of a 2×2 covariance [[a, b], [b, c]]: the
 *  eigen-decomposition λ = (a + c)/2 ± √(((a − c)/2)² + b²), angle ½·atan2(2b, a − c). */
export function covarianceAxes(cov) {
  const [[a, b], [, c]] = cov;
  const mid = (a + c) / 2, r = Math.hypot((a - c) / 2, b);
  return { major: Math.sqrt(Math.max(mid + r, 0)), minor: Math.sqrt(Math.max(mid - r, 0)),
           angle: (Math.atan2(2 * b, a - c) * 90) / Math.PI };
}

/** The inspector's rows [label, value, title] for one track of a frame result. */
export function describe(t) {
  const { range, bearing } = rangeBearing(t.x, t.y);
  const speed = Math.hypot(t.vx, t.vy);
  const rows = [
    ["state", { target: "the target", confirmed: "confirmed", tentative: "tentative (not confirmed yet)" }[trackKind(t)],
      "confirmed: corrected by detections in more than 5 frames"],
    ["position", `x ${f(t.x)} m, y ${f(t.y)} m`, "robot frame: x ahead, y to the left"],
    ["range ρ", `${f(range)} m`, "ground distance from the robot"],
    ["bearing θ", `${f(bearing, 1)}°`, "0° = straight ahead, positive to the left (paper eq. 2)"],
    ["velocity", `${f(speed)} m/s (vx ${f(t.vx)}, vy ${f(t.vy)})`, "in the robot's axes"],
    ["neck height h_N", `${f(t.height)} m`, "estimated by the filter"],
  ];
  if (t.age != null) rows.push(["age", `${t.age} frames`, "frames since the track was born"]);
  if (t.misses != null) rows.push(["misses", `${t.misses}`, "frames in a row without a detection (the track coasts on its prediction)"]);
  if (t.cov) {
    const e = covarianceAxes(t.cov);
    rows.push(["position σ", `${f(e.major)} × ${f(e.minor)} m at ${f(e.angle, 0)}°`,
      "1σ axes of the position covariance; the 3D view draws the 2σ ellipse (86 % of the probability)"]);
  } else if (t.pos_var != null) {
    rows.push(["position σ", `${f(Math.sqrt(t.pos_var / 2))} m`, "√(trace of the position covariance / 2)"]);
  }
  if (t.target_confidence != null) rows.push(["target confidence", f(t.target_confidence), "appearance similarity × 0.9^misses"]);
  return rows;
}
