// The editing actions: each builds an op (edits.js), applies it, records it for undo and queues
// it for saving. `app` is the panel's context {S, api, save, canvas, render} (main.js).

import { applyOp, findAnn, nextJointAfter, trackIds } from "./document.js";
import * as edits from "./edits.js";
import { record, redoStep, undoStep } from "./history.js";
import { hint } from "./status.js";

/** The current person's annotation in the current frame, or null. */
export const currentAnn = (S) => (S.doc ? findAnn(S.doc, S.frame, S.track) : null);

/** Apply op at once and queue its save; undo and redo pass fromHistory (they keep the stacks). */
export function commit(app, op, { fromHistory = false } = {}) {
  const { S } = app;
  if (!S.doc) return;
  if (!fromHistory) edits.withDefaultTarget(S.doc, op);
  applyOp(S.doc, S.meta, op);
  if (!fromHistory) record(S, op);
  S.pending.push(op);
  app.save.flush();
  app.render();
}

export function placeJoint(app, j, u, v) {
  const { S } = app;
  commit(app, edits.placeJoint(S.doc, S.frame, S.track, j, u, v, S.meta.width));
  S.selJoint = j;
}

export function toggleOccluded(app) {
  const { S } = app;
  const op = edits.toggleOccluded(S.doc, S.frame, S.track, S.selJoint >= 0 ? S.selJoint : S.joint);
  if (!op) return hint(S, "select a labelled joint first (click it or press 1/2/3)");
  commit(app, op);
}

export function toggleOutOfView(app) {
  const { S } = app;
  commit(app, edits.toggleOutOfView(S.doc, S.frame, S.track));
  S.joint = 0;
}

export function deleteSelected(app, whole) {
  const { S } = app;
  const d = edits.deletion(S.doc, S.frame, S.track, S.selJoint, whole);
  if (!d) return;
  commit(app, d.op);
  S.joint = d.joint;
  S.selJoint = -1;
  app.render();
}

export function makeTarget(app, track) {
  const { S } = app;
  if (!S.doc) return;
  const op = edits.targetChange(S.doc, track);
  if (op) commit(app, op);
}

export function undo(app) {
  const op = undoStep(app.S);
  if (!op) return hint(app.S, "nothing to undo");
  commit(app, op, { fromHistory: true });
}

export function redo(app) {
  const op = redoStep(app.S);
  if (!op) return hint(app.S, "nothing to redo");
  commit(app, op, { fromHistory: true });
}

export function selectTrack(app, t) {
  const { S } = app;
  S.track = t;
  S.joint = nextJointAfter(currentAnn(S), -1);
  S.selJoint = -1;
  app.render();
}

/** A new track ID above every one in use; the target too if there is none yet. */
export function newPerson(app) {
  const { S } = app;
  const ids = trackIds(S.doc, S.track);
  selectTrack(app, ids.length ? Math.max(...ids) + 1 : 1);
  if (S.doc && S.doc.target_track_id == null) makeTarget(app, S.track);
}

export function nextPerson(app, dir) {
  const { S } = app;
  const ids = trackIds(S.doc, S.track);
  selectTrack(app, ids[(ids.indexOf(S.track) + (dir < 0 ? ids.length - 1 : 1)) % ids.length]);
}
