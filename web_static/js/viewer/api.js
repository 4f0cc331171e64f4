// The live view's client of the server's REST API. No DOM: `fetchFn` is injectable for tests.

/** `url` with the access token as a query parameter, for what cannot send a header (images,
 *  links, WebSockets, the viser iframe). */
export function withToken(url, token) {
  return token ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token) : url;
}

/** The message of a refusal: the server's `detail` (a string, or validation errors as JSON). */
export function errorText(body, statusText) {
  if (!body || !body.detail) return statusText;
  return typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail);
}

/** request(path, fetch options) → the JSON body (null when empty); throws Error(errorText). */
export function createApi(token, fetchFn = (...args) => fetch(...args)) {
  return async function request(path, opts = {}) {
    const headers = Object.assign({ "Content-Type": "application/json" }, opts.headers || {});
    if (token) headers["X-Panotrack-Token"] = token;
    const r = await fetchFn(path, Object.assign({}, opts, { headers }));
    const text = await r.text();
    const body = text ? JSON.parse(text) : null;
    if (!r.ok) throw new Error(errorText(body, r.statusText));
    return body;
  };
}
