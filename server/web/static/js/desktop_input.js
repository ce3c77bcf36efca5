// Keyboard + mouse on a desktop browser -> controller samples in the z_up frame (robot base
// axes: +x forward, +y left, +z up). Keys are held (the browser reports releases), so they
// command velocities; the clutch is automatic (see virtual_controller.js).
//
//   W/S forward/back   A/D left/right   R/F up/down   Q/E yaw left/right
//   I/K pitch down/up  U/O roll         C (hold) close the hand, V (hold) open, X toggle
//   G request grasp    T take over      B hand back   N reset   Y mark success
//   Shift + drag on the view: move in the horizontal plane, relative to the camera
import { INTENTS } from './protocol.js';
import { VirtualController } from './virtual_controller.js';

const LINEAR = { KeyW: [0, 1], KeyS: [0, -1], KeyA: [1, 1], KeyD: [1, -1], KeyR: [2, 1],
                 KeyF: [2, -1], ArrowUp: [0, 1], ArrowDown: [0, -1], ArrowLeft: [1, 1],
                 ArrowRight: [1, -1], PageUp: [2, 1], PageDown: [2, -1] };
const ANGULAR = { KeyQ: [2, 1], KeyE: [2, -1], KeyI: [1, 1], KeyK: [1, -1], KeyU: [0, -1],
                  KeyO: [0, 1] };
const INTENT_KEYS = { KeyG: INTENTS.REQUEST_GRASP, KeyT: INTENTS.TAKE_OVER,
                      KeyB: INTENTS.HAND_BACK, KeyN: INTENTS.RESET, KeyY: INTENTS.MARK_SUCCESS };
export const HELP = 'W/S A/D R/F move · Q/E I/K U/O rotate · hold C close, V open, X toggle hand'
  + ' · G grasp · T take over · B hand back · N reset · Shift+drag move';

export class DesktopInput {
  constructor(element, { maxLinear = 0.15, maxAngular = 0.8, dragGain = 0.0015,
                         cameraYaw = () => 0 } = {}) {
    this.maxLinear = maxLinear;
    this.maxAngular = maxAngular;
    this.dragGain = dragGain;
    this.cameraYaw = cameraYaw;
    this.held = new Set();
    this.pendingIntents = [];
    this.pendingStep = [0, 0, 0];
    this.toggleClosed = null;
    this.controller = new VirtualController();
    this._drag = null;
    this._onKeyDown = (e) => this.keyDown(e.code, e.repeat, e);
    this._onKeyUp = (e) => this.held.delete(e.code);
    window.addEventListener('keydown', this._onKeyDown);
    window.addEventListener('keyup', this._onKeyUp);
    window.addEventListener('blur', () => this.held.clear());
    if (element) this._attachMouse(element);
  }

  keyDown(code, repeat = false, event = null) {
    const target = event?.target;
    if (target && (target.tagName === 'INPUT' || target.tagName === 'SELECT')) return;
    this.held.add(code);
    if (repeat) return;
    if (code in INTENT_KEYS) this.pendingIntents.push(INTENT_KEYS[code]);
    if (code === 'KeyX') this.toggleClosed = !(this.controller.trigger > 0.5);
  }

  _attachMouse(element) {
    element.addEventListener('pointerdown', (e) => {
      if (e.shiftKey) {
        this._drag = { x: e.clientX, y: e.clientY };
        e.stopPropagation();
      }
    }, true);
    window.addEventListener('pointermove', (e) => {
      if (!this._drag) return;
      const dx = e.clientX - this._drag.x;
      const dy = e.clientY - this._drag.y;
      this._drag = { x: e.clientX, y: e.clientY };
      // Screen motion -> horizontal base-frame motion, relative to where the camera looks.
      const yaw = this.cameraYaw();
      const forward = -dy * this.dragGain;
      const right = dx * this.dragGain;
      this.pendingStep[0] += forward * Math.cos(yaw) + right * Math.sin(yaw);
      this.pendingStep[1] += forward * Math.sin(yaw) - right * Math.cos(yaw);
    });
    window.addEventListener('pointerup', () => { this._drag = null; });
  }

  // One tick: the controller sample and the intents pressed since the last tick.
  tick(dt, now) {
    const linear = [0, 0, 0];
    const angular = [0, 0, 0];
    for (const code of this.held) {
      if (code in LINEAR) linear[LINEAR[code][0]] += LINEAR[code][1] * this.maxLinear;
      if (code in ANGULAR) angular[ANGULAR[code][0]] += ANGULAR[code][1] * this.maxAngular;
    }
    let trigger = null;
    if (this.toggleClosed !== null) {
      trigger = this.toggleClosed ? 1 : 0;
      this.toggleClosed = null;
    }
    const triggerRate = (this.held.has('KeyC') ? 2 : 0) - (this.held.has('KeyV') ? 2 : 0);
    const step = this.pendingStep;
    this.pendingStep = [0, 0, 0];
    const sample = this.controller.update({ linear, angular, step, trigger, triggerRate }, dt, now);
    const intents = this.pendingIntents;
    this.pendingIntents = [];
    return { sample, intents };
  }

  dispose() {
    window.removeEventListener('keydown', this._onKeyDown);
    window.removeEventListener('keyup', this._onKeyUp);
  }
}
