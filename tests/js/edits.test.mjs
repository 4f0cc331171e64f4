// The user's edits as ops (web_static/js/annotate/edits.js).
import assert from "node:assert/strict";
import { test } from "node:test";

import { applyOp, clone, findAnn, setAnn } from "../../web_static/js/annotate/document.js";
import * as edits from "../../web_static/js/annotate/edits.js";

const META = { width: 1000, height: 500, fps: 10 };
const docWith = (...anns) => {
  const doc = { version: 1, images: [], annotations: [], target_track_id: null };
  for (const [frame, track, keypoints, extra] of anns) setAnn(doc, META, frame, track, { keypoints, keyframe: true, out_of_view: false, ...extra });
  return doc;
};

test("placing a joint takes u modulo W, rounds to 2 decimals and keeps an occluded joint occluded", () => {
  const doc = docWith([0, 1, [10, 10, 2, 20, 20, 1, 0, 0, 0]]);
  const op = edits.placeJoint(doc, 0, 1, 1, 1003.456, 77.014, META.width);
  const [it] = op.items;
  assert.deepEqual(it.after.keypoints, [10, 10, 2, 3.46, 77.01, 1, 0, 0, 0]);
  assert.deepEqual(it.before.keypoints, [10, 10, 2, 20, 20, 1, 0, 0, 0]);
  assert.deepEqual(findAnn(doc, 0, 1).keypoints, it.before.keypoints, "the document itself is not changed");
  const fresh = edits.placeJoint(doc, 5, 2, 0, -10, 5, META.width).items[0];
  assert.equal(fresh.before, null);
  assert.deepEqual(fresh.after.keypoints.slice(0, 3), [990, 5, 2]);
});

test("an edited interpolation becomes a keyframe", () => {
  const doc = docWith([3, 1, [1, 1, 2, 0, 0, 0, 0, 0, 0], { keyframe: false }]);
  assert.equal(edits.toggleOccluded(doc, 3, 1, 0).items[0].after.keyframe, true);
});

test("occluded toggles 2 ⇄ 1 on a labelled joint only", () => {
  const doc = docWith([0, 1, [1, 1, 2, 0, 0, 0, 0, 0, 0]]);
  assert.equal(edits.toggleOccluded(doc, 0, 1, 0).items[0].after.keypoints[2], 1);
  assert.equal(edits.toggleOccluded(doc, 0, 1, 1), null);
  assert.equal(edits.toggleOccluded(doc, 0, 1, -1), null);
  assert.equal(edits.toggleOccluded(doc, 1, 1, 0), null);
});

test("out of view clears the joints; toggled again the person is in view with none", () => {
  const doc = docWith([0, 1, [1, 1, 2, 2, 2, 2, 3, 3, 2]]);
  const op = edits.toggleOutOfView(doc, 0, 1);
  assert.deepEqual(op.items[0].after.keypoints, [0, 0, 0, 0, 0, 0, 0, 0, 0]);
  assert.equal(op.items[0].after.out_of_view, true);
  applyOp(doc, META, op);
  assert.equal(edits.toggleOutOfView(doc, 0, 1).items[0].after.out_of_view, false);
});

test("delete removes the joint, or the person when asked, when nothing is left, or with no joint selected", () => {
  const doc = docWith([0, 1, [1, 1, 2, 2, 2, 2, 0, 0, 0]]);
  const one = edits.deletion(doc, 0, 1, 1, false);
  assert.deepEqual(one.op.items[0].after.keypoints, [1, 1, 2, 0, 0, 0, 0, 0, 0]);
  assert.equal(one.joint, 1); // the next click places the deleted joint again
  assert.equal(edits.deletion(doc, 0, 1, 1, true).op.items[0].after, null);
  assert.equal(edits.deletion(doc, 0, 1, -1, false).op.items[0].after, null);
  const last = docWith([0, 1, [1, 1, 2, 0, 0, 0, 0, 0, 0]]);
  const gone = edits.deletion(last, 0, 1, 0, false);
  assert.equal(gone.op.items[0].after, null);
  assert.equal(gone.joint, 0);
  assert.equal(edits.deletion(last, 9, 1, 0, false), null);
});

test("the first person annotated becomes the target, and only then", () => {
  const doc = docWith();
  const op = edits.withDefaultTarget(doc, edits.placeJoint(doc, 0, 4, 0, 1, 1, META.width));
  assert.deepEqual(op.target, { before: null, after: 4 });
  doc.target_track_id = 4;
  assert.equal("target" in edits.withDefaultTarget(doc, edits.placeJoint(doc, 0, 5, 0, 1, 1, META.width)), false);
  assert.equal(edits.targetChange(doc, 4), null);
  assert.deepEqual(edits.targetChange(doc, 5), { items: [], target: { before: 4, after: 5 } });
});

test("accepting a proposal keeps the annotation's id and copies the keypoints", () => {
  const doc = docWith([2, 1, [1, 1, 2, 0, 0, 0, 0, 0, 0]]);
  const proposal = { track_id: 7, keypoints: [5, 6, 2, 7, 8, 2, 9, 10, 2] };
  const after = edits.acceptance(doc, 2, 1, proposal).items[0].after;
  assert.deepEqual(after, { keypoints: proposal.keypoints, keyframe: true, out_of_view: false, id: findAnn(doc, 2, 1).id });
  assert.notEqual(after.keypoints, proposal.keypoints);
});

test("the difference of two documents is one op that turns the first into the second", () => {
  const now = docWith([10, 1, [0, 0, 2, 0, 0, 0, 0, 0, 0]], [20, 1, [10, 0, 2, 0, 0, 0, 0, 0, 0]], [20, 2, [5, 5, 2, 0, 0, 0, 0, 0, 0]]);
  const next = clone(now);
  next.annotations = next.annotations.filter((a) => a.track_id !== 2); // gone
  next.annotations[0].keypoints[0] = 0.004; // within the file's rounding: the same
  next.annotations.push({ image_id: 15, track_id: 1, keypoints: [5, 0, 2, 0, 0, 0, 0, 0, 0], keyframe: false, out_of_view: false, id: 99 });
  const op = edits.difference(now, next);
  assert.deepEqual(op.items.map((it) => [it.frame, it.track, it.after && it.after.keyframe]).sort(), [[15, 1, false], [20, 2, null]]);
  assert.equal(op.items.find((it) => it.frame === 15).after.id, 0); // a new one gets a fresh id
  applyOp(now, META, op);
  const key = (d) => d.annotations.map((a) => `${a.image_id}/${a.track_id}/${a.keypoints[0]}`).sort();
  assert.deepEqual(key(now), ["10/1/0", "15/1/5", "20/1/10"]);
});
