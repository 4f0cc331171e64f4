// Saving: every op is applied locally at once and queued; one PUT at a time carries the whole
// document with the version it was based on. On 409 (another tab saved first) the server's
// document is taken and the unsaved ops are re-applied to it, so a click is never lost. No DOM:
// the queue lives in the panel's state S (pending, inflight, baseVersion, retryTimer, lastError,
// idleWaiters) and talks to the page through `status(text, cls)` and `render()`.

import { applyOp, clone } from "./document.js";

const RETRY_MS = 2000;

export function createSaveQueue(S, api, { status, render }) {
  async function flush() {
    if (S.inflight || !S.pending.length || !S.video) return;
    clearTimeout(S.retryTimer);
    const ops = S.pending;
    S.pending = [];
    S.inflight = ops;
    const body = clone(S.doc);
    body.version = S.baseVersion;
    status("saving…", "saving");
    let resp;
    try {
      resp = await api.saveAnnotations(S.video, body);
    } catch (e) {
      S.pending = ops.concat(S.pending);
      S.inflight = null;
      status("server unreachable; retrying (your edits are kept)", "error");
      S.retryTimer = setTimeout(flush, RETRY_MS);
      return;
    }
    if (resp.ok) {
      const saved = await resp.json();
      S.baseVersion = saved.version;
      S.inflight = null;
      S.lastError = null;
      status(`saved · version ${saved.version}`, "saved");
    } else if (resp.status === 409) {
      const current = (await resp.json()).document;
      const replay = ops.concat(S.pending);
      for (const op of replay) applyOp(current, S.meta, op);
      S.doc = current;
      S.baseVersion = current.version;
      S.pending = replay;
      S.inflight = null;
      status(`another tab saved version ${current.version}: reloaded it and re-applied ${replay.length} edit(s)`, "saving");
      render();
    } else {
      let msg = `${resp.status}`;
      try { msg = (await resp.json()).detail || msg; } catch (e) { /* not JSON */ }
      S.inflight = null;
      S.lastError = msg;
      // the server refused this state and kept its file: drop the refused ops and show its copy
      status(`not saved: ${msg}`, "error");
      await reload();
      return;
    }
    if (S.pending.length) flush();
    else notifyIdle();
  }

  async function reload() {
    S.doc = await api.annotations(S.video);
    S.baseVersion = S.doc.version;
    S.pending = [];
    render();
    notifyIdle();
  }

  function notifyIdle() {
    if (S.inflight || S.pending.length) return;
    const waiters = S.idleWaiters;
    S.idleWaiters = [];
    waiters.forEach((f) => f());
  }

  /** Resolves once every edit made so far is saved (or refused). */
  function idle() {
    return new Promise((res) => { S.idleWaiters.push(res); notifyIdle(); });
  }

  return { flush, idle };
}
