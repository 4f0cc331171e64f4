// The live view's keyboard shortcuts (index.html's "?" sheet lists them). Pure: a key event's
// {key, shiftKey, ctrlKey, metaKey, altKey} maps to [action, argument], or null for a key the
// page leaves to the browser. keyboard.js decides when keys reach this map.

/** @returns {[string, (number|boolean)?] | null} */
export function shortcut(e) {
  const k = e.key, shift = e.shiftKey;
  if (e.ctrlKey || e.metaKey || e.altKey) return null;
  if (k === " ") return ["play"];
  if (k === "ArrowRight") return ["step", shift ? 10 : 1];
  if (k === "ArrowLeft") return ["step", shift ? -10 : -1];
  if (k === "Home") return ["first"];
  if (k === "r" || k === "R") return ["loop"];
  if (k === "Tab") return ["select", shift ? -1 : 1];
  if (k === "t" || k === "T") return [shift ? "releaseTarget" : "makeTarget"];
  if (k === "l" || k === "L") return ["legend"];
  if (k === "?") return ["help"];
  if (k === "Escape") return ["escape"];
  return null;
}
