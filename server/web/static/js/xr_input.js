// WebXR operator input (Quest-class headsets): controllers and hand tracking -> protocol
// messages in the y_up frame (the XR 'local-floor' reference space: +y up, -z forward).
//
// Controllers (xr-standard gamepad mapping): right grip (squeeze) = clutch, right trigger =
// hand closure / gripper, right A = request grasp, right B = take over, left X = hand back,
// left Y = mark success; holding the left thumbstick while moving the right controller
// towards the robot re-aims "forward" (the stroke is saved as the operator's calibration).
// Hand tracking (session feature 'hand-tracking'): the right hand streams HandInput, its 25
// joints mapped to the 21 keypoints by the shared table; a left-hand pinch is the clutch
// (clutch_engage / clutch_release intents), since a tracked hand has no button and the right
// hand's own pinch must stay free to grasp.
import { INTENTS } from './protocol.js';
import { pinchDistance, webxrJointPoses, wristFrameHand } from './hand_mapping.js';

const BUTTON = { trigger: 0, squeeze: 1, thumbstick: 3, a: 4, b: 5 };
export const PINCH_ENGAGE_M = 0.02;
export const PINCH_RELEASE_M = 0.04;

function pressed(gamepad, index) {
  return Boolean(gamepad && gamepad.buttons[index] && gamepad.buttons[index].pressed);
}

function value(gamepad, index) {
  return gamepad && gamepad.buttons[index] ? Number(gamepad.buttons[index].value) || 0 : 0;
}

function transformPose(transform) {
  const { position: p, orientation: o } = transform;
  return { p: [p.x, p.y, p.z], q: [o.w, o.x, o.y, o.z] };
}

export class XRInput {
  // handlers: onController({pose, trigger, grip, buttons, model}), onHand({wrist, keypoints,
  // handedness, pinch, model}), onIntent(name), onForwardStroke(start, end)
  constructor(layouts, handlers) {
    this.layout = layouts.layouts.webxr;
    this.handlers = handlers;
    this.previous = new Map();     // button states per handedness, for press edges
    this.leftPinched = false;
    this.strokeStart = null;
    this.lastRightPose = null;
  }

  processFrame(frame, refSpace, inputSources) {
    for (const source of inputSources) {
      if (source.hand) this._hand(frame, refSpace, source);
      else if (source.gamepad && source.gripSpace) this._controller(frame, refSpace, source);
    }
  }

  _edges(key, buttons) {
    const before = this.previous.get(key) || [];
    this.previous.set(key, buttons);
    return buttons.map((down, i) => down && !before[i]);
  }

  _controller(frame, refSpace, source) {
    const pose = frame.getPose(source.gripSpace, refSpace);
    const gamepad = source.gamepad;
    const buttons = gamepad.buttons.map((_, i) => pressed(gamepad, i));
    const edges = this._edges(`controller:${source.handedness}`, buttons);
    if (source.handedness === 'right') {
      if (edges[BUTTON.a]) this.handlers.onIntent(INTENTS.REQUEST_GRASP);
      if (edges[BUTTON.b]) this.handlers.onIntent(INTENTS.TAKE_OVER);
      if (!pose) return;
      const wire = transformPose(pose.transform);
      this.lastRightPose = wire;
      const names = ['trigger', 'squeeze', 'touchpad', 'thumbstick', 'a', 'b']
        .filter((_, i) => buttons[i]);
      this.handlers.onController({ pose: wire, trigger: value(gamepad, BUTTON.trigger),
                                   grip: value(gamepad, BUTTON.squeeze), buttons: names,
                                   model: source.profiles?.[0] || 'webxr-controller' });
    } else if (source.handedness === 'left') {
      if (edges[BUTTON.a]) this.handlers.onIntent(INTENTS.HAND_BACK);
      if (edges[BUTTON.b]) this.handlers.onIntent(INTENTS.MARK_SUCCESS);
      const stick = buttons[BUTTON.thumbstick];
      if (stick && this.strokeStart === null && this.lastRightPose) {
        this.strokeStart = this.lastRightPose.p.slice();
      } else if (!stick && this.strokeStart !== null) {
        const start = this.strokeStart;
        this.strokeStart = null;
        if (this.lastRightPose) this.handlers.onForwardStroke(start, this.lastRightPose.p);
      }
    }
  }

  _hand(frame, refSpace, source) {
    const joints = webxrJointPoses(frame, source.hand, refSpace, this.layout);
    if (!joints) return;
    const pinch = pinchDistance(joints, this.layout);
    if (source.handedness === 'left') {
      if (!this.leftPinched && pinch < PINCH_ENGAGE_M) {
        this.leftPinched = true;
        this.handlers.onIntent(INTENTS.CLUTCH_ENGAGE);
      } else if (this.leftPinched && pinch > PINCH_RELEASE_M) {
        this.leftPinched = false;
        this.handlers.onIntent(INTENTS.CLUTCH_RELEASE);
      }
      return;
    }
    const { wrist, keypoints } = wristFrameHand(joints, this.layout);
    this.handlers.onHand({ wrist, keypoints, handedness: source.handedness,
                           model: source.profiles?.[0] || 'webxr-hand' });
  }
}

export async function xrSupported() {
  return Boolean(navigator.xr && await navigator.xr.isSessionSupported('immersive-vr'));
}

export async function requestXRSession() {
  if (!navigator.xr) throw new Error('WebXR is not available in this browser');
  return navigator.xr.requestSession('immersive-vr', {
    requiredFeatures: ['local-floor'], optionalFeatures: ['hand-tracking'],
  });
}
