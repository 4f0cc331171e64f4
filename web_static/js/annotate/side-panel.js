// The side panel and the status line: people, this frame's joints, the proposals line, the list
// of annotated frames, the undo/redo buttons and the mode ("next click: ...").

import { JOINT_NAME, framesSummary, trackIds, visibility } from "./document.js";
import { currentAnn, makeTarget, selectTrack } from "./editing.js";
import { goFrame } from "./navigation.js";
import { colorOf } from "./palette.js";
import { $ } from "./status.js";
import { drawTimeline } from "./timeline.js";

const LEGEND_KEY = "panotrack.panel.legend";

export function toggleLegend(show) {
  const el = $("legend");
  el.hidden = show === undefined ? !el.hidden : !show;
  $("btn-legend").setAttribute("aria-pressed", String(!el.hidden));
  localStorage.setItem(LEGEND_KEY, el.hidden ? "off" : "on");
}

/** The legend as the user left it; shown on a first visit. */
export const initLegend = () => toggleLegend(localStorage.getItem(LEGEND_KEY) !== "off");

export function updateSide(app) {
  const { S } = app;
  drawTimeline(S);
  // the readout follows every change of view (a wheel zoom, 0, + / -), not only pointer moves
  $("cursor-pos").textContent = (S.cursor ? `u ${S.cursor.u.toFixed(1)}  v ${S.cursor.v.toFixed(1)}  ·  ` : "") +
    (S.meta ? `zoom ${S.view.scale.toFixed(2)}×` : "");
  if (!S.doc) return;
  showPeople(app);
  showJoints(app);
  const pr = $("proposals");
  pr.textContent = S.proposals ? (S.proposals.length ? `${S.proposals.length} tracker proposal(s): G next, Enter accepts #${S.proposals[S.propIndex].track_id} for person #${S.track}` : "no tracker proposal in this frame") : "";
  showFrames(app);
  $("btn-undo").disabled = !S.undo.length;
  $("btn-redo").disabled = !S.redo.length;
  $("mode").textContent = S.joint >= 0 ? `next click: ${JOINT_NAME[S.joint]} of person #${S.track}` : `person #${S.track} done · 1/2/3 to re-place a joint`;
}

function showPeople(app) {
  const { S } = app;
  const people = $("people");
  people.innerHTML = "";
  for (const t of trackIds(S.doc, S.track)) {
    const li = document.createElement("li");
    li.className = t === S.track ? "current" : "";
    li.dataset.track = t;
    const n = S.doc.annotations.filter((a) => a.track_id === t && a.keyframe).length;
    const isT = t === S.doc.target_track_id;
    li.innerHTML = `<span class="swatch" style="background:${colorOf(S.doc, t)}"></span>person #${t}` +
      `<span class="tag">${n} key</span>` + (isT ? `<span class="tag target">target</span>` : `<button class="small set-target" title="make target (T)">target</button>`);
    li.onclick = (e) => {
      if (e.target.classList.contains("set-target")) makeTarget(app, t);
      selectTrack(app, t);
    };
    people.appendChild(li);
  }
}

function showJoints(app) {
  const { S } = app;
  const a = currentAnn(S);
  const joints = $("joints");
  joints.innerHTML = "";
  JOINT_NAME.forEach((name, j) => {
    const li = document.createElement("li");
    li.className = j === S.joint ? "active" : "";
    const vis = a ? visibility(a, j) : 0;
    const coord = vis ? `${a.keypoints[j * 3].toFixed(1)}, ${a.keypoints[j * 3 + 1].toFixed(1)}` : "–";
    li.innerHTML = `<kbd>${j + 1}</kbd> ${name}` + (vis === 1 ? ' <span class="tag occ">occluded</span>' : "") +
      `<span class="coord">${coord}</span>`;
    li.onclick = () => { S.joint = j; S.selJoint = vis ? j : -1; app.render(); };
    joints.appendChild(li);
  });
  if (a && a.out_of_view) joints.insertAdjacentHTML("beforeend", '<li><span class="tag oov">out of view</span></li>');
  if (a && !a.keyframe) joints.insertAdjacentHTML("beforeend", '<li><span class="tag interp">interpolated</span> edit to make it a keyframe</li>');
}

// keyframes only (interpolations are on the timeline), plus the current frame; rebuilt only
// when something it shows changed, so the list keeps its scroll position
function showFrames(app) {
  const { S } = app;
  const { byFrame, frames, keyFrames } = framesSummary(S.doc);
  $("ann-count").textContent = `${keyFrames.length} key · ${frames.length - keyFrames.length} interp.`;
  const list = $("frames-list");
  const sig = JSON.stringify([frames.length, keyFrames.length, S.frame, S.track, S.doc.version, S.undo.length, S.pending.length]);
  if (list.dataset.sig === sig) return;
  list.dataset.sig = sig;
  list.innerHTML = "";
  for (const f of frames) {
    const anns = byFrame.get(f);
    const key = anns.some((b) => b.keyframe);
    if (!key && f !== S.frame) continue;
    const li = document.createElement("li");
    li.className = f === S.frame ? "current" : "";
    li.dataset.frame = f;
    li.innerHTML = `frame ${f}` + anns.map((b) => `<span class="tag ${b.out_of_view ? "oov" : b.keyframe ? "key" : "interp"}" style="${b.keyframe && !b.out_of_view ? `background:${colorOf(S.doc, b.track_id)}` : ""}">#${b.track_id}</span>`).join("");
    li.onclick = () => goFrame(app, f);
    list.appendChild(li);
  }
  const cur = list.querySelector("li.current");
  if (cur) cur.scrollIntoView({ block: "nearest" });
}
