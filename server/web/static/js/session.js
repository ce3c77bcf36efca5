// One operator connection over the session's WebSocket: hello (token inside, as browsers
// cannot set headers), welcome, then latest-wins state, events, errors and round trips.
import { MessageCounter, helloBody, nowSeconds } from './protocol.js';

// Waits between resume attempts: about 15 s in all, the server's default resume grace.
const RESUMABLE_WAIT_MS = [100, 250, 500, 1000, 2000, 2000, 2000, 2000, 2000, 2000];
const TERMINAL_CODES = new Set([1000, 1008, 1009, 4000, 4001, 4002, 4004, 4009, 4010, 4011,
                                4012]);

export function operatorUrl(sessionId) {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${scheme}//${location.host}/api/v1/sessions/${encodeURIComponent(sessionId)}/operator`;
}

export class OperatorSession extends EventTarget {
  constructor(sessionId, token) {
    super();
    this.sessionId = sessionId;
    this.token = token;
    this.counter = new MessageCounter();
    this.welcome = null;
    this.state = null;
    this.stateCount = 0;
    this.resumeToken = null;
    this.device = null;
    this.ws = null;
    this.closedByUs = false;
    this.lost = null;
    this.inputRttMs = null;   // input -> state that applied it, measured with echo_t
    this.serverLatencyMs = null;
    this.lastEchoSeq = null;
    this.errors = [];
    this.sent = [];           // the last few messages sent (for the page's test hooks)
  }

  get connected() {
    return this.ws !== null && this.ws.readyState === WebSocket.OPEN && this.welcome !== null;
  }

  connect() {
    return this._open(null);
  }

  _open(resumeToken) {
    return new Promise((resolve, reject) => {
      const ws = new WebSocket(operatorUrl(this.sessionId));
      let welcomed = false;
      ws.onopen = () => ws.send(JSON.stringify(this.counter.stamp(
        helloBody(this.sessionId, this.token, resumeToken))));
      ws.onmessage = (event) => {
        if (typeof event.data !== 'string') return;  // we asked for JSON
        let message;
        try { message = JSON.parse(event.data); } catch { return; }
        if (!welcomed) {
          if (message.type === 'welcome') {
            welcomed = true;
            this.ws = ws;
            this.welcome = message;
            this.resumeToken = message.resume_token;
            this.dispatchEvent(new CustomEvent('welcome', { detail: message }));
            resolve(message);
          } else if (message.type === 'error') {
            reject(new Error(`${message.code}: ${message.message}`));
          }
          return;
        }
        this._dispatch(message);
      };
      ws.onclose = (event) => {
        if (!welcomed) {
          reject(new Error(`connection closed before welcome (${event.code} ${event.reason})`));
          return;
        }
        if (this.ws === ws) this.ws = null;
        this.dispatchEvent(new CustomEvent('closed', { detail: event }));
        if (!this.closedByUs && !TERMINAL_CODES.has(event.code)) this._resume();
        else if (!this.closedByUs) this.lost = `${event.code} ${event.reason}`;
      };
    });
  }

  async _resume() {
    for (const wait of RESUMABLE_WAIT_MS) {
      await new Promise((r) => setTimeout(r, wait));
      if (this.closedByUs) return;
      try {
        await this._open(this.resumeToken);
        if (this.device) this.send(this.device);
        this.dispatchEvent(new CustomEvent('resumed'));
        return;
      } catch (error) {
        if (/auth_failed|session_not_found/.test(String(error))) break;
      }
    }
    this.lost = 'could not resume';
    this.dispatchEvent(new CustomEvent('lost'));
  }

  _dispatch(message) {
    if (message.type === 'state') {
      this.state = message;
      this.stateCount += 1;
      if (message.echo_seq !== null && message.echo_seq !== undefined
          && message.echo_seq !== this.lastEchoSeq && message.echo_t !== null) {
        // Only the first state applying an input measures it; later ones repeat the echo.
        this.lastEchoSeq = message.echo_seq;
        this.inputRttMs = (nowSeconds() - message.echo_t) * 1000;
        this.serverLatencyMs = message.timing?.latency_ms ?? null;
      }
      this.dispatchEvent(new CustomEvent('state', { detail: message }));
    } else if (message.type === 'event') {
      this.dispatchEvent(new CustomEvent('event', { detail: message }));
    } else if (message.type === 'error') {
      this.errors.push(message);
      if (this.errors.length > 200) this.errors.shift();
      this.dispatchEvent(new CustomEvent('servererror', { detail: message }));
    }
  }

  // Stream samples (controller, hand) are dropped while disconnected: a stale pose is
  // worthless after reconnecting. Returns the stamped message, or null if dropped.
  send(body) {
    if (!this.connected) return null;
    const message = this.counter.stamp(body);
    if (body.type === 'device') this.device = body;
    this.ws.send(JSON.stringify(message));
    this.sent.push(message);
    if (this.sent.length > 64) this.sent.shift();
    this.dispatchEvent(new CustomEvent('sent', { detail: message }));
    return message;
  }

  close() {
    this.closedByUs = true;
    if (this.ws) this.ws.close(1000, 'operator done');
    this.ws = null;
  }
}
