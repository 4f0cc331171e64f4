// The legend (L) and the shortcut sheet (?). The legend's state is remembered across visits.

import { $ } from "./status.js";

const LEGEND_KEY = "panotrack.viewer.legend";

export function toggleLegend(show) {
  const el = $("legend");
  el.hidden = show === undefined ? !el.hidden : !show;
  $("btn-legend").setAttribute("aria-pressed", String(!el.hidden));
  localStorage.setItem(LEGEND_KEY, el.hidden ? "off" : "on");
}

export function toggleHelp(show) {
  const el = $("help");
  el.hidden = show === undefined ? !el.hidden : !show;
}

export function bindSheets() {
  toggleLegend(localStorage.getItem(LEGEND_KEY) !== "off"); // a newcomer sees it first
  $("btn-legend").addEventListener("click", () => toggleLegend());
  $("btn-help").addEventListener("click", () => toggleHelp(true));
  $("help").addEventListener("click", () => toggleHelp(false));
}
