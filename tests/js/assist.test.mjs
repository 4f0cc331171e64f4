// The panel's throughput tools, pure parts: the ghost between keyframes (the server's
// interpolation formula), propagate, accepting a range, and labels that never overlap.
import assert from "node:assert/strict";
import { test } from "node:test";

import { propagation, rangeAcceptance } from "../../web_static/js/annotate/edits.js";
import { duWrap, ghostAt } from "../../web_static/js/annotate/interp.js";
import { shortcut } from "../../web_static/js/annotate/keymap.js";
import { placeLabels } from "../../web_static/js/annotate/labels.js";

const ann = (frame, kp, extra = {}) => ({ image_id: frame, track_id: 1, keypoints: kp, keyframe: true, out_of_view: false, ...extra });
const doc = (annotations) => ({ annotations, images: [], target_track_id: 1 });

test("du_wrap is the short way round: u1 − u2 in [−W/2, W/2)", () => {
  assert.equal(duWrap(10, 990, 1000), 20);
  assert.equal(duWrap(990, 10, 1000), -20);
  assert.equal(duWrap(600, 100, 1000), -500);
});

test("the ghost: linear in v, the short way round in u (across the seam), visibility the lower", () => {
  const d = doc([ann(0, [990, 100, 2, 980, 300, 2, 0, 0, 0]), ann(10, [30, 200, 1, 20, 400, 2, 5, 5, 2])]);
  const g = ghostAt(d, 1, 5, 1000);
  assert.deepEqual(g.keypoints, [10, 150, 1, 0, 350, 2, 0, 0, 0]);
  assert.equal(g.keyframe, false);
  assert.equal(ghostAt(d, 1, 0, 1000), null); // a keyframe, not a gap
  assert.equal(ghostAt(d, 1, 12, 1000), null); // after the last keyframe
  assert.equal(ghostAt(d, 2, 5, 1000), null); // somebody else
});

test("no ghost next to an out-of-view keyframe, nor where an interpolation is saved already", () => {
  const d = doc([ann(0, [1, 1, 2, 1, 2, 2, 1, 2, 2]), ann(10, [0, 0, 0, 0, 0, 0, 0, 0, 0], { out_of_view: true })]);
  assert.equal(ghostAt(d, 1, 5, 100), null);
  const e = doc([ann(0, [1, 1, 2, 1, 2, 2, 1, 2, 2]), ann(4, [2, 2, 2, 2, 3, 2, 2, 3, 2], { keyframe: false }), ann(10, [3, 3, 2, 3, 4, 2, 3, 4, 2])]);
  assert.equal(ghostAt(e, 1, 4, 100), null);
  assert.ok(ghostAt(e, 1, 5, 100)); // the saved interpolation is no keyframe: the gap is still 0..10
});

test("propagate copies a person's points to the next n frames as keyframes, cut at the last frame", () => {
  const d = doc([ann(7, [5, 6, 2, 7, 8, 2, 9, 10, 1]), ann(9, [1, 1, 2, 1, 1, 2, 1, 1, 2], { id: 42 })]);
  const op = propagation(d, 7, 1, 5, 10);
  assert.deepEqual(op.items.map((it) => it.frame), [8, 9, 10]);
  assert.ok(op.items.every((it) => it.after.keyframe && it.after.keypoints.join() === "5,6,2,7,8,2,9,10,1"));
  assert.equal(op.items[1].after.id, 42); // the replaced entry keeps its id
  assert.equal(op.items[1].before.id, 42); // and undo brings it back
  assert.equal(propagation(d, 3, 1, 5, 10), null);
});

test("a range of proposals becomes one op of keyframes", () => {
  const d = doc([]);
  const op = rangeAcceptance(d, 1, [{ image_id: 0, keypoints: [1, 2, 2, 3, 4, 2, 5, 6, 2] }, { image_id: 10, keypoints: [7, 8, 2, 9, 9, 2, 9, 9, 2] }]);
  assert.deepEqual(op.items.map((it) => [it.frame, it.track, it.before, it.after.keyframe]), [[0, 1, null, true], [10, 1, null, true]]);
  assert.equal(rangeAcceptance(d, 1, []), null);
});

test("the panel's new keys: Shift+Enter, Ctrl+B, space, L", () => {
  const key = (k, mods = {}) => shortcut({ key: k, ctrlKey: false, metaKey: false, shiftKey: false, ...mods });
  assert.deepEqual(key("Enter"), ["acceptProposal"]);
  assert.deepEqual(key("Enter", { shiftKey: true }), ["acceptRange"]);
  assert.deepEqual(key("b", { ctrlKey: true }), ["propagate"]);
  assert.deepEqual(key(" "), ["play"]);
  assert.deepEqual(key("l"), ["legend"]);
});

test("labels: the first keeps its spot, one that would cover it moves up until it does not", () => {
  const placed = placeLabels([{ x: 0, y: 50, w: 40, h: 12 }, { x: 20, y: 50, w: 40, h: 12 }, { x: 30, y: 48, w: 40, h: 12 }, { x: 200, y: 50, w: 40, h: 12 }]);
  assert.deepEqual(placed.map((r) => r.y), [50, 36, 20, 50]); // the third clears the second: 48 − 2·14
});
