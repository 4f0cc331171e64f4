// How often the live view asks the server for things (web_static/js/viewer/pacing.js, controls.js).
import assert from "node:assert/strict";
import { test } from "node:test";

import { parseParam } from "../../web_static/js/viewer/controls.js";
import { FIRST_RETRY_MS, PANO_HZ, nextRetry, panoramaWait } from "../../web_static/js/viewer/pacing.js";

test("while playing a panorama is requested at most PANO_HZ times a second; paused, at once", () => {
  const period = 1000 / PANO_HZ;
  assert.equal(panoramaWait(1000, 1000, false), period);
  assert.equal(panoramaWait(1000, 1000 + period / 2, false), period / 2);
  assert.equal(panoramaWait(1000, 1000 + period, false), 0);
  assert.equal(panoramaWait(1000, 1001, true), 0);
  assert.equal(panoramaWait(-1e9, 0, false), 0); // the first one
});

test("the stream reconnects after 0.5 s, doubling up to 8 s", () => {
  const delays = [FIRST_RETRY_MS];
  for (let i = 0; i < 6; i++) delays.push(nextRetry(delays.at(-1)));
  assert.deepEqual(delays, [500, 1000, 2000, 4000, 8000, 8000, 8000]);
});

test("a run-time parameter is name=value, the value a number when it reads as one", () => {
  assert.deepEqual(parseParam(" score_threshold = 0.3 "), ["score_threshold", 0.3]);
  assert.deepEqual(parseParam("tracker.backend=filterpy"), ["tracker.backend", "filterpy"]);
  assert.equal(parseParam("score_threshold"), null);
  assert.equal(parseParam("=3"), null);
});
