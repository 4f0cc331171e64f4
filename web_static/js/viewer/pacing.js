// How often the live view asks the server for something. Pure.

// The panorama is pulled, newest frame only, one image in flight and at most PANO_HZ a second:
// each image is a resize + overlay + JPEG encode on the robot's CPU (~2-5 ms), while the 3D view
// and /ws/tracks already carry every frame. Stepping or seeking while paused is not paced.
// (app/server/bench_viewer.py's control page copies this rate.)
export const PANO_HZ = 4;

/** Milliseconds to wait before the next panorama may be requested (0: now), given when the
 *  last one was requested. */
export function panoramaWait(lastMs, nowMs, paused, hz = PANO_HZ) {
  const wait = lastMs + 1000 / hz - nowMs;
  return wait > 0 && !paused ? wait : 0;
}

export const FIRST_RETRY_MS = 500;
const MAX_RETRY_MS = 8000;

/** The WebSocket's next reconnect delay: doubling, up to 8 s (the server restarted, or the
 *  network blinked). */
export const nextRetry = (ms) => Math.min(ms * 2, MAX_RETRY_MS);
