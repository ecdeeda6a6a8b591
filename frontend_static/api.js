// Small fetch helpers for the workbench API (same origin: the token, when there is one, rides in a cookie).

export class ApiError extends Error {
  constructor(status, body) {
    super(body && body.detail ? body.detail : `HTTP ${status}`);
    this.status = status;
    this.errors = (body && body.errors) || [];
  }
}

async function parse(response) {
  const type = response.headers.get("content-type") || "";
  const body = type.includes("application/json") ? await response.json() : await response.text();
  if (!response.ok) throw new ApiError(response.status, typeof body === "object" ? body : { detail: body });
  return body;
}

export async function getJSON(path) {
  return parse(await fetch(path, { headers: { accept: "application/json" } }));
}

export async function sendJSON(method, path, data) {
  return parse(await fetch(path, {
    method, headers: { "content-type": "application/json", accept: "application/json" },
    body: data === undefined ? undefined : JSON.stringify(data),
  }));
}

export async function sendBody(path, body, contentType) {
  const headers = { accept: "application/json" };
  if (contentType) headers["content-type"] = contentType;
  return parse(await fetch(path, { method: "POST", headers, body }));
}
