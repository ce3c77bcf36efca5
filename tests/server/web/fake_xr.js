// An injected WebXR input layer for the page tests (there is no headset here): a minimal
// navigator.xr whose immersive session reports input sources the test scripts. It implements
// exactly the WebXR surface the page's xr_input.js reads: XRSession.inputSources,
// requestReferenceSpace, requestAnimationFrame; XRFrame.getPose / getJointPose;
// XRInputSource.handedness / gripSpace / gamepad.buttons / hand (a Map of joint spaces) /
// profiles. Poses are {p: [x,y,z], q: [w,x,y,z]} in the 'local-floor' space.
(() => {
  const sources = [];
  let animation = null;

  function columnMajor(p, q) {
    const [w, x, y, z] = q;
    return new Float32Array([
      1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y), 0,
      2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x), 0,
      2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y), 0,
      p[0], p[1], p[2], 1,
    ]);
  }

  function transform(p, q) {
    return { position: { x: p[0], y: p[1], z: p[2], w: 1 },
             orientation: { x: q[1], y: q[2], z: q[3], w: q[0] }, matrix: columnMajor(p, q) };
  }

  function makeSource(spec) {
    const source = { handedness: spec.handedness, targetRayMode: 'tracked-pointer',
                     profiles: spec.profiles || [`fake-${spec.kind}`], spec };
    if (spec.kind === 'controller') {
      source.gripSpace = { source };
      source.targetRaySpace = { source };
      source.gamepad = { mapping: 'xr-standard', axes: [0, 0, 0, 0],
                         buttons: Array.from({ length: 6 }, () => ({ pressed: false, value: 0 })) };
      source.hand = null;
    } else {
      source.hand = new Map(spec.jointIds.map((id, index) => [id, { source, index }]));
      source.gamepad = null;
    }
    return source;
  }

  const frame = {
    getPose(space) {
      const spec = space.source.spec;
      return spec.pose ? { transform: transform(spec.pose.p, spec.pose.q), emulatedPosition: false }
        : null;
    },
    getJointPose(space) {
      const matrix = space.source.spec.joints[space.index];   // 16 numbers, column-major
      const m = Float32Array.from(matrix);
      return { transform: { matrix: m, position: { x: m[12], y: m[13], z: m[14], w: 1 } },
               radius: 0.008 };
    },
  };

  const session = {
    inputSources: sources,
    enabledFeatures: ['local-floor', 'hand-tracking'],
    renderState: {},
    async requestReferenceSpace(type) { return { type }; },
    requestAnimationFrame(callback) {
      return setTimeout(() => {
        if (animation) animation(performance.now());
        callback(performance.now(), frame);
      }, 1000 / 60);
    },
    cancelAnimationFrame(id) { clearTimeout(id); },
    addEventListener() {}, removeEventListener() {},
    async end() {},
    updateRenderState() {},
  };
  session.frame = frame;

  Object.defineProperty(navigator, 'xr', {
    configurable: true,
    value: {
      async isSessionSupported(mode) { return mode === 'immersive-vr'; },
      async requestSession() { return session; },
      addEventListener() {}, removeEventListener() {},
    },
  });

  window.__fakeXR = {
    session,
    setSources(specs) {
      sources.length = 0;
      for (const spec of specs) sources.push(makeSource(spec));
    },
    source(handedness, kind) {
      return sources.find((s) => s.handedness === handedness && (s.hand ? 'hand' : 'controller') === kind);
    },
    press(handedness, index, isPressed, value = isPressed ? 1 : 0) {
      const s = this.source(handedness, 'controller');
      s.gamepad.buttons[index] = { pressed: isPressed, value };
    },
    // Move a controller from its pose by `delta` metres over `seconds`, linearly.
    glide(handedness, delta, seconds) {
      const spec = this.source(handedness, 'controller').spec;
      const start = spec.pose.p.slice();
      const t0 = performance.now();
      animation = (now) => {
        const a = Math.min(1, (now - t0) / (seconds * 1000));
        spec.pose = { p: start.map((c, i) => c + a * delta[i]), q: spec.pose.q };
        if (a >= 1) animation = null;
      };
    },
    setJoints(handedness, joints) {
      this.source(handedness, 'hand').spec.joints = joints;
    },
  };
})();
