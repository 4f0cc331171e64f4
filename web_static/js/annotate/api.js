// The panel's client of the server's REST routes (app/server/panel/annotations_api.py), one function
// per route. No DOM: `fetchFn` is injectable so tests drive it without a server.

export const enc = encodeURIComponent;

/** /api/<path>, with the access token as a query parameter when the page was opened with one
 *  (images and download links cannot send a header). */
export function apiUrl(path, token) {
  return `/api/${path}` + (token ? (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token) : "");
}

export function createApi(token, fetchFn = (...args) => fetch(...args)) {
  const url = (path) => apiUrl(path, token);
  const request = (path, method = "GET", json = undefined) => fetchFn(url(path), json === undefined ? { method }
    : { method, headers: { "Content-Type": "application/json" }, body: JSON.stringify(json) });
  // the JSON body of a 2xx answer; otherwise an Error with the server's `detail`
  async function getJSON(path) {
    const r = await request(path);
    const body = await r.json().catch(() => ({}));
    if (!r.ok) throw new Error(body.detail || `${r.status}`);
    return body;
  }
  const video = (name) => `videos/${enc(name)}`;
  const doc = (name) => `annotations/${enc(name)}`;
  // routes whose callers read the status themselves (409 on a save, `detail` on a refusal) get the Response
  return {
    listVideos: () => getJSON("videos"),
    video: (name) => getJSON(video(name)),
    frameUrl: (name, frame) => url(`${video(name)}/frames/${frame}.jpg`),
    startTrack: (name) => request(`${video(name)}/track?strategy=roi`, "POST"),
    trackStatus: (name) => getJSON(`${video(name)}/track`),
    annotations: (name) => getJSON(doc(name)),
    saveAnnotations: (name, body) => request(doc(name), "PUT", body),
    interpolate: (name, body, track) => request(`${doc(name)}/interpolate${track == null ? "" : `?track_id=${track}`}`, "POST", body),
    prefill: (name, frame) => getJSON(`${doc(name)}/prefill/${frame}`),
    prefillTrack: (name, tracker, start, end, every) => getJSON(`${doc(name)}/prefill-track/${tracker}?start=${start}&end=${end}&every=${every}`),
    score: (name) => request(`${doc(name)}/score`, "POST"),
    exportUrl: (name, format) => url(`${doc(name)}/export/${format}`),
  };
}
