// The live view's pure modules: keys, the people of a frame (picking, cycling, the inspector's
// figures), the transport's readout and marks, and the words on the screen.
import assert from "node:assert/strict";
import { test } from "node:test";

import { shortcut } from "../../web_static/js/viewer/keys.js";
import { clock, marks, readout } from "../../web_static/js/viewer/timeline.js";
import { covarianceAxes, cycle, describe, rangeBearing, trackAt } from "../../web_static/js/viewer/tracks.js";
import { sceneSentence, stageName } from "../../web_static/js/viewer/words.js";

const key = (k, mods = {}) => shortcut({ key: k, shiftKey: false, ctrlKey: false, metaKey: false, altKey: false, ...mods });

test("keys: space plays, arrows step (Shift: 10), Tab selects, T hands the target over, L and ? toggle", () => {
  assert.deepEqual(key(" "), ["play"]);
  assert.deepEqual(key("ArrowRight"), ["step", 1]);
  assert.deepEqual(key("ArrowLeft", { shiftKey: true }), ["step", -10]);
  assert.deepEqual(key("Home"), ["first"]);
  assert.deepEqual(key("r"), ["loop"]);
  assert.deepEqual(key("Tab"), ["select", 1]);
  assert.deepEqual(key("Tab", { shiftKey: true }), ["select", -1]);
  assert.deepEqual(key("t"), ["makeTarget"]);
  assert.deepEqual(key("T", { shiftKey: true }), ["releaseTarget"]);
  assert.deepEqual(key("L"), ["legend"]);
  assert.deepEqual(key("?", { shiftKey: true }), ["help"]);
  assert.deepEqual(key("Escape"), ["escape"]);
  assert.equal(key("r", { ctrlKey: true }), null); // the browser's reload
  assert.equal(key("x"), null);
});

test("range and bearing of a robot-frame point: ρ = √(x²+y²), θ = atan2(y, x), left positive", () => {
  const { range, bearing } = rangeBearing(3, 4);
  assert.equal(range, 5);
  assert.ok(Math.abs(bearing - 53.1301) < 1e-3);
  assert.equal(rangeBearing(0, -2).bearing, -90);
});

test("a click picks the person whose box holds it, across the seam too; nobody off everyone", () => {
  const W = 1000;
  const tracks = [
    { id: 1, box: [100, 200, 140, 400], neck: [120, 230], ankle: [120, 390] },
    { id: 2, box: [980, 210, 1030, 420], neck: [5, 240], ankle: [1, 410] }, // wraps past the seam
    { id: 3, box: null, neck: [600, 250], ankle: [600, 380] }, // coasting: no box
  ];
  assert.equal(trackAt(tracks, 120, 300, W), 1);
  assert.equal(trackAt(tracks, 990, 300, W), 2);
  assert.equal(trackAt(tracks, 20, 300, W), 2); // the wrapped part, left of the seam
  assert.equal(trackAt(tracks, 605, 255, W), 3);
  assert.equal(trackAt(tracks, 400, 100, W), null);
  assert.equal(trackAt([], 1, 1, W), null);
});

test("Tab cycles through ids in order and wraps; the first when nothing is selected", () => {
  const tracks = [{ id: 7 }, { id: 2 }, { id: 5 }];
  assert.equal(cycle(tracks, null, 1), 2);
  assert.equal(cycle(tracks, null, -1), 7);
  assert.equal(cycle(tracks, 2, 1), 5);
  assert.equal(cycle(tracks, 7, 1), 2);
  assert.equal(cycle(tracks, 2, -1), 7);
  assert.equal(cycle([], 2, 1), null);
});

test("a covariance's 1σ axes and angle: the eigen-decomposition", () => {
  const e = covarianceAxes([[4, 0], [0, 1]]);
  assert.deepEqual([e.major, e.minor, e.angle], [2, 1, 0]);
  const r = covarianceAxes([[2.5, 1.5], [1.5, 2.5]]); // eigenvalues 4 and 1 along ±45°
  assert.ok(Math.abs(r.major - 2) < 1e-12 && Math.abs(r.minor - 1) < 1e-12 && Math.abs(r.angle - 45) < 1e-12);
});

test("the inspector's rows name the state, position, range, bearing, speed and the filter's figures", () => {
  const rows = Object.fromEntries(describe({ id: 4, is_target: false, confirmed: true, x: 3, y: -4, vx: 0.3, vy: 0.4,
    height: 1.42, age: 12, misses: 1, pos_var: 0.08 }).map(([k, v]) => [k, v]));
  assert.equal(rows.state, "confirmed");
  assert.equal(rows["range ρ"], "5.00 m");
  assert.equal(rows["bearing θ"], "-53.1°");
  assert.equal(rows.velocity, "0.50 m/s (vx 0.30, vy 0.40)");
  assert.equal(rows.age, "12 frames");
  assert.equal(rows.misses, "1");
  assert.equal(rows["position σ"], "0.20 m");
});

test("the readout gives frame and total, time and duration", () => {
  assert.equal(clock(75.25), "1:15.3");
  assert.equal(clock(4), "0:04.0");
  assert.equal(readout(120, 450, 30), "frame 120 / 449 · 0:04.0 / 0:15.0");
  assert.equal(readout(7, null, null), "frame 7");
  assert.equal(readout(null, 10, 10), "–");
});

test("the seek bar marks the timeline's events and the annotated keyframes", () => {
  const m = marks({ events: [{ frame: 8, kind: "lost" }, { frame: 12, kind: "id_change" }, { frame: 20, kind: "handover" }],
    keyframes: [0, 15] });
  assert.deepEqual(m.map((x) => [x.frame, x.kind]), [[8, "lost"], [12, "id_change"], [20, "handover"], [0, "keyframe"], [15, "keyframe"]]);
  assert.deepEqual(marks(null), []);
});

test("words: timing stages and the 3D counters in plain language, the code's name kept", () => {
  assert.deepEqual(stageName("detect_merge"), ["duplicate removal (people seen by two tiles)", "detect_merge"]);
  assert.deepEqual(stageName("something_new"), ["something_new", "something_new"]);
  assert.equal(sceneSentence(40, 0, 2.5), "40 frames drawn, 2.5 ms each");
  assert.match(sceneSentence(40, 3, 2.5), /3 not drawn because a newer one had already arrived/);
});
