// Saving (web_static/js/annotate/save-queue.js) against a fake server that keeps versions the
// way app/server/panel/annotations_api.py does: a PUT based on an old version is refused with 409
// and the current document.
import assert from "node:assert/strict";
import { test } from "node:test";

import { applyOp, clone, findAnn } from "../../web_static/js/annotate/document.js";
import { createSaveQueue } from "../../web_static/js/annotate/save-queue.js";
import { createState } from "../../web_static/js/annotate/state.js";

const META = { width: 1000, height: 500, fps: 10 };
const json = (body, status = 200) => new Response(JSON.stringify(body), { status, headers: { "Content-Type": "application/json" } });
// an op that puts person `track` in `frame` with the neck at column u
const person = (frame, track, u) => ({ items: [{ frame, track, before: null,
  after: { keypoints: [u, 100, 2, 0, 0, 0, 0, 0, 0], keyframe: true, out_of_view: false } }] });

class FakeServer {
  constructor() {
    this.doc = { version: 1, images: [], annotations: [], target_track_id: null };
    this.puts = [];
    this.refuse = null; // [status, detail] for the next PUT
  }
  async saveAnnotations(name, body) {
    this.puts.push(clone(body));
    if (this.refuse) { const [status, detail] = this.refuse; this.refuse = null; return json({ detail }, status); }
    if (body.version !== this.doc.version) return json({ detail: "stale", document: clone(this.doc) }, 409);
    this.doc = { ...clone(body), version: this.doc.version + 1 };
    return json(clone(this.doc));
  }
  async annotations() { return clone(this.doc); }
  // what another tab does: save its own version
  otherTabSaves(op) { applyOp(this.doc, META, op); this.doc.version += 1; }
}

function panel(server) {
  const S = createState();
  Object.assign(S, { video: "clip.mp4", meta: META, doc: clone(server.doc), baseVersion: server.doc.version });
  const statuses = [];
  const save = createSaveQueue(S, server, { status: (text, cls) => statuses.push([text, cls]), render: () => {} });
  const edit = (op) => { applyOp(S.doc, META, op); S.pending.push(op); save.flush(); };
  return { S, save, edit, statuses };
}

test("edits are saved one PUT at a time, each based on the version the last one returned", async () => {
  const server = new FakeServer();
  const { S, save, edit, statuses } = panel(server);
  edit(person(0, 1, 10));
  edit(person(0, 2, 20)); // while the first PUT is in flight: queued, sent after it
  await save.idle();
  assert.deepEqual(server.puts.map((b) => b.version), [1, 2]);
  assert.equal(server.puts[1].annotations.length, 2);
  assert.equal(S.baseVersion, 3);
  assert.deepEqual([S.pending, S.inflight], [[], null]);
  assert.deepEqual(statuses.at(-1), ["saved · version 3", "saved"]);
});

test("on 409 the server's document is taken and the unsaved edits are re-applied to it", async () => {
  const server = new FakeServer();
  const { S, save, edit, statuses } = panel(server);
  edit(person(0, 1, 10));
  await save.idle();
  server.otherTabSaves(person(0, 5, 500)); // version 3, which this tab has not seen
  edit(person(1, 1, 11));
  await save.idle();
  assert.deepEqual(server.puts.map((b) => b.version), [1, 2, 3]); // refused, then re-based
  assert.equal(server.doc.version, 4);
  assert.equal(S.baseVersion, 4);
  for (const [f, t, u] of [[0, 1, 10], [0, 5, 500], [1, 1, 11]]) {
    assert.equal(findAnn(server.doc, f, t).keypoints[0], u, `frame ${f} person ${t} lost`);
    assert.equal(findAnn(S.doc, f, t).keypoints[0], u);
  }
  assert.ok(statuses.some(([text]) => text === "another tab saved version 3: reloaded it and re-applied 1 edit(s)"));
});

test("a refused save shows the server's reason and its copy, dropping the refused edit", async () => {
  const server = new FakeServer();
  const { S, save, edit, statuses } = panel(server);
  server.refuse = [422, "keypoint outside the image"];
  edit(person(0, 1, 10));
  await save.idle();
  assert.ok(statuses.some(([text, cls]) => text === "not saved: keypoint outside the image" && cls === "error"));
  assert.equal(S.lastError, "keypoint outside the image");
  assert.deepEqual(S.doc.annotations, []);
  assert.deepEqual(S.pending, []);
});

test("an unreachable server keeps the edits queued for a retry", async () => {
  const server = new FakeServer();
  server.saveAnnotations = async () => { throw new TypeError("Failed to fetch"); };
  const { S, save, edit, statuses } = panel(server);
  edit(person(0, 1, 10));
  edit(person(0, 2, 20));
  await new Promise((res) => setTimeout(res, 10));
  clearTimeout(S.retryTimer);
  assert.equal(S.pending.length, 2);
  assert.equal(S.inflight, null);
  assert.deepEqual(statuses.at(-1), ["server unreachable; retrying (your edits are kept)", "error"]);
  let idle = false;
  save.idle().then(() => { idle = true; });
  await new Promise((res) => setTimeout(res, 10));
  assert.equal(idle, false, "idle() must wait for the unsaved edits");
});
