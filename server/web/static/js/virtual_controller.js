// Motion commands -> a virtual 6-DoF controller, the same rules as the Python controller
// bridge (clients/controller_bridge/virtual_controller.py): the clutch engages automatically
// while motion is commanded and lingers briefly after; motion on the engaging tick is not
// integrated (the server anchors the stroke at the first engaged sample).
import { quatFromRotvec, quatMultiply, quatNormalize } from './rotations.js';

export class VirtualController {
  constructor({ lingerS = 0.4 } = {}) {
    this.lingerS = lingerS;
    this.position = [0, 0, 0];
    this.quaternion = [1, 0, 0, 0];
    this.trigger = 0;
    this.engaged = false;
    this.lastMotionT = null;
  }

  // frame: {linear:[3] m/s, angular:[3] rad/s, step:[3] m, trigger: 0..1|null, triggerRate}
  update(frame, dt, now) {
    const moving = [frame.linear, frame.angular, frame.step || [0, 0, 0]]
      .some((v) => v.some((c) => c !== 0));
    const wasEngaged = this.engaged;
    if (moving) {
      this.lastMotionT = now;
      this.engaged = true;
    } else if (this.engaged && (this.lastMotionT === null || now - this.lastMotionT > this.lingerS)) {
      this.engaged = false;
    }
    if (wasEngaged && this.engaged && moving) {
      const step = frame.step || [0, 0, 0];
      this.position = this.position.map((c, i) => c + frame.linear[i] * dt + step[i]);
      const turn = frame.angular.map((c) => c * dt);
      this.quaternion = quatNormalize(quatMultiply(quatFromRotvec(turn), this.quaternion));
    }
    if (frame.trigger !== null && frame.trigger !== undefined) this.trigger = frame.trigger;
    this.trigger = Math.min(1, Math.max(0, this.trigger + (frame.triggerRate || 0) * dt));
    return { position: this.position.slice(), quaternion: this.quaternion.slice(),
             trigger: this.trigger, grip: this.engaged ? 1 : 0 };
  }
}
