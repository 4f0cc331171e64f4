// The toolbar, the side panel's buttons, the timeline and the help box.

import { deleteSelected, newPerson, redo, toggleOccluded, toggleOutOfView, undo } from "./editing.js";
import { goFrame, openVideo } from "./navigation.js";
import { $ } from "./status.js";
import { togglePlay } from "./review.js";
import { initLegend, toggleLegend } from "./side-panel.js";
import { frameAtClick } from "./timeline.js";
import { acceptProposal, acceptRange, interpolate, propagate, runScore, runTracker, showProposals } from "./tracker-tools.js";

export const STEP_KEY = "panotrack.step"; // localStorage: the step box is remembered

export function bindToolbar(app) {
  const { S } = app;
  $("video-select").onchange = (e) => openVideo(app, e.target.value, 0);
  $("frame-slider").oninput = (e) => goFrame(app, Number(e.target.value));
  $("frame-input").onchange = (e) => goFrame(app, Number(e.target.value));
  $("step-input").onchange = (e) => {
    S.step = Math.max(1, Number(e.target.value) || 10);
    e.target.value = S.step;
    localStorage.setItem(STEP_KEY, S.step);
  };
  $("btn-prev").onclick = () => goFrame(app, S.frame - 1);
  $("btn-next").onclick = () => goFrame(app, S.frame + 1);
  $("btn-prev-step").onclick = () => goFrame(app, S.frame - S.step);
  $("btn-next-step").onclick = () => goFrame(app, S.frame + S.step);
  $("btn-prefill").onclick = () => showProposals(app);
  $("btn-accept").onclick = () => acceptProposal(app);
  $("btn-accept-range").onclick = () => acceptRange(app);
  $("btn-propagate").onclick = () => propagate(app);
  $("btn-play").onclick = () => togglePlay(app);
  $("btn-legend").onclick = () => toggleLegend();
  initLegend();
  $("btn-interp").onclick = (e) => interpolate(app, e.shiftKey);
  $("btn-score").onclick = () => runScore(app);
  $("btn-track").onclick = () => runTracker(app);
  $("btn-undo").onclick = () => undo(app);
  $("btn-redo").onclick = () => redo(app);
  $("btn-help").onclick = () => { $("help").hidden = false; };
  $("help").onclick = () => { $("help").hidden = true; };
  $("btn-new-person").onclick = () => newPerson(app);
  $("btn-occluded").onclick = () => toggleOccluded(app);
  $("btn-outofview").onclick = () => toggleOutOfView(app);
  $("btn-delete").onclick = (e) => deleteSelected(app, e.shiftKey);
  $("timeline").onclick = (e) => { if (S.meta) goFrame(app, frameAtClick(S, e)); };
  window.addEventListener("beforeunload", (e) => {
    if (S.pending.length || S.inflight) { e.preventDefault(); e.returnValue = ""; }
  });
}
