// The keyboard shortcuts (web_static/js/annotate/keymap.js), as listed in annotate.html's help.
import assert from "node:assert/strict";
import { test } from "node:test";

import { shortcut } from "../../web_static/js/annotate/keymap.js";

const key = (k, mods = {}) => shortcut({ key: k, ctrlKey: false, metaKey: false, shiftKey: false, ...mods });

test("undo and redo with Ctrl or Cmd; other Ctrl keys are the browser's", () => {
  assert.deepEqual(key("z", { ctrlKey: true }), ["undo"]);
  assert.deepEqual(key("Z", { metaKey: true }), ["undo"]);
  assert.deepEqual(key("y", { ctrlKey: true }), ["redo"]);
  assert.deepEqual(key("Z", { ctrlKey: true, shiftKey: true }), ["redo"]);
  assert.equal(key("s", { ctrlKey: true }), null);
  assert.equal(key("c", { metaKey: true }), null);
});

test("frames: D F and arrows by one, C V and Shift+arrows by the step", () => {
  assert.deepEqual(key("d"), ["frame", -1]);
  assert.deepEqual(key("F"), ["frame", 1]);
  assert.deepEqual(key("ArrowLeft"), ["frame", -1]);
  assert.deepEqual(key("ArrowRight", { shiftKey: true }), ["step", 1]);
  assert.deepEqual(key("ArrowLeft", { shiftKey: true }), ["step", -1]);
  assert.deepEqual(key("D", { shiftKey: true }), ["frame", -1]);
  assert.deepEqual(key("c"), ["step", -1]);
  assert.deepEqual(key("V"), ["step", 1]);
  assert.deepEqual(key("]"), ["jumpKeyframe", 1]);
  assert.deepEqual(key("["), ["jumpKeyframe", -1]);
  assert.deepEqual(key("Home"), ["firstFrame"]);
  assert.deepEqual(key("End"), ["lastFrame"]);
});

test("joints, people, the tracker and the view", () => {
  const table = [
    ["1", ["pickJoint", 0]], ["3", ["pickJoint", 2]], ["o", ["toggleOccluded"]], ["X", ["toggleOutOfView"]],
    ["Delete", ["deleteSelected", false]], ["n", ["newPerson"]], ["Tab", ["nextPerson", 1]], ["t", ["makeTarget"]],
    ["p", ["showProposals"]], ["g", ["nextProposal"]], ["Enter", ["acceptProposal"]], ["i", ["interpolate", false]],
    ["s", ["score"]], ["0", ["fit"]], ["+", ["zoom", 1.25]], ["=", ["zoom", 1.25]], ["-", ["zoom", 0.8]],
    ["?", ["help"]], ["Escape", ["escape"]],
  ];
  for (const [k, want] of table) assert.deepEqual(key(k), want, k);
  assert.deepEqual(key("Backspace", { shiftKey: true }), ["deleteSelected", true]);
  assert.deepEqual(key("Tab", { shiftKey: true }), ["nextPerson", -1]);
  assert.deepEqual(key("I", { shiftKey: true }), ["interpolate", true]);
  for (const k of ["4", "a", "q", "ArrowUp"]) assert.equal(key(k), null, k);
});
