// The tracker's help with annotating: run it over the video, show its people in this frame as
// proposals to accept, interpolate between keyframes (on the server), and score against it.

import { clone, neighbourKeyframe } from "./document.js";
import { commit } from "./editing.js";
import { acceptance, difference, propagation, rangeAcceptance } from "./edits.js";
import { showScore } from "./score-panel.js";
import { $, hint, setStatus } from "./status.js";

const TRACK_POLL_MS = 1000;

const hasTrackerOutput = (meta) => !!(meta.tracks_file || meta.session);

/** Prefill and Accept work only with tracker output: a tracks file, or a session on the video. */
export function enableTrackerTools(S) {
  $("btn-prefill").disabled = $("btn-accept").disabled = $("auto-prefill").disabled = !hasTrackerOutput(S.meta);
}

export async function showProposals(app) {
  const { S } = app;
  if (!S.meta || !hasTrackerOutput(S.meta)) return hint(S, "no tracker output for this video: press Track");
  try {
    const p = await app.api.prefill(S.video, S.frame);
    if (p.frame !== S.frame) return; // the user moved on meanwhile
    S.proposals = p.people;
    const t = p.people.findIndex((a) => a.is_target);
    S.propIndex = t >= 0 ? t : 0;
    if (!p.people.length) hint(S, p.in_tracks ? "the tracker has nobody in this frame" : "this frame is not in the tracker's output");
  } catch (e) {
    hint(S, e.message);
  }
  app.render();
}

export function nextProposal(app) {
  const { S } = app;
  if (!S.proposals || !S.proposals.length) return;
  S.propIndex = (S.propIndex + 1) % S.proposals.length;
  app.render();
}

/** Enter: the highlighted proposal becomes the current person's keyframe; with no proposal
 *  shown, the ghost (the interpolated position) does. */
export function acceptProposal(app) {
  const { S } = app;
  if ((!S.proposals || !S.proposals.length) && S.ghost) {
    commit(app, acceptance(S.doc, S.frame, S.track, S.ghost));
    S.joint = -1;
    return hint(S, `frame ${S.frame}: the interpolated position is a keyframe now`);
  }
  if (!S.proposals || !S.proposals.length) return hint(S, "no proposal (press P first)");
  commit(app, acceptance(S.doc, S.frame, S.track, S.proposals[S.propIndex]));
  S.proposals = null;
  S.joint = -1;
  app.render();
}

/** Shift+Enter: the highlighted proposal's tracker track, every `step` frames from this frame to
 *  the current person's next keyframe (or, with none, to the end of the tracker's track), all
 *  accepted as the current person's keyframes in one undoable edit. */
export async function acceptRange(app) {
  const { S } = app;
  if (!S.proposals || !S.proposals.length) return hint(S, "no proposal (press P first)");
  const tracker = S.proposals[S.propIndex].track_id;
  const next = neighbourKeyframe(S.doc, S.track, S.frame, 1);
  const end = next == null ? S.meta.frames - 1 : next - 1;
  let got;
  try {
    got = await app.api.prefillTrack(S.video, tracker, S.frame, end, S.step);
  } catch (e) {
    return hint(S, e.message);
  }
  const op = rangeAcceptance(S.doc, S.track, got.people);
  if (!op) return hint(S, `the tracker has no track #${tracker} from frame ${S.frame} on`);
  commit(app, op);
  S.proposals = null;
  S.joint = -1;
  const until = next == null ? `the end of tracker track #${tracker} (frame ${got.last_frame})` : `the next keyframe (${next})`;
  hint(S, `${op.items.length} keyframes accepted, every ${S.step} frames up to ${until}: review them with space, then I`);
}

/** Ctrl+B: the current person's points copied to the next `step` frames (CVAT's propagate). */
export function propagate(app) {
  const { S } = app;
  if (!S.doc) return;
  const op = propagation(S.doc, S.frame, S.track, S.step, S.meta.frames - 1);
  if (!op) return hint(S, `person #${S.track} has no points in this frame to propagate`);
  commit(app, op);
  hint(S, `person #${S.track} copied to frames ${S.frame + 1}..${op.items[op.items.length - 1].frame}`);
}

/** Interpolate the current person (or everyone) between keyframes. The server interpolates the
 *  saved document; the change comes back as one undoable op. */
export async function interpolate(app, all) {
  const { S } = app;
  if (!S.doc) return;
  await app.save.idle();
  const body = clone(S.doc);
  body.version = S.baseVersion;
  const r = await app.api.interpolate(S.video, body, all ? null : S.track);
  const out = await r.json();
  if (!r.ok) return setStatus(`interpolation refused: ${out.detail}`, "error");
  const op = difference(S.doc, out);
  if (!op.items.length) return hint(S, "nothing to interpolate: put keyframes on both sides of a gap");
  commit(app, op);
  hint(S, `${op.items.length} frame(s) interpolated`);
}

/** Run the tracker over the video on the server, polling its progress, then enable prefill. */
export async function runTracker(app) {
  const { S, api } = app;
  if (!S.video) return;
  const name = S.video;
  const r = await api.startTrack(name);
  let info = await r.json();
  if (!r.ok) return setStatus(`track: ${info.detail}`, "error");
  $("btn-track").disabled = true;
  while (info.state === "running" && S.video === name) {
    setStatus(`tracking ${info.done}/${info.total || "?"} frames…`, "saving");
    await new Promise((res) => setTimeout(res, TRACK_POLL_MS));
    info = await api.trackStatus(name);
  }
  $("btn-track").disabled = false;
  if (S.video !== name) return;
  if (info.state !== "done") return setStatus(`tracking ${info.state}: ${info.message}`, "error");
  S.meta = await api.video(name);
  enableTrackerTools(S);
  setStatus(`${info.message} → ${info.tracks_file}`, "saved");
}

/** Score the tracker's output against the saved annotations (after every edit is saved). */
export async function runScore(app) {
  const { S } = app;
  if (!S.video) return;
  await app.save.idle();
  setStatus("scoring…", "saving");
  const r = await app.api.score(S.video);
  const out = await r.json();
  if (!r.ok) {
    setStatus(`score: ${out.detail}`, "error");
    return;
  }
  S.score = out;
  setStatus(`scored version ${out.annotations_version} against ${out.tracks_file}`, "saved");
  showScore(out);
  app.render();
}
