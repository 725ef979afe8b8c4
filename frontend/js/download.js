// Links that download a file from the API in every kind of session. With the session cookie the
// browser follows the link itself (a plain <a download>, so "save link as" and middle-click work).
// With a bearer token instead (an LMS frame where third-party cookies are blocked, see session.js)
// a link carries no credentials, so a click fetches the file with the token and saves it.

import { h, saveFile, errorBox } from "./dom.js";
import { api, hasBearer, request } from "./api.js";

function fileName(resp) {
  const m = /filename="?([^";]+)"?/i.exec(resp.headers.get("content-disposition") || "");
  return m ? m[1] : "";
}

/** <a> to GET ``path`` (an API path) as a file; ``name`` the suggested file name, ``tag`` the element. */
export function downloadLink(path, text, { name = "", testid = null, tag = "a.btn.small" } = {}) {
  const a = h(tag, { href: api.url(path), download: name, dataset: testid ? { testid } : {} }, text);
  a.addEventListener("click", async (ev) => {
    if (!hasBearer()) return; // the cookie goes with the link
    ev.preventDefault();
    if (a.nextElementSibling && a.nextElementSibling.matches("p.error")) a.nextElementSibling.remove();
    try {
      const resp = await request("GET", path, { raw: true, headers: { Accept: "*/*" } });
      saveFile(fileName(resp) || name || "download", await resp.blob());
    } catch (err) {
      a.after(errorBox(`The download failed: ${err.message}`));
    }
  });
  return a;
}
