// Requests to the Wingman API, with its bearer token when it has one.
//
// The token is asked for once (a dialog) and kept in sessionStorage, so it
// lasts as long as the browser tab. A 401 forgets it and says so.

const TOKEN_KEY = "wingman.token";

export class ApiError extends Error {
  // status: the HTTP status (0: the API did not answer); detail: [{loc, msg, type}]
  constructor(status, detail) {
    super(detail.map((d) => d.msg).join("; ") || `HTTP ${status}`);
    this.status = status;
    this.detail = detail;
  }
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

let asking = null;

// Ask for the token in the login dialog; resolves to it, or null if cancelled.
export function askToken(reason) {
  if (asking) return asking;
  const dialog = document.getElementById("login");
  const input = document.getElementById("login-token");
  document.getElementById("login-text").textContent = reason;
  input.value = "";
  asking = new Promise((resolve) => {
    dialog.addEventListener(
      "close",
      () => {
        asking = null;
        const value = input.value.trim();
        if (dialog.returnValue === "ok" && value) {
          sessionStorage.setItem(TOKEN_KEY, value);
          resolve(value);
        } else {
          resolve(null);
        }
      },
      { once: true },
    );
    dialog.showModal();
  });
  return asking;
}

function details(status, body) {
  if (body && Array.isArray(body.detail)) return body.detail;
  return [{ loc: [], msg: `HTTP ${status}`, type: `http_${status}` }];
}

// One request; resolves to the decoded JSON, rejects with an ApiError.
export async function request(method, path, body) {
  const headers = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const bearer = token();
  if (bearer) headers.Authorization = `Bearer ${bearer}`;
  let response;
  try {
    response = await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (err) {
    throw new ApiError(0, [{ loc: [], msg: `the API did not answer (${err.message})`, type: "network" }]);
  }
  let decoded = null;
  try {
    decoded = await response.json();
  } catch {
    decoded = null;
  }
  if (response.ok) return decoded;
  if (response.status === 401) sessionStorage.removeItem(TOKEN_KEY);
  throw new ApiError(response.status, details(response.status, decoded));
}

// A change: asks for the token first when the API needs one and none is kept,
// and once more after a 401 (the error is still thrown if that fails too).
export async function change(method, path, body, tokenRequired) {
  if (tokenRequired && !token()) {
    await askToken("This API needs its token to change anything.");
  }
  try {
    return await request(method, path, body);
  } catch (err) {
    if (err.status !== 401) throw err;
    const again = await askToken(`401 Unauthorized: ${err.message}. Enter the API's token.`);
    if (!again) throw err;
    return request(method, path, body);
  }
}

// "HTTP 503: cannot send 'land': ..." for a notice.
export function describe(err) {
  if (!(err instanceof ApiError)) return String(err);
  const head = err.status === 0 ? "no answer" : `${err.status}${err.status === 401 ? " Unauthorized" : ""}`;
  return `${head}: ${err.message}`;
}
