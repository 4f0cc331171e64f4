// Where a person is between two of their keyframes, before `I` fills the gap: the ghost the
// canvas draws. Pure, and the same formula as the server's interpolation
// (pipeline/annotation_tools.py), with s = (f − f_a) / (f_b − f_a):
//   u = (u_a + s · du_wrap(u_b, u_a)) mod W    (the short way round the cylinder)
//   v = v_a + s · (v_b − v_a),   visibility = min(vis_a, vis_b)
// A gap next to an out-of-view keyframe has no ghost: the person left the image.

import { mod } from "./cylinder.js";
import { findAnn, visibility } from "./document.js";

/** Signed shortest column difference u1 − u2, in [−W/2, W/2). */
export const duWrap = (u1, u2, W) => mod(u1 - u2 + W / 2, W) - W / 2;

/** The nearest keyframes of `track` before and after `frame` ({before, after}, either null). */
export function bracketingKeyframes(doc, track, frame) {
  let before = null, after = null;
  for (const a of doc.annotations) {
    if (a.track_id !== track || !a.keyframe) continue;
    if (a.image_id < frame && (!before || a.image_id > before.image_id)) before = a;
    if (a.image_id > frame && (!after || a.image_id < after.image_id)) after = a;
  }
  return { before, after };
}

/** The interpolated annotation of `track` at `frame` (keyframe: false, ghost: true), or null when
 *  the frame has one already or is not between two in-view keyframes. */
export function ghostAt(doc, track, frame, W) {
  if (!doc || findAnn(doc, frame, track)) return null;
  const { before: a, after: b } = bracketingKeyframes(doc, track, frame);
  if (!a || !b || a.out_of_view || b.out_of_view) return null;
  const s = (frame - a.image_id) / (b.image_id - a.image_id);
  const keypoints = [];
  for (let j = 0; j < 3; j++) {
    const va = visibility(a, j), vb = visibility(b, j);
    if (!va || !vb) { keypoints.push(0, 0, 0); continue; }
    const [ua, pa] = [a.keypoints[j * 3], a.keypoints[j * 3 + 1]];
    const [ub, pb] = [b.keypoints[j * 3], b.keypoints[j * 3 + 1]];
    keypoints.push(mod(ua + s * duWrap(ub, ua, W), W), pa + s * (pb - pa), Math.min(va, vb));
  }
  if (keypoints.every((x) => x === 0)) return null;
  return { image_id: frame, track_id: track, keypoints, keyframe: false, out_of_view: false, ghost: true };
}
