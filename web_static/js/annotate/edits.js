// The user's edits as ops (document.js), built from the document without changing it. Pure: the
// panel applies and saves what these return; null means "nothing to do".

import { mod } from "./cylinder.js";
import { NO_KEYPOINTS, blankAnn, clone, findAnn, round2, visibility } from "./document.js";

/** The first person annotated becomes the target until the user says otherwise (T): the op
 *  gets a target change when the document has no target and the op sets somebody. */
export function withDefaultTarget(doc, op) {
  if (doc.target_track_id == null && !("target" in op)) {
    const first = (op.items || []).find((it) => it.after);
    if (first) op.target = { before: null, after: first.track };
  }
  return op;
}

/** An edit of one person in one frame: `mutate` changes a copy of their annotation (a blank one
 *  if there is none) and may return false to cancel. An edited interpolation becomes a keyframe. */
export function personEdit(doc, frame, track, mutate) {
  const before = findAnn(doc, frame, track);
  const after = before ? clone(before) : blankAnn();
  if (mutate(after) === false) return null;
  after.keyframe = true;
  return { items: [{ frame, track, before: clone(before), after }] };
}

/** Put joint j at (u, v), u taken modulo W; an occluded joint stays occluded when moved. */
export function placeJoint(doc, frame, track, j, u, v, W) {
  return personEdit(doc, frame, track, (a) => {
    const vis = visibility(a, j) === 1 ? 1 : 2;
    a.keypoints.splice(j * 3, 3, round2(mod(u, W)), round2(v), vis);
    a.out_of_view = false;
  });
}

/** Joint j occluded ⇄ visible, or null when j is not labelled in this frame. */
export function toggleOccluded(doc, frame, track, j) {
  const a = findAnn(doc, frame, track);
  if (j < 0 || !a || visibility(a, j) === 0) return null;
  return personEdit(doc, frame, track, (b) => { b.keypoints[j * 3 + 2] = visibility(b, j) === 1 ? 2 : 1; });
}

/** The person out of view in this frame (their joints cleared) ⇄ in view again. */
export function toggleOutOfView(doc, frame, track) {
  return personEdit(doc, frame, track, (a) => {
    a.out_of_view = !a.out_of_view;
    if (a.out_of_view) a.keypoints = NO_KEYPOINTS();
  });
}

/** Delete joint j (or the whole person: `whole`, j < 0, or nothing left). Returns the op and
 *  the joint the next click should place, or null when there is nobody to delete. */
export function deletion(doc, frame, track, j, whole) {
  const a = findAnn(doc, frame, track);
  if (!a) return null;
  const after = clone(a);
  if (!whole && j >= 0) after.keypoints.splice(j * 3, 3, 0, 0, 0);
  const empty = [0, 1, 2].every((k) => visibility(after, k) === 0) && !after.out_of_view;
  if (whole || j < 0 || empty) return { op: { items: [{ frame, track, before: clone(a), after: null }] }, joint: 0 };
  after.keyframe = true;
  return { op: { items: [{ frame, track, before: clone(a), after }] }, joint: j };
}

/** Make `track` the target, or null when it is already. */
export function targetChange(doc, track) {
  if (doc.target_track_id === track) return null;
  return { items: [], target: { before: doc.target_track_id, after: track } };
}

/** A tracker proposal ({keypoints}) accepted as this person's keyframe (keeping the id). */
export function acceptance(doc, frame, track, proposal) {
  const before = findAnn(doc, frame, track);
  const after = { keypoints: proposal.keypoints.slice(), keyframe: true, out_of_view: false, id: before ? before.id : 0 };
  return { items: [{ frame, track, before: clone(before), after }] };
}

/** A joint dragged from `before` to where the live annotation `moved` has it, as one op. */
export function move(frame, track, before, moved) {
  const after = clone(moved);
  after.keyframe = true;
  return { items: [{ frame, track, before, after }] };
}

/** The difference between two documents as one op, so the server's interpolation is undoable.
 *  Keypoints closer than 0.006 px count as equal (the file keeps two decimals). */
export function difference(now, next) {
  const key = (a) => `${a.image_id}/${a.track_id}`;
  const was = new Map(now.annotations.map((a) => [key(a), a]));
  const will = new Map(next.annotations.map((a) => [key(a), a]));
  const same = (a, b) => a && b && a.keyframe === b.keyframe && a.out_of_view === b.out_of_view &&
    a.keypoints.every((x, i) => Math.abs(x - b.keypoints[i]) < 0.006);
  const items = [];
  for (const k of new Set([...was.keys(), ...will.keys()])) {
    const a = was.get(k), b = will.get(k);
    if (same(a, b)) continue;
    const [frame, track] = k.split("/").map(Number);
    items.push({ frame, track, before: clone(a) || null, after: b ? { ...clone(b), id: a ? a.id : 0 } : null });
  }
  return { items };
}

/** The person's annotation in `frame` copied to the next `n` frames (up to `last`), each a
 *  keyframe (CVAT's propagate); null when there is nothing to copy. */
export function propagation(doc, frame, track, n, last) {
  const src = findAnn(doc, frame, track);
  if (!src || n < 1) return null;
  const items = [];
  for (let f = frame + 1; f <= Math.min(frame + n, last); f++) {
    const before = findAnn(doc, f, track);
    items.push({ frame: f, track, before: clone(before),
      after: { keypoints: src.keypoints.slice(), keyframe: true, out_of_view: !!src.out_of_view, id: before ? before.id : 0 } });
  }
  return items.length ? { items } : null;
}

/** Tracker proposals of several frames ([{image_id, keypoints}]) accepted at once as this
 *  person's keyframes: one op, one undo. */
export function rangeAcceptance(doc, track, proposals) {
  const items = proposals.map((p) => {
    const before = findAnn(doc, p.image_id, track);
    return { frame: p.image_id, track, before: clone(before),
      after: { keypoints: p.keypoints.slice(), keyframe: true, out_of_view: false, id: before ? before.id : 0 } };
  });
  return items.length ? { items } : null;
}
