// The annotation document (the server's COCO-keypoints JSON, docs/panel.md) and its pure
// operations. No DOM, so tests run it in Node.
//
// An edit is an op {items: [{frame, track, before, after}], target?: {before, after}} that sets
// whole person-in-frame annotations (after = null deletes one). Ops replay onto any version of
// the document, which is what lets a stale tab re-apply its edits to the server's copy (409).

export const JOINT_LABEL = ["N", "L", "R"];
export const JOINT_NAME = ["neck", "left ankle", "right ankle"];
export const NO_KEYPOINTS = () => [0, 0, 0, 0, 0, 0, 0, 0, 0];

export const round2 = (x) => Math.round(x * 100) / 100;
export const clone = (x) => (x == null ? x : JSON.parse(JSON.stringify(x)));

/** COCO visibility of joint j: 0 not labelled, 1 occluded, 2 visible. */
export const visibility = (ann, j) => ann.keypoints[j * 3 + 2];

export function findAnn(doc, frame, track) {
  return doc.annotations.find((a) => a.image_id === frame && a.track_id === track) || null;
}

export function blankAnn() {
  return { keypoints: NO_KEYPOINTS(), keyframe: true, out_of_view: false };
}

/** Replace (ann) or delete (null) the annotation of `track` in `frame`. The stored copy gets the
 *  derived fields the server also derives (is_target, num_keypoints, a fresh id), and the frame
 *  an images entry sized by `meta` ({width, height, fps}) if it had none. */
export function setAnn(doc, meta, frame, track, ann) {
  doc.annotations = doc.annotations.filter((a) => !(a.image_id === frame && a.track_id === track));
  if (!ann) return;
  const a = clone(ann);
  a.image_id = frame;
  a.track_id = track;
  a.is_target = doc.target_track_id != null && track === doc.target_track_id;
  a.num_keypoints = [0, 1, 2].filter((j) => visibility(a, j) > 0).length;
  if (!a.id) a.id = doc.annotations.reduce((m, b) => Math.max(m, b.id || 0), 0) + 1;
  doc.annotations.push(a);
  if (!doc.images.some((im) => im.id === frame)) {
    doc.images.push({ id: frame, frame, width: meta.width, height: meta.height,
      t: meta.fps ? round2(frame / meta.fps) : undefined });
    doc.images.sort((p, q) => p.id - q.id);
  }
}

export function setTarget(doc, track) {
  doc.target_track_id = track;
  for (const a of doc.annotations) a.is_target = track != null && a.track_id === track;
}

export function applyOp(doc, meta, op) {
  if ("target" in op) setTarget(doc, op.target.after);
  for (const it of op.items || []) setAnn(doc, meta, it.frame, it.track, it.after);
}

/** The op that undoes `op` (before and after swapped). */
export function inverse(op) {
  const inv = { items: (op.items || []).map((it) => ({ frame: it.frame, track: it.track, before: it.after, after: it.before })) };
  if ("target" in op) inv.target = { before: op.target.after, after: op.target.before };
  return inv;
}

/** Every person in the document, plus the target and the one being edited, ascending. */
export function trackIds(doc, current) {
  const ids = new Set(doc ? doc.annotations.map((a) => a.track_id) : []);
  if (doc && doc.target_track_id != null) ids.add(doc.target_track_id);
  ids.add(current);
  return [...ids].sort((a, b) => a - b);
}

/** The joint the next click places after joint j: the next unlabelled one, or -1 when the
 *  sequence neck → left ankle → right ankle is done. */
export function nextJointAfter(ann, j) {
  for (let k = j + 1; k < 3; k++) if (!ann || visibility(ann, k) === 0) return k;
  return -1;
}

/** The nearest keyframe of `track` after (dir > 0) or before (dir < 0) `frame`, or null. */
export function neighbourKeyframe(doc, track, frame, dir) {
  const frames = [...new Set(doc.annotations.filter((a) => a.track_id === track && a.keyframe).map((a) => a.image_id))]
    .sort((a, b) => a - b);
  const f = dir > 0 ? frames.find((x) => x > frame) : [...frames].reverse().find((x) => x < frame);
  return f == null ? null : f;
}

/** The annotations grouped by frame, and which frames hold a keyframe, both ascending. */
export function framesSummary(doc) {
  const byFrame = new Map();
  for (const b of doc.annotations) {
    if (!byFrame.has(b.image_id)) byFrame.set(b.image_id, []);
    byFrame.get(b.image_id).push(b);
  }
  const frames = [...byFrame.keys()].sort((p, q) => p - q);
  const keyFrames = frames.filter((f) => byFrame.get(f).some((b) => b.keyframe));
  return { byFrame, frames, keyFrames };
}
