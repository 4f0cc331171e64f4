// Pointer and keyboard. On the canvas a click places the next joint, a drag on a joint moves it
// (saved once, on release), a drag elsewhere pans and the wheel zooms at the cursor. A click on a
// joint selects it only when no joint is waiting to be placed: a right ankle close to the left
// one (feet together, a far person) is placed, not mistaken for grabbing the left. Keys go
// through keymap.js unless the user is typing in a field.

import { clone, findAnn, nextJointAfter, round2, setAnn, visibility } from "./document.js";
import { move } from "./edits.js";
import { commit, deleteSelected, makeTarget, newPerson, nextPerson, placeJoint, redo, selectTrack,
  toggleOccluded, toggleOutOfView, undo } from "./editing.js";
import { panned, tileRange } from "./cylinder.js";
import { shortcut } from "./keymap.js";
import { goFrame, jumpKeyframe } from "./navigation.js";
import { $, hint } from "./status.js";
import { stop, togglePlay } from "./review.js";
import { toggleLegend } from "./side-panel.js";
import { acceptProposal, acceptRange, interpolate, nextProposal, propagate, runScore, showProposals } from "./tracker-tools.js";
import { canvasSize, fitView, imageAt, screenAt, zoomAt } from "./viewport.js";

const HIT_PX = 9; // grab radius of a joint handle
const DRAG_PX = 4; // movement that turns a press into a drag

/** The joint under screen point (sx, sy): the nearest within the grab radius, the current
 *  person's before anybody else's in this frame, on any copy of the tiling. */
function jointAt(S, canvas, sx, sy) {
  if (!S.doc || !S.meta) return null;
  const anns = S.doc.annotations.filter((a) => a.image_id === S.frame && !a.out_of_view)
    .sort((a, b) => (b.track_id === S.track) - (a.track_id === S.track));
  const [k0, k1] = tileRange(S.view, S.meta.width, canvasSize(canvas).w);
  for (const a of anns) {
    let best = null, bestD = HIT_PX;
    for (let j = 0; j < 3; j++) {
      if (visibility(a, j) === 0) continue;
      for (let k = k0 - 1; k <= k1 + 1; k++) {
        const p = screenAt(S, a.keypoints[j * 3], a.keypoints[j * 3 + 1], k);
        const d = Math.hypot(p.x - sx, p.y - sy);
        if (d <= bestD) { best = { track: a.track_id, joint: j, k }; bestD = d; }
      }
    }
    if (best) return best;
  }
  return null;
}

export function bindPointer(app) {
  const { S, canvas } = app;
  const pos = (e) => {
    const r = canvas.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  };

  canvas.addEventListener("pointerdown", (e) => {
    if (!S.meta) return;
    stop(S); // a click while reviewing means "this one needs work"
    canvas.focus();
    canvas.setPointerCapture(e.pointerId);
    const p = pos(e);
    const hit = e.button === 0 ? jointAt(S, canvas, p.x, p.y) : null;
    S.pointer = { start: p, last: p, moved: false, hit, button: e.button, before: null };
    if (hit) S.pointer.before = clone(findAnn(S.doc, S.frame, hit.track));
  });

  // the joint under a press becomes the selected one (and its person the current one)
  const grab = (hit) => {
    if (hit.track !== S.track) selectTrack(app, hit.track);
    S.selJoint = hit.joint;
    app.render();
  };

  canvas.addEventListener("pointermove", (e) => {
    if (!S.meta) return;
    const p = pos(e);
    const ip = imageAt(S, p.x, p.y);
    S.cursor = ip.v >= 0 && ip.v <= S.meta.height ? ip : null;
    const ptr = S.pointer;
    if (!ptr) {
      canvas.classList.toggle("over-joint", !!jointAt(S, canvas, p.x, p.y));
      return;
    }
    if (!ptr.moved && Math.hypot(p.x - ptr.start.x, p.y - ptr.start.y) >= DRAG_PX) {
      ptr.moved = true;
      if (ptr.hit) grab(ptr.hit);
    }
    if (!ptr.moved) return;
    if (ptr.hit) {
      // the joint follows live in the document without saving; the save happens once, on release
      const a = findAnn(S.doc, S.frame, ptr.hit.track);
      const j = ptr.hit.joint;
      a.keypoints[j * 3] = round2(ip.u);
      a.keypoints[j * 3 + 1] = round2(Math.max(0, Math.min(S.meta.height, ip.v)));
    } else {
      canvas.classList.add("panning");
      S.view = panned(S.view, S.meta.width, p.x - ptr.last.x, p.y - ptr.last.y);
    }
    ptr.last = p;
    app.render();
  });

  canvas.addEventListener("pointerup", (e) => {
    const ptr = S.pointer;
    S.pointer = null;
    canvas.classList.remove("panning");
    if (!ptr || !S.meta) return;
    const p = pos(e);
    const ip = imageAt(S, p.x, p.y);
    if (ptr.hit && ptr.moved) {
      const op = move(S.frame, ptr.hit.track, ptr.before, findAnn(S.doc, S.frame, ptr.hit.track));
      setAnn(S.doc, S.meta, S.frame, ptr.hit.track, ptr.before); // restore, then commit the move as one op
      commit(app, op);
      return;
    }
    if (ptr.moved || ptr.button !== 0) return;
    if (ptr.hit && S.joint < 0) return grab(ptr.hit);
    if (ip.v < 0 || ip.v > S.meta.height) return hint(S, "outside the image");
    if (S.joint < 0) return hint(S, "all three joints placed: press 1, 2 or 3 to place one again, or drag it");
    const j = S.joint;
    placeJoint(app, j, ip.u, ip.v);
    S.joint = nextJointAfter(findAnn(S.doc, S.frame, S.track), j);
    app.render();
  });

  canvas.addEventListener("wheel", (e) => {
    if (!S.meta) return;
    e.preventDefault();
    const p = pos(e);
    const dy = e.deltaMode === 1 ? e.deltaY * 33 : e.deltaY; // lines to pixels
    zoomAt(app, p.x, p.y, Math.pow(2, Math.max(-1, Math.min(1, -dy / 300))));
    S.cursor = imageAt(S, p.x, p.y); // the point under the cursor stays; the readout shows the new zoom
  }, { passive: false });

  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  window.addEventListener("resize", () => app.render());
}

export function bindKeyboard(app) {
  const { S } = app;
  const centre = () => { const { w, h } = canvasSize(app.canvas); return [w / 2, h / 2]; };
  const actions = {
    undo: () => undo(app),
    redo: () => redo(app),
    pickJoint: (j) => { S.joint = j; S.selJoint = j; app.render(); },
    toggleOccluded: () => toggleOccluded(app),
    toggleOutOfView: () => toggleOutOfView(app),
    deleteSelected: (whole) => deleteSelected(app, whole),
    frame: (d) => goFrame(app, S.frame + d),
    step: (d) => goFrame(app, S.frame + d * S.step),
    jumpKeyframe: (d) => jumpKeyframe(app, d),
    firstFrame: () => goFrame(app, 0),
    lastFrame: () => goFrame(app, S.meta ? S.meta.frames - 1 : 0),
    newPerson: () => newPerson(app),
    nextPerson: (d) => nextPerson(app, d),
    makeTarget: () => makeTarget(app, S.track),
    showProposals: () => showProposals(app),
    nextProposal: () => nextProposal(app),
    acceptProposal: () => acceptProposal(app),
    acceptRange: () => acceptRange(app),
    propagate: () => propagate(app),
    play: () => togglePlay(app),
    legend: () => toggleLegend(),
    interpolate: (all) => interpolate(app, all),
    score: () => runScore(app),
    fit: () => fitView(app),
    zoom: (factor) => zoomAt(app, ...centre(), factor),
    help: () => { $("help").hidden = false; },
    escape: () => { S.proposals = null; S.joint = -1; S.selJoint = -1; app.render(); },
  };
  document.addEventListener("keydown", (e) => {
    const typing = (e.target.tagName === "INPUT" && !["checkbox", "range", "button"].includes(e.target.type)) || e.target.tagName === "SELECT";
    if (e.target.type === "range" && e.key.startsWith("Arrow")) return; // the slider steps frames itself
    if (typing) {
      if (e.key === "Escape") e.target.blur();
      return;
    }
    if (!$("help").hidden && (e.key === "Escape" || e.key === "?")) { $("help").hidden = true; return; }
    const action = shortcut(e);
    if (!action) return;
    actions[action[0]](action[1]);
    e.preventDefault();
  });
}
