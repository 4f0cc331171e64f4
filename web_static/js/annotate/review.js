// Play / pause (space): the frames one after another at the video's rate × the chosen speed, to
// review the annotations (keyframes, interpolations, accepted proposals). Each frame waits for
// its image, so a slow server slows the review, never skips a frame.

import { goFrame } from "./navigation.js";
import { $ } from "./status.js";

export function togglePlay(app) {
  const { S } = app;
  if (S.playing) { stop(S); return; }
  if (!S.meta) return;
  S.playing = true;
  $("btn-play").innerHTML = "&#10074;&#10074;";
  $("btn-play").setAttribute("aria-pressed", "true");
  run(app);
}

export function stop(S) {
  S.playing = false;
  $("btn-play").innerHTML = "&#9654;";
  $("btn-play").setAttribute("aria-pressed", "false");
}

async function run(app) {
  const { S } = app;
  const period = () => 1000 / ((S.meta.fps || 10) * Number($("play-speed").value || 1));
  while (S.playing && S.frame < S.meta.frames - 1) {
    const t0 = performance.now();
    await goFrame(app, S.frame + 1);
    const wait = period() - (performance.now() - t0);
    if (wait > 0) await new Promise((res) => setTimeout(res, wait));
  }
  stop(S);
}
