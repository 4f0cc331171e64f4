// The annotation document and its ops (web_static/js/annotate/document.js, history.js).
import assert from "node:assert/strict";
import { test } from "node:test";

import { applyOp, clone, findAnn, framesSummary, inverse, neighbourKeyframe, nextJointAfter, setAnn, trackIds }
  from "../../web_static/js/annotate/document.js";
import { record, redoStep, undoStep } from "../../web_static/js/annotate/history.js";

const META = { width: 1000, height: 500, fps: 3 };
const kp = (...xs) => xs; // 9 numbers: u, v, visibility per joint
const emptyDoc = () => ({ version: 1, images: [], annotations: [], target_track_id: null });

test("setAnn stores a copy with the fields the server derives, and an images entry", () => {
  const doc = emptyDoc();
  const ann = { keypoints: kp(1, 2, 2, 3, 4, 1, 0, 0, 0), keyframe: true, out_of_view: false };
  setAnn(doc, META, 7, 2, ann);
  const a = findAnn(doc, 7, 2);
  assert.notEqual(a, ann);
  assert.deepEqual([a.image_id, a.track_id, a.num_keypoints, a.is_target, a.id], [7, 2, 2, false, 1]);
  assert.deepEqual(doc.images, [{ id: 7, frame: 7, width: 1000, height: 500, t: 2.33 }]);
  setAnn(doc, META, 3, 2, ann);
  assert.deepEqual(doc.images.map((im) => im.id), [3, 7]); // kept in frame order
  assert.equal(findAnn(doc, 3, 2).id, 2); // a fresh id above the others
  setAnn(doc, META, 7, 2, null);
  assert.equal(findAnn(doc, 7, 2), null);
  assert.equal(doc.annotations.length, 1);
});

test("an op and its inverse leave the document as it was, target included", () => {
  const doc = emptyDoc();
  setAnn(doc, META, 0, 1, { keypoints: kp(5, 5, 2, 0, 0, 0, 0, 0, 0), keyframe: true, out_of_view: false });
  const start = clone(doc);
  const op = {
    items: [
      { frame: 0, track: 1, before: clone(findAnn(doc, 0, 1)), after: { ...clone(findAnn(doc, 0, 1)), keypoints: kp(6, 6, 2, 0, 0, 0, 0, 0, 0) } },
      { frame: 4, track: 3, before: null, after: { keypoints: kp(1, 1, 2, 2, 2, 2, 3, 3, 2), keyframe: true, out_of_view: false } },
    ],
    target: { before: null, after: 3 },
  };
  applyOp(doc, META, op);
  assert.equal(doc.target_track_id, 3);
  assert.equal(findAnn(doc, 4, 3).is_target, true);
  assert.deepEqual(findAnn(doc, 0, 1).keypoints, kp(6, 6, 2, 0, 0, 0, 0, 0, 0));
  applyOp(doc, META, inverse(op));
  assert.equal(doc.target_track_id, null);
  assert.deepEqual(doc.annotations, start.annotations);
});

test("undo gives the inverse of the last edit, redo the edit again; a new edit clears redo", () => {
  const stacks = { undo: [], redo: [] };
  const a = { items: [{ frame: 0, track: 1, before: null, after: { keypoints: [] } }] };
  const b = { items: [], target: { before: null, after: 1 } };
  record(stacks, a);
  record(stacks, b);
  assert.deepEqual(undoStep(stacks), { items: [], target: { before: 1, after: null } });
  assert.deepEqual(undoStep(stacks), inverse(a));
  assert.equal(undoStep(stacks), null);
  assert.equal(redoStep(stacks), a);
  record(stacks, b);
  assert.equal(redoStep(stacks), null);
  assert.deepEqual(stacks.undo, [a, b]);
});

test("track ids: everyone annotated, the target and the current person, ascending", () => {
  const doc = emptyDoc();
  setAnn(doc, META, 0, 4, { keypoints: kp(0, 0, 2, 0, 0, 0, 0, 0, 0) });
  doc.target_track_id = 9;
  assert.deepEqual(trackIds(doc, 2), [2, 4, 9]);
  assert.deepEqual(trackIds(null, 5), [5]);
});

test("the next joint to place skips labelled ones and ends the sequence with -1", () => {
  assert.equal(nextJointAfter(null, -1), 0);
  const a = { keypoints: kp(1, 1, 2, 0, 0, 0, 3, 3, 1) };
  assert.equal(nextJointAfter(a, -1), 1);
  assert.equal(nextJointAfter(a, 1), -1);
  assert.equal(nextJointAfter({ keypoints: kp(0, 0, 0, 1, 1, 2, 1, 1, 2) }, -1), 0);
});

test("keyframe jumps and the frame summary ignore interpolations for 'key'", () => {
  const doc = emptyDoc();
  for (const [f, key] of [[2, true], [5, false], [9, true]]) setAnn(doc, META, f, 1, { keypoints: kp(0, 0, 2, 0, 0, 0, 0, 0, 0), keyframe: key });
  setAnn(doc, META, 4, 2, { keypoints: kp(0, 0, 2, 0, 0, 0, 0, 0, 0), keyframe: true });
  assert.equal(neighbourKeyframe(doc, 1, 2, 1), 9);
  assert.equal(neighbourKeyframe(doc, 1, 9, -1), 2);
  assert.equal(neighbourKeyframe(doc, 1, 9, 1), null);
  const { frames, keyFrames, byFrame } = framesSummary(doc);
  assert.deepEqual(frames, [2, 4, 5, 9]);
  assert.deepEqual(keyFrames, [2, 4, 9]);
  assert.equal(byFrame.get(5)[0].track_id, 1);
});
