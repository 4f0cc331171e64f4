// Keys → the page's actions (keys.js maps them), unless the user is typing in a field.

import { makeTarget, select } from "./inspector.js";
import { shortcut } from "./keys.js";
import { cycle } from "./tracks.js";
import { toggleHelp, toggleLegend } from "./sheets.js";
import { $ } from "./status.js";
import { control } from "./transport.js";

export function bindKeyboard(app) {
  const { state } = app;
  const actions = {
    play: () => $("btn-play").click(),
    step: (n) => { if (!$("btn-step").disabled) control(app, "step", n); },
    first: () => { if (!$("seek").disabled) control(app, "seek", 0); },
    loop: () => { if (!$("btn-loop").disabled) $("btn-loop").click(); },
    select: (dir) => select(app, cycle(state.lastFrame && state.lastFrame.tracks, state.selected, dir)),
    makeTarget: () => { if (state.selected != null) makeTarget(app, state.selected); },
    releaseTarget: () => makeTarget(app, null),
    legend: () => toggleLegend(),
    help: () => toggleHelp(),
    escape: () => { if (!$("help").hidden) toggleHelp(false); else select(app, null); },
  };
  document.addEventListener("keydown", (e) => {
    const tag = e.target.tagName;
    if ((tag === "INPUT" && e.target.type !== "range") || tag === "SELECT" || tag === "TEXTAREA") {
      if (e.key === "Escape") e.target.blur();
      return;
    }
    if (e.target.type === "range" && e.key.startsWith("Arrow")) return; // the slider moves itself
    const action = shortcut(e);
    if (!action) return;
    e.preventDefault();
    actions[action[0]](action[1]);
  });
}
