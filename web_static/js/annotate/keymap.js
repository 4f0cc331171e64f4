// The panel's keyboard shortcuts (CVAT-like; the help box in annotate.html lists them). Pure: a
// key event's {key, ctrlKey, metaKey, shiftKey} maps to [action, argument], or null for a key
// the panel leaves to the browser. input.js decides when keys reach this map.

/** @returns {[string, (number|boolean)?] | null} */
export function shortcut(e) {
  const k = e.key, ctrl = e.ctrlKey || e.metaKey, shift = e.shiftKey;
  if (ctrl && (k === "z" || k === "Z") && !shift) return ["undo"];
  if (ctrl && (k === "y" || k === "Y" || ((k === "z" || k === "Z") && shift))) return ["redo"];
  if (ctrl && (k === "b" || k === "B")) return ["propagate"];
  if (ctrl) return null;
  if (k === "1" || k === "2" || k === "3") return ["pickJoint", Number(k) - 1];
  if (k === "o" || k === "O") return ["toggleOccluded"];
  if (k === "x" || k === "X") return ["toggleOutOfView"];
  if (k === "Delete" || k === "Backspace") return ["deleteSelected", shift];
  // Shift+arrow steps like C / V; Shift with D / F is still one frame
  if (k === "ArrowLeft") return shift ? ["step", -1] : ["frame", -1];
  if (k === "ArrowRight") return shift ? ["step", 1] : ["frame", 1];
  if (k === "d" || k === "D") return ["frame", -1];
  if (k === "f" || k === "F") return ["frame", 1];
  if (k === "c" || k === "C") return ["step", -1];
  if (k === "v" || k === "V") return ["step", 1];
  if (k === "[" || k === "]") return ["jumpKeyframe", k === "]" ? 1 : -1];
  if (k === "Home") return ["firstFrame"];
  if (k === "End") return ["lastFrame"];
  if (k === "n" || k === "N") return ["newPerson"];
  if (k === "Tab") return ["nextPerson", shift ? -1 : 1];
  if (k === "t" || k === "T") return ["makeTarget"];
  if (k === "p" || k === "P") return ["showProposals"];
  if (k === "g" || k === "G") return ["nextProposal"];
  if (k === "Enter") return shift ? ["acceptRange"] : ["acceptProposal"];
  if (k === " ") return ["play"];
  if (k === "l" || k === "L") return ["legend"];
  if (k === "i" || k === "I") return ["interpolate", shift];
  if (k === "s" || k === "S") return ["score"];
  if (k === "0") return ["fit"];
  if (k === "+" || k === "=") return ["zoom", 1.25];
  if (k === "-") return ["zoom", 0.8];
  if (k === "?") return ["help"];
  if (k === "Escape") return ["escape"];
  return null;
}
