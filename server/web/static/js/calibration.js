// Operator-side calibration, the same rule as clients/controller_bridge/calibration.py:
//   p_sent = scale * R @ p_device;  q_sent = q(R) * q_device * q(pose_offset)
// loaded from and saved to /api/v1/calibrations per (operator, device kind, device model),
// with the page's API key.
import { apiFetch } from './credentials.js';
import {
  matrixToQuat, matVec, quatMultiply, quatNormalize, quatToMatrix, rotationAbout,
} from './rotations.js';

export const IDENTITY = [1, 0, 0, 0, 1, 0, 0, 0, 1];
const UP = { y_up: [0, 1, 0], z_up: [0, 0, 1] };
const FORWARD = { y_up: [0, 0, -1], z_up: [1, 0, 0] };
export const MIN_FORWARD_MOTION_M = 0.05;

export class Calibration {
  constructor({ rotation = IDENTITY, scale = 1, offsets = {} } = {}) {
    this.rotation = rotation.slice();
    this.scale = scale;
    this.offsets = { ...offsets };
    this.rotationQuat = matrixToQuat(this.rotation);
  }

  apply(position, quaternion) {
    let p = position.slice();
    let q = quatNormalize(quaternion);
    const offset = this.offsets.pose_offset;
    if (offset) {
      const local = offset.p || [0, 0, 0];
      const r = quatToMatrix(q);
      const moved = matVec(r, local);
      p = [p[0] + moved[0], p[1] + moved[1], p[2] + moved[2]];
      q = quatMultiply(q, quatNormalize(offset.q || [1, 0, 0, 0]));
    }
    const rotated = matVec(this.rotation, p).map((c) => c * this.scale);
    return [rotated, quatNormalize(quatMultiply(this.rotationQuat, q))];
  }

  toJSON() {
    return { rotation: this.rotation, scale: this.scale, offsets: this.offsets };
  }
}

// The rotation about the frame's up axis turning the operator's forward stroke into the
// frame's forward direction (what the server's alignment assumes points at the robot).
export function forwardAlignment(start, end, frame = 'y_up') {
  const up = UP[frame];
  const forward = FORWARD[frame];
  const stroke = end.map((c, i) => c - start[i]);
  const along = stroke[0] * up[0] + stroke[1] * up[1] + stroke[2] * up[2];
  const h = stroke.map((c, i) => c - along * up[i]);
  const length = Math.hypot(...h);
  if (!(length >= MIN_FORWARD_MOTION_M)) {
    throw new Error(`move at least ${MIN_FORWARD_MOTION_M * 100} cm towards the robot`);
  }
  const d = h.map((c) => c / length);
  const cross = [d[1] * forward[2] - d[2] * forward[1], d[2] * forward[0] - d[0] * forward[2],
                 d[0] * forward[1] - d[1] * forward[0]];
  const sin = cross[0] * up[0] + cross[1] * up[1] + cross[2] * up[2];
  const cos = d[0] * forward[0] + d[1] * forward[1] + d[2] * forward[2];
  return rotationAbout(up, Math.atan2(sin, cos));
}

export async function loadCalibration(operator, kind, model) {
  const query = new URLSearchParams({ operator, device_kind: kind, device_model: model });
  const response = await apiFetch(`/api/v1/calibrations?${query}`);
  if (response.status === 404) return null;
  if (!response.ok) throw new Error(`calibration: HTTP ${response.status}`);
  return new Calibration(await response.json());
}

export async function saveCalibration(operator, kind, model, calibration) {
  const response = await apiFetch('/api/v1/calibrations', {
    method: 'PUT', headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ operator, device_kind: kind, device_model: model,
                           ...calibration.toJSON() }),
  });
  if (!response.ok) throw new Error(`calibration: HTTP ${response.status} ${await response.text()}`);
  return new Calibration(await response.json());
}
