// Undo and redo over ops (document.js). Pure: `stacks` is any object with `undo` and `redo`
// arrays (the panel's state), so the history is saved with the same queue as every edit.

import { inverse } from "./document.js";

/** A new edit: it can be undone, and whatever was undone before it can no longer be redone. */
export function record(stacks, op) {
  stacks.undo.push(op);
  stacks.redo = [];
}

/** The op that undoes the last edit (moved to the redo stack), or null when there is none. */
export function undoStep(stacks) {
  const op = stacks.undo.pop();
  if (!op) return null;
  stacks.redo.push(op);
  return inverse(op);
}

/** The last undone edit again (moved back to the undo stack), or null when there is none. */
export function redoStep(stacks) {
  const op = stacks.redo.pop();
  if (!op) return null;
  stacks.undo.push(op);
  return op;
}
