// Tandem operator protocol, browser side: JSON text frames only (the binary codec is optional).
// Field names and meanings are those of `protocol/messages.py`; poses are {p: [x,y,z] metres,
// q: [w,x,y,z]}. `seq` increases for every message this page sends; `t` is the page's
// monotonic clock in seconds (performance.now), echoed back by the server in state.echo_t.

export const PROTOCOL_VERSION = 1;

export function nowSeconds() {
  return performance.now() / 1000;
}

export class MessageCounter {
  constructor() {
    this.seq = 0;
  }

  stamp(body) {
    // The server refuses a seq that does not increase: one counter per connection lineage.
    this.seq += 1;
    return { ...body, seq: this.seq, t: nowSeconds() };
  }
}

const clamp01 = (v) => Math.min(1, Math.max(0, Number(v) || 0));
const finite = (values) => values.map((v) => {
  const n = Number(v);
  if (!Number.isFinite(n)) throw new Error(`non-finite value ${v}`);
  return n;
});

export function pose(position, quaternion) {
  return { p: finite(position), q: finite(quaternion) };
}

export function helloBody(sessionId, token, resumeToken) {
  const body = { type: 'hello', v: PROTOCOL_VERSION, session_id: sessionId,
                 client: 'tandem-web', binary: false, token };
  if (resumeToken) body.resume_token = resumeToken;
  return body;
}

export function deviceBody({ kind, frame, handedness = 'right', model = '', rateHz = 30,
                             operator = null }) {
  return { type: 'device', kind, frame, handedness, model: model.slice(0, 128),
           rate_hz: rateHz, operator };
}

export function controllerBody(wirePose, { trigger = 0, grip = 0, buttons = [] } = {}) {
  return { type: 'controller', pose: wirePose, trigger: clamp01(trigger), grip: clamp01(grip),
           buttons: buttons.slice(0, 32) };
}

export function handBody(wirePose, keypoints, { handedness = 'right', pinch = null,
                                                confidence = 1 } = {}) {
  const body = { type: 'hand', wrist: wirePose, keypoints: keypoints.map((k) => finite(k)),
                 handedness, confidence: clamp01(confidence) };
  if (pinch !== null && pinch !== undefined) body.pinch = clamp01(pinch);
  return body;
}

export function intentBody(intent, source = 'button') {
  return { type: 'intent', intent, source };
}

// A rewind: the episode goes `seconds` back, restored from its recorded state, and is recorded
// again from there (docs/protocol.md, "Rewind"); `episode` (optional) names the one meant.
export function rewindBody(seconds, episode = null) {
  const [value] = finite([seconds]);
  const body = { type: 'rewind', seconds: value };
  if (episode !== null && episode !== undefined) body.episode = episode;
  return body;
}

export const INTENTS = Object.freeze({
  CLUTCH_ENGAGE: 'clutch_engage', CLUTCH_RELEASE: 'clutch_release',
  REQUEST_GRASP: 'request_grasp', TAKE_OVER: 'take_over', HAND_BACK: 'hand_back',
  RESET: 'reset', MARK_SUCCESS: 'mark_success', MARK_FAILURE: 'mark_failure',
  END_EPISODE: 'end_episode',
});
