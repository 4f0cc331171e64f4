// Opening a video and moving between its frames. The page address keeps ?video=&frame= up to
// date, so a reload comes back to the same place.

import { neighbourKeyframe, nextJointAfter, trackIds } from "./document.js";
import { currentAnn } from "./editing.js";
import { $, hint, setStatus } from "./status.js";
import { enableTrackerTools, showProposals } from "./tracker-tools.js";
import { fitView } from "./viewport.js";

/** Fill the video drop-down (✓ = annotated already, ▶ = playing in the live view); returns the
 *  server's answer {videos, data_dirs}. */
export async function loadVideoList(app) {
  const listing = await app.api.listVideos();
  const { videos } = listing;
  const sel = $("video-select");
  sel.innerHTML = "";
  for (const v of videos) {
    const o = document.createElement("option");
    o.value = v.name;
    o.textContent = v.name + (v.annotated ? "  ✓" : "") + (v.session ? "  ▶" : "");
    sel.appendChild(o);
  }
  return listing;
}

export async function openVideo(app, name, frame = 0) {
  const { S, api } = app;
  try {
    S.meta = await api.video(name);
    S.video = name;
    S.doc = await api.annotations(name);
  } catch (e) {
    setStatus(`cannot open ${name}: ${e.message}`, "error");
    return;
  }
  S.baseVersion = S.doc.version;
  S.pending = []; S.undo = []; S.redo = []; S.score = null; S.proposals = null;
  // the target, else the lowest ID (which may be the one last edited in another video)
  S.track = S.doc.target_track_id != null ? S.doc.target_track_id : trackIds(S.doc, S.track)[0];
  $("video-select").value = name;
  $("frame-slider").max = S.meta.frames - 1;
  $("frame-input").max = S.meta.frames - 1;
  $("frame-count").textContent = `/ ${S.meta.frames - 1}`;
  // the live view of this very video (its session, or a new one), not whatever it shows now
  $("link-3d").href = `/?video=${encodeURIComponent(name)}` + (app.token ? `&token=${encodeURIComponent(app.token)}` : "");
  $("export-coco").href = api.exportUrl(name, "coco");
  $("export-csv").href = api.exportUrl(name, "csv");
  $("score-panel").hidden = true;
  enableTrackerTools(S);
  setStatus(`version ${S.doc.version}` + (S.meta.tracks_file ? ` · tracker output: ${S.meta.tracks_file}` : ""), "saved");
  fitView(app);
  await goFrame(app, frame);
}

/** Show frame f (rounded, clamped). Resolves when its image is in, or failed, or a later
 *  goFrame overtook it. */
export async function goFrame(app, f) {
  const { S } = app;
  if (!S.meta) return;
  f = Math.max(0, Math.min(S.meta.frames - 1, Math.round(f)));
  S.frame = f;
  S.joint = nextJointAfter(currentAnn(S), -1);
  S.selJoint = -1;
  S.proposals = null;
  $("frame-slider").value = f;
  $("frame-input").value = f;
  const params = new URLSearchParams(location.search);
  params.set("video", S.video);
  params.set("frame", f);
  history.replaceState(null, "", "?" + params.toString());
  app.render();
  const img = new Image();
  img.decoding = "async";
  await new Promise((res) => {
    img.onload = res;
    img.onerror = res;
    img.src = app.api.frameUrl(S.video, f);
  });
  if (S.frame !== f) return;
  if (img.naturalWidth) {
    S.img = img;
    S.imgFrame = f;
  } else {
    setStatus(`frame ${f} could not be loaded`, "error");
  }
  app.render();
  if ($("auto-prefill").checked) showProposals(app);
}

export function jumpKeyframe(app, dir) {
  const { S } = app;
  if (!S.doc) return;
  const f = neighbourKeyframe(S.doc, S.track, S.frame, dir);
  if (f == null) return hint(S, dir > 0 ? "no later keyframe" : "no earlier keyframe");
  goFrame(app, f);
}
