// WebXR hand joints -> the protocol's wrist pose + 21 keypoints in the wrist frame, using the
// server's table (GET /web/hand_layouts.json, generated from protocol/hand_layouts.py) so the
// page maps joints exactly the way the Python bridges do (protocol.hand_layouts.wrist_frame_hand).
import { matrixToQuat, rigidFromColumnMajor } from './rotations.js';

export async function loadHandLayouts() {
  const response = await fetch('/web/hand_layouts.json');
  if (!response.ok) throw new Error(`hand layouts: HTTP ${response.status}`);
  return response.json();
}

// joints: array (device order) of {R: row-major 3x3, p: [3]} in one frame (the XR reference
// space). Returns {wrist: {p, q}, keypoints: [[x,y,z] x 21]} or throws on a degenerate wrist.
export function wristFrameHand(joints, layout) {
  const indices = layout.keypoint_indices;
  const wrist = joints[indices[0]];
  const R = wrist.R;
  const keypoints = indices.map((i) => {
    const d = [joints[i].p[0] - wrist.p[0], joints[i].p[1] - wrist.p[1],
               joints[i].p[2] - wrist.p[2]];
    // R^T d: the offset expressed in the wrist joint's own axes.
    return [R[0] * d[0] + R[3] * d[1] + R[6] * d[2],
            R[1] * d[0] + R[4] * d[1] + R[7] * d[2],
            R[2] * d[0] + R[5] * d[1] + R[8] * d[2]];
  });
  return { wrist: { p: wrist.p.slice(), q: matrixToQuat(R) }, keypoints };
}

// The 25 joint poses of a WebXR XRHand in `refSpace`, in the layout's joint order; null when
// any joint is not tracked this frame.
export function webxrJointPoses(frame, hand, refSpace, layout) {
  const poses = [];
  for (const id of layout.joint_ids) {
    const space = hand.get(id);
    const pose = space ? frame.getJointPose(space, refSpace) : null;
    if (!pose) return null;
    poses.push(rigidFromColumnMajor(pose.transform.matrix));
  }
  return poses;
}

export function pinchDistance(joints, layout) {
  const tips = { thumb: layout.joint_ids.indexOf('thumb-tip'),
                 index: layout.joint_ids.indexOf('index-finger-tip') };
  const a = joints[tips.thumb].p;
  const b = joints[tips.index].p;
  return Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
}
