// The operator page: join or create a session, stream desktop or WebXR input, draw the robot,
// show who has control and the latency. Test hooks live on `window.tandem`.
import { Calibration, forwardAlignment, loadCalibration, saveCalibration } from './calibration.js';
import {
  apiFetch, apiKey, cleanAddress, readAddress, rememberToken, setApiKey,
} from './credentials.js';
import { DesktopInput, HELP } from './desktop_input.js';
import { loadHandLayouts } from './hand_mapping.js';
import { handStatus } from './hand_status.js';
import {
  controllerBody, deviceBody, handBody, intentBody, nowSeconds, pose, rewindBody,
} from './protocol.js';
import { PageRecorder } from './recorder.js';
import { RobotView } from './robot_view.js';
import { OperatorSession } from './session.js';
import { requestXRSession, XRInput, xrSupported } from './xr_input.js';

const TICK_HZ = 30;
const XR_MAX_HZ = 60;
const $ = (id) => document.getElementById(id);

const tandem = {
  session: null, view: null, desktop: null, xr: null, layouts: null,
  device: null, calibration: new Calibration(), sentIntents: [], sentRewinds: [],
  lastController: null,
  lastHand: null, ready: false, error: null, events: [], recorder: new PageRecorder(),
};
window.tandem = tandem;

function logEvent(text) {
  tandem.events.push(text);
  const item = document.createElement('li');
  item.textContent = text;
  $('events').prepend(item);
  while ($('events').children.length > 50) $('events').lastChild.remove();
}

function showState(state) {
  $('control-source').textContent = state.control.source;
  $('control-trigger').textContent = state.control.trigger;
  $('clutch').textContent = state.clutch ? 'on' : 'off';
  const hand = handStatus(state.hand);
  showHand(hand);
  $('episode').textContent = state.episode ?? '-';
  $('step').textContent = state.step;
  const rtt = tandem.session.inputRttMs;
  const server = tandem.session.serverLatencyMs;
  $('latency').textContent = rtt === null ? '-'
    : `${rtt.toFixed(0)} ms${server !== null ? ` (server ${server.toFixed(1)} ms)` : ''}`;
  const now = performance.now();
  if (tandem.xr?.active && now - (tandem.hudAt ?? 0) > 250) {
    tandem.hudAt = now;
    tandem.view.setHud([`${state.control.source} (${state.control.trigger})`
                        + (hand ? ` · ${hand.short}` : ''),
                        `clutch ${state.clutch ? 'on' : 'off'} · ${$('latency').textContent}`]);
  }
}

// The hand policy's badge (copilot): hidden when the operator's own input drives the hand.
function showHand(hand) {
  const badge = $('hand-status');
  badge.hidden = hand === null;
  if (hand === null) return;
  badge.textContent = hand.text;
  badge.dataset.phase = hand.phase;
  badge.dataset.releasable = String(hand.releasable);
}

// Announce the device (and load its calibration) when what the operator drives with changes.
async function useDevice(kind, frame, model) {
  const key = `${kind}|${frame}|${model}`;
  if (tandem.device?.key === key) return;
  tandem.device = { key, kind, frame, model };
  tandem.session.send(deviceBody({ kind, frame, model, rateHz: TICK_HZ,
                                   operator: operatorName() }));
  $('device-label').textContent = `${kind} ${model}`;
  tandem.calibration = new Calibration();
  const operator = operatorName();
  if (!operator) return;
  try {
    const saved = await loadCalibration(operator, kind, model);
    if (saved && tandem.device?.key === key) {
      tandem.calibration = saved;
      $('scale').value = saved.scale;
      $('calibration-status').textContent = `using ${operator}'s saved calibration`;
    }
  } catch (error) {
    $('calibration-status').textContent = String(error);
  }
}

function operatorName() {
  return $('operator').value.trim() || null;
}

function sendIntent(intent) {
  const sent = tandem.session?.send(intentBody(intent, 'button'));
  if (sent) tandem.sentIntents.push({ intent, seq: sent.seq });
  logEvent(`sent ${intent}`);
}

function sendRewind() {
  const seconds = Number($('rewind-seconds').value);
  if (!(seconds > 0)) { logEvent('rewind: enter how many seconds back'); return; }
  const sent = tandem.session?.send(rewindBody(seconds, tandem.session.state?.episode));
  if (sent) tandem.sentRewinds.push({ seconds, seq: sent.seq });
  logEvent(`sent rewind ${seconds} s`);
}

function sendController({ position, quaternion, trigger, grip, buttons = [] }) {
  const [p, q] = tandem.calibration.apply(position, quaternion);
  const sent = tandem.session.send(controllerBody(pose(p, q), { trigger, grip, buttons }));
  if (sent) tandem.lastController = sent;
}

function startDesktopLoop() {
  let last = nowSeconds();
  tandem.tickGapsMs = [];
  setInterval(() => {
    const now = nowSeconds();
    tandem.tickGapsMs.push((now - last) * 1000);
    if (tandem.tickGapsMs.length > 90) tandem.tickGapsMs.shift();
    if (!tandem.session?.connected || tandem.xr?.active) { last = now; return; }
    const { sample, intents } = tandem.desktop.tick(now - last, now);
    last = now;
    useDevice('keyboard', 'z_up', 'browser');
    sendController(sample);
    intents.forEach(sendIntent);
  }, 1000 / TICK_HZ);
}

function xrHandlers() {
  let lastSent = 0;
  const throttle = () => {
    const now = performance.now();
    if (now - lastSent < 1000 / XR_MAX_HZ) return false;
    lastSent = now;
    return true;
  };
  return {
    onController: ({ pose: wire, trigger, grip, buttons, model }) => {
      useDevice('controller', 'y_up', model);
      if (throttle()) sendController({ position: wire.p, quaternion: wire.q, trigger, grip, buttons });
    },
    onHand: ({ wrist, keypoints, handedness, model }) => {
      useDevice('vr_hand', 'y_up', model);
      if (!throttle()) return;
      const [p, q] = tandem.calibration.apply(wrist.p, wrist.q);
      const sent = tandem.session.send(handBody(pose(p, q), keypoints, { handedness }));
      if (sent) tandem.lastHand = sent;
    },
    onIntent: sendIntent,
    onForwardStroke: async (start, end) => {
      try {
        const rotation = forwardAlignment(start, end, 'y_up');
        tandem.calibration = new Calibration({ ...tandem.calibration.toJSON(), rotation });
        logEvent('forward re-aimed');
        await persistCalibration();
      } catch (error) {
        logEvent(String(error));
      }
    },
  };
}

async function persistCalibration() {
  const operator = operatorName();
  if (!operator || !tandem.device) {
    $('calibration-status').textContent = 'enter an operator name to save calibrations';
    return;
  }
  tandem.calibration = await saveCalibration(operator, tandem.device.kind, tandem.device.model,
                                             tandem.calibration);
  $('calibration-status').textContent = `saved for ${operator} / ${tandem.device.kind}`;
}

async function enterXR() {
  const session = await requestXRSession();
  const refSpace = await session.requestReferenceSpace('local-floor');
  tandem.view.renderer.xr.setReferenceSpaceType('local-floor');
  const input = new XRInput(tandem.layouts, xrHandlers());
  tandem.xr = { session, refSpace, input, active: true, rendering: false };
  session.addEventListener('end', () => { tandem.xr.active = false; });
  const onFrame = (time, frame) => {
    if (frame && tandem.session?.connected) {
      input.processFrame(frame, refSpace, session.inputSources);
    }
  };
  if (typeof window.XRSession !== 'undefined' && session instanceof window.XRSession) {
    // On a headset three.js drives the XR frame loop and renders the scene in stereo.
    tandem.view.useXRLayout();
    await tandem.view.renderer.xr.setSession(session);
    tandem.view.renderer.setAnimationLoop((time, frame) => {
      onFrame(time, frame);
      tandem.view.render();
    });
    tandem.xr.rendering = true;
  } else {
    // Not a browser XRSession (an injected input layer in tests): input only, desktop view.
    const loop = (time, frame) => { onFrame(time, frame); session.requestAnimationFrame(loop); };
    session.requestAnimationFrame(loop);
  }
  logEvent('entered VR');
}

async function connect(sessionId, token) {
  const session = new OperatorSession(sessionId, token);
  tandem.session = session;
  session.addEventListener('sent', (e) => tandem.recorder.add(e.detail));
  session.addEventListener('state', (e) => {
    tandem.view.applyState(e.detail);
    showState(e.detail);
  });
  session.addEventListener('event', (e) => logEvent(`${e.detail.kind} ${JSON.stringify(e.detail.data)}`));
  session.addEventListener('servererror', (e) => logEvent(`error ${e.detail.code}: ${e.detail.message}`));
  session.addEventListener('closed', () => { $('connection').dataset.state = 'disconnected'; $('connection').textContent = 'reconnecting'; });
  session.addEventListener('resumed', () => { $('connection').dataset.state = 'connected'; $('connection').textContent = 'connected'; });
  session.addEventListener('lost', () => { $('connection').dataset.state = 'lost'; $('connection').textContent = `lost (${session.lost})`; });
  tandem.device = null;
  const welcome = await session.connect();
  $('connection').dataset.state = 'connected';
  $('connection').textContent = 'connected';
  logEvent(`joined ${welcome.task} on ${welcome.robot} (${welcome.mode})`);
  await tandem.view.loadRobot(welcome.robot);
  tandem.ready = true;
  rememberToken(sessionId, token);  // for a reload of this tab; never in the address
  cleanAddress(sessionId, operatorName());
}

async function createSession() {
  const body = { task: $('new-task').value.trim() || 'pick_place' };
  const robot = $('new-robot').value.trim();
  if (robot) body.robot = robot;
  const operator = operatorName();
  if (operator) body.operator = operator;
  const created = await (await apiFetch('/api/v1/sessions', {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
  })).json();
  if (!created.id) throw new Error(JSON.stringify(created.detail ?? created));
  const start = await apiFetch(`/api/v1/sessions/${created.id}/start`, { method: 'POST' });
  if (!start.ok) throw new Error(`start: HTTP ${start.status}`);
  return created;
}

// Software WebGL (a laptop without a GPU, headless CI) can take tens of milliseconds a frame,
// and the input loop shares this thread: render only when something changed, at most
// view.maxRenderHz, and keep rendering below half of the thread's time.
function renderLoop() {
  const view = tandem.view;
  const now = performance.now();
  if (!tandem.xr?.rendering && view.dirty && now >= (tandem.nextRenderAt ?? 0)) {
    view.render();
    const took = performance.now() - now;
    tandem.renderMs = took;
    tandem.nextRenderAt = now + Math.max(1000 / view.maxRenderHz, 2 * took);
  }
  requestAnimationFrame(renderLoop);
}

async function main() {
  tandem.view = new RobotView($('view'));
  tandem.desktop = new DesktopInput($('view'), { cameraYaw: () => tandem.view.cameraYaw() });
  $('desktop-help').textContent = HELP;
  tandem.layouts = await loadHandLayouts();
  renderLoop();
  startDesktopLoop();
  if (await xrSupported()) $('enter-xr').disabled = false;
  $('enter-xr').addEventListener('click', () => enterXR().catch((e) => logEvent(String(e))));
  $('rewind').addEventListener('click', sendRewind);
  $('record').addEventListener('click', () => {
    if (tandem.recorder.active) {
      tandem.recorder.stop();
      $('record').textContent = 'Record';
      tandem.recorder.download();
    } else {
      tandem.recorder.start(tandem.device);
      $('record').textContent = 'Stop and save recording';
    }
  });
  $('save-calibration').addEventListener('click', () => {
    tandem.calibration = new Calibration({ ...tandem.calibration.toJSON(),
                                           scale: Number($('scale').value) || 1 });
    persistCalibration().catch((e) => { $('calibration-status').textContent = String(e); });
  });
  const address = readAddress();
  if (address.operator) $('operator').value = address.operator;
  $('api-key').value = apiKey();
  const keepKey = () => setApiKey($('api-key').value.trim());
  $('api-key').addEventListener('change', () => { keepKey(); fillOperator(); });
  const run = (promise) => promise.catch((error) => {
    tandem.error = String(error);
    logEvent(String(error));
  });
  $('join-form').addEventListener('submit', (e) => {
    e.preventDefault();
    keepKey();
    run(connect($('session-id').value.trim(), $('session-token').value.trim()));
  });
  $('create').addEventListener('click', () => {
    keepKey();
    run(createSession().then((created) => connect(created.id, created.operator_token)));
  });
  await fillOperator();
  if (address.session && address.token) {
    $('session-id').value = address.session;
    $('session-token').value = address.token;
    await run(connect(address.session, address.token));
  }
}

// An operator key acts as the operator of its name: with one, that is the page's operator.
async function fillOperator() {
  if (operatorName() || !apiKey()) return;
  try {
    const response = await apiFetch('/api/v1/me');
    const me = response.ok ? await response.json() : null;
    if (me?.role === 'operator' && !operatorName()) $('operator').value = me.name;
  } catch (error) {
    logEvent(`API key: ${error}`);
  }
}

main().catch((error) => { tandem.error = String(error); console.error(error); });
