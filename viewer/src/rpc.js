// The page's one way to the server: JSON-RPC requests of the Helio protocol (docs/protocol.md)
// posted to /rpc, and the /api/* resources. The token, when the server has one, comes from the
// URL fragment (#token=...), so it is never sent in a Referer or a server log line.

export function tokenFromFragment(hash) {
  const m = /(?:^#|&)token=([^&]*)/.exec(hash || '');
  return m ? decodeURIComponent(m[1]) : null;
}

export class RpcError extends Error {
  constructor(method, code, message) {
    super(`${method}: ${message} (code ${code})`);
    this.code = code;
  }
}

export class Rpc {
  constructor(token) {
    this.token = token;
    this.nextId = 1;
    this.onRequest = null;  // test hook: sees every request object sent
  }

  headers(extra = {}) {
    const h = { ...extra };
    if (this.token) h.Authorization = `Bearer ${this.token}`;
    return h;
  }

  async call(method, params) {
    const request = { jsonrpc: '2.0', id: this.nextId++, method };
    if (params !== undefined) request.params = params;
    if (this.onRequest) this.onRequest(request);
    const res = await fetch('rpc', {
      method: 'POST',
      headers: this.headers({ 'Content-Type': 'application/json' }),
      body: JSON.stringify(request),
    });
    const text = await res.text();
    let reply;
    try {
      reply = JSON.parse(text);
    } catch {
      throw new RpcError(method, res.status, `HTTP ${res.status}: ${text.slice(0, 200)}`);
    }
    if (reply.error) throw new RpcError(method, reply.error.code, reply.error.message);
    return reply.result;
  }

  // GET of an /api resource: JSON, an ArrayBuffer, or null when the server has none (404).
  async get(path, kind = 'json') {
    const res = await fetch(path, { headers: this.headers() });
    if (res.status === 404) return null;
    if (!res.ok) throw new Error(`GET ${path}: HTTP ${res.status}`);
    return kind === 'json' ? res.json() : res.arrayBuffer();
  }
}
