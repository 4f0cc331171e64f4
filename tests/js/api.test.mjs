// The REST clients of the panel (js/annotate/api.js) and the live view (js/viewer/api.js).
import assert from "node:assert/strict";
import { test } from "node:test";

import { apiUrl, createApi } from "../../web_static/js/annotate/api.js";
import { createApi as createViewerApi, errorText, withToken } from "../../web_static/js/viewer/api.js";

const recorder = (response) => {
  const calls = [];
  const fetchFn = async (url, opts) => { calls.push([url, opts]); return response(); };
  return { calls, fetchFn };
};

test("panel URLs carry the token as a query parameter, after any query of their own", () => {
  assert.equal(apiUrl("videos", null), "/api/videos");
  assert.equal(apiUrl("videos", "a b"), "/api/videos?token=a%20b");
  assert.equal(apiUrl("annotations/x/interpolate?track_id=2", "t"), "/api/annotations/x/interpolate?track_id=2&token=t");
});

test("the panel client names each route, escapes video names and sends JSON bodies", async () => {
  const { calls, fetchFn } = recorder(() => new Response("{}"));
  const api = createApi("tok", fetchFn);
  assert.equal(api.frameUrl("a#b.mp4", 7), "/api/videos/a%23b.mp4/frames/7.jpg?token=tok");
  assert.equal(api.exportUrl("c.mp4", "csv"), "/api/annotations/c.mp4/export/csv?token=tok");
  await api.interpolate("c.mp4", { version: 3 }, 2);
  await api.interpolate("c.mp4", { version: 3 }, null);
  await api.startTrack("c.mp4");
  assert.deepEqual(calls.map(([url, o]) => [url, o.method]), [
    ["/api/annotations/c.mp4/interpolate?track_id=2&token=tok", "POST"],
    ["/api/annotations/c.mp4/interpolate?token=tok", "POST"],
    ["/api/videos/c.mp4/track?strategy=roi&token=tok", "POST"],
  ]);
  assert.equal(calls[0][1].body, '{"version":3}');
  assert.equal(calls[0][1].headers["Content-Type"], "application/json");
  assert.equal(calls[2][1].body, undefined);
});

test("a refused GET throws the server's detail, or the status when there is none", async () => {
  let answer = () => new Response(JSON.stringify({ detail: "no such video" }), { status: 404 });
  const api = createApi(null, async () => answer());
  await assert.rejects(api.video("x.mp4"), { message: "no such video" });
  answer = () => new Response("<html>", { status: 502 });
  await assert.rejects(api.listVideos(), { message: "502" });
});

test("the live view sends the token as a header and in URLs that cannot carry one", async () => {
  assert.equal(withToken("/api/sessions/1/frame.jpg?index=3", "t"), "/api/sessions/1/frame.jpg?index=3&token=t");
  assert.equal(withToken("ws://h/ws", null), "ws://h/ws");
  const { calls, fetchFn } = recorder(() => new Response(""));
  const api = createViewerApi("secret", fetchFn);
  assert.equal(await api("/api/info"), null); // an empty body
  assert.equal(calls[0][1].headers["X-Panotrack-Token"], "secret");
});

test("the live view's errors: a string detail, validation errors as JSON, else the status text", async () => {
  assert.equal(errorText({ detail: "busy" }, "Conflict"), "busy");
  assert.equal(errorText({ detail: [{ loc: ["body"], msg: "bad" }] }, "Unprocessable"), '[{"loc":["body"],"msg":"bad"}]');
  assert.equal(errorText(null, "Bad Gateway"), "Bad Gateway");
  const api = createViewerApi(null, async () => new Response(JSON.stringify({ detail: "unknown session" }), { status: 404 }));
  await assert.rejects(api("/api/sessions/9"), { message: "unknown session" });
});
