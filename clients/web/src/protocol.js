// The relit protocol over a WebSocket: one Envelope per binary message (proto/README.md), the
// schema parsed from proto/relit.proto at load (bundled as text), requests matched to replies
// by request id, pushed messages (request id 0) handed to a callback.
import protobuf from "protobufjs";
import schema from "relit-schema";

const root = protobuf.parse(schema, { keepCase: true }).root;
export const Envelope = root.lookupType("relit.v1.Envelope");
export const ErrorCode = root.lookupEnum("relit.v1.ErrorCode").valuesById;
export const PixelFormat = root.lookupEnum("relit.v1.PixelFormat").values;
export const ShadowState = root.lookupEnum("relit.v1.ShadowState").valuesById;
export const PROTOCOL_VERSION = 1;

/** An error the server sent (Error message): its code name and message. */
export class RelitError extends Error {
  constructor(code, message) {
    super(`${code}: ${message}`);
    this.code = code;
    this.serverMessage = message;
  }
}

export class Connection {
  /** Opens `url` (ws:// or wss://) and says Hello with `token`; resolves to the HelloReply. */
  static async open(url, token, onPush, onClose) {
    const c = new Connection(url, onPush, onClose);
    await c.opened;
    c.hello = await c.call("hello", { protocol_version: PROTOCOL_VERSION, client: "relit-web 0.1", token });
    return c;
  }

  constructor(url, onPush, onClose) {
    this.next = 1;
    this.pending = new Map();
    this.onPush = onPush;
    this.closed = false;
    this.ws = new WebSocket(url);
    this.ws.binaryType = "arraybuffer";
    this.opened = new Promise((resolve, reject) => {
      this.ws.onopen = () => resolve();
      this.ws.onerror = () => reject(new Error(`cannot connect to ${url}`));
    });
    this.ws.onmessage = (ev) => this.receive(ev.data);
    this.ws.onclose = (ev) => {
      this.closed = true;
      const why = new Error(`disconnected${ev.reason ? ": " + ev.reason : ""}`);
      for (const { reject } of this.pending.values()) reject(why);
      this.pending.clear();
      if (onClose) onClose(why);
    };
  }

  receive(data) {
    let env;
    try {
      env = Envelope.decode(new Uint8Array(data));
    } catch (e) {
      console.error("undecodable message from the server", e);
      return;
    }
    const which = env.body;
    const body = env[which];
    if (env.request_id === 0 || !this.pending.has(Number(env.request_id))) {
      if (which === "error") console.warn("server:", ErrorCode[body.code], body.message);
      if (this.onPush) this.onPush(which, body);
      return;
    }
    const { resolve, reject } = this.pending.get(Number(env.request_id));
    this.pending.delete(Number(env.request_id));
    if (which === "error") reject(new RelitError(ErrorCode[body.code] || String(body.code), body.message));
    else resolve(body);
  }

  /** Sends request `name` (an Envelope body field: "open_session", ...) and waits for its reply. */
  call(name, message) {
    const id = this.next++;
    const env = Envelope.create({ request_id: id, [name]: message });
    const bytes = Envelope.encode(env).finish();
    return new Promise((resolve, reject) => {
      if (this.closed) return reject(new Error("disconnected"));
      this.pending.set(id, { resolve, reject });
      this.ws.send(bytes);
    });
  }

  close() {
    this.ws.close();
  }
}

/** A rig field value as the protocol's Value message: numbers, flags, text, vectors (and
 * `[]`), linking lists of object ids and names (ids), structured values such as blockers (json),
 * null clears the field. */
export function value(v) {
  if (typeof v === "number") return { number: v };
  if (typeof v === "boolean") return { flag: v };
  if (typeof v === "string") return { text: v };
  if (Array.isArray(v)) {
    if (v.every((x) => typeof x === "number")) return { vector: { v } };
    if (v.every((x) => typeof x === "number" || typeof x === "string")) {
      return { ids: { ids: v.filter((x) => typeof x === "number"), names: v.filter((x) => typeof x === "string") } };
    }
    return { json: JSON.stringify(v) };
  }
  if (v === null) return { clear: {} };
  throw new Error(`cannot send ${JSON.stringify(v)} as a field value`);
}
