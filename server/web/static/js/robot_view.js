// The 3D view: the robot drawn from its URDF (served by /web/api/robots/...) posed by
// state.qpos with our own forward kinematics, the task's objects at their state poses, and the
// end-effector pose the server reports. Everything lives in the robot base frame (z up); one
// group turns it into three.js's y-up world.
import * as THREE from '../vendor/three.module.js';

const BACKGROUND = 0x20242b;
const MESH_HEADER_BYTES = 8;

export function parseMesh(buffer) {
  const view = new DataView(buffer);
  const vertexCount = view.getUint32(0, true);
  const triangleCount = view.getUint32(4, true);
  const positions = new Float32Array(buffer, MESH_HEADER_BYTES, vertexCount * 3);
  const indices = new Uint32Array(buffer, MESH_HEADER_BYTES + vertexCount * 12, triangleCount * 3);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  geometry.setIndex(new THREE.BufferAttribute(indices, 1));
  geometry.computeVertexNormals();
  return geometry;
}

async function fetchMesh(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  return parseMesh(await response.arrayBuffer());
}

function originMatrix(xyz, rpy) {
  // URDF rpy: fixed-axis roll (x), pitch (y), yaw (z) = Rz * Ry * Rx = three's 'ZYX' Euler.
  const matrix = new THREE.Matrix4().makeRotationFromEuler(
    new THREE.Euler(rpy[0], rpy[1], rpy[2], 'ZYX'));
  matrix.setPosition(xyz[0], xyz[1], xyz[2]);
  return matrix;
}

function setPose(object, pose) {
  object.position.set(pose.p[0], pose.p[1], pose.p[2]);
  object.quaternion.set(pose.q[1], pose.q[2], pose.q[3], pose.q[0]);
}

export class RobotModel {
  constructor(model) {
    this.model = model;
    this.root = new THREE.Group();
    this.root.name = 'robot';
    this.joints = new Map();   // name -> {spec, motion: Object3D}
    this.links = new Map();
    this.meshesLoaded = 0;
  }

  async build(robot) {
    const { links, joints } = this.model;
    for (const link of links) {
      const group = new THREE.Group();
      group.name = link.name;
      this.links.set(link.name, group);
    }
    const children = new Set(joints.map((j) => j.child));
    for (const joint of joints) {
      const origin = new THREE.Group();
      origin.matrixAutoUpdate = false;
      origin.matrix.copy(originMatrix(joint.xyz, joint.rpy));
      const motion = new THREE.Group();
      origin.add(motion);
      motion.add(this.links.get(joint.child));
      this.links.get(joint.parent).add(origin);
      this.joints.set(joint.name, { spec: joint, motion });
    }
    for (const link of links) {
      if (!children.has(link.name)) this.root.add(this.links.get(link.name));
    }
    const cache = new Map();
    const loads = [];
    for (const link of links) {
      for (const visual of link.visuals) {
        if (!cache.has(visual.mesh)) {
          cache.set(visual.mesh, fetchMesh(`/web/api/robots/${robot}/meshes/${visual.mesh}.bin`));
        }
        loads.push(cache.get(visual.mesh).then((geometry) => {
          const [r, g, b] = visual.color;
          const material = new THREE.MeshStandardMaterial({
            color: new THREE.Color(r, g, b), metalness: 0.1, roughness: 0.6 });
          const mesh = new THREE.Mesh(geometry, material);
          mesh.matrixAutoUpdate = false;
          mesh.matrix.copy(originMatrix(visual.xyz, visual.rpy))
            .multiply(new THREE.Matrix4().makeScale(...visual.scale));
          this.links.get(link.name).add(mesh);
          this.meshesLoaded += 1;
        }));
      }
    }
    await Promise.all(loads);
    this.setQpos(this.model.rest_qpos);
    return this;
  }

  // qpos: action-order values (arm, then hand); coupled joints follow their drivers.
  setQpos(qpos) {
    const values = new Map();
    this.model.action_joints.forEach((name, i) => values.set(name, qpos[i] ?? 0));
    for (const c of this.model.coupled) {
      values.set(c.name, c.multiplier * (values.get(c.driver) ?? 0) + c.offset);
    }
    for (const [name, { spec, motion }] of this.joints) {
      const q = values.get(name) ?? 0;
      const axis = new THREE.Vector3(...spec.axis).normalize();
      if (spec.type === 'revolute' || spec.type === 'continuous') {
        motion.quaternion.setFromAxisAngle(axis, q);
      } else if (spec.type === 'prismatic') {
        motion.position.copy(axis.multiplyScalar(q));
      }
    }
  }
}

// The WebGL implementation's name, from a throw-away context (so that the real renderer can be
// created with settings that suit it).
export function webglRendererName() {
  const gl = document.createElement('canvas').getContext('webgl2');
  if (!gl) return 'none';
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  gl.getExtension('WEBGL_lose_context')?.loseContext();
  return name;
}

export class RobotView {
  constructor(canvas) {
    this.canvas = canvas;
    this.rendererName = webglRendererName();
    // Software rasterisers (SwiftShader, llvmpipe) burn the CPU the session's own input loop and
    // a local server need: draw fewer, smaller, unsmoothed frames there.
    this.software = /swiftshader|llvmpipe|softpipe|software/i.test(this.rendererName);
    this.maxRenderHz = this.software ? 10 : 60;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: !this.software });
    this.dirty = true;   // something changed since the last render
    this.renderer.setPixelRatio(this.software ? 0.5 : Math.min(2, window.devicePixelRatio || 1));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(BACKGROUND);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.01, 20);
    this.base = new THREE.Group();   // robot base frame (z up) inside three's y-up world
    this.base.rotation.x = -Math.PI / 2;
    this.scene.add(this.base);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x303040, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.8);
    sun.position.set(1.5, 3, 2);
    this.scene.add(sun);
    const grid = new THREE.GridHelper(2, 20, 0x667080, 0x3a4048);
    grid.rotation.x = Math.PI / 2;   // the table top: z = 0 of the base frame
    this.base.add(grid);
    this.eeMarker = new THREE.AxesHelper(0.08);
    this.base.add(this.eeMarker);
    this.objects = new Map();
    this.robot = null;
    this.hud = this._makeHud();
    this.orbit = { yaw: Math.PI * 0.75, pitch: 0.5, distance: 1.6, target: [0.35, 0, 0.15] };
    this._attachOrbit();
    this.resize();
    window.addEventListener('resize', () => this.resize());
  }

  async loadRobot(robot) {
    const response = await fetch(`/web/api/robots/${robot}/model.json`);
    if (!response.ok) throw new Error(`robot model: HTTP ${response.status}`);
    this.robot = await new RobotModel(await response.json()).build(robot);
    this.base.add(this.robot.root);
    this.dirty = true;
    return this.robot;
  }

  // In VR the operator stands behind the robot looking along -z (the y_up convention the
  // server's alignment assumes): put the base ahead of them at table height, +x along -z.
  useXRLayout() {
    this.base.rotation.set(-Math.PI / 2, Math.PI / 2, 0, 'YXZ');
    this.base.position.set(0, 0.75, -0.35);
    this.hud.visible = true;   // the DOM status bar is not visible inside the headset
  }

  // A small text panel in the XR scene, above the robot: who controls it, clutch, latency.
  _makeHud() {
    const canvas = document.createElement('canvas');
    canvas.width = 512;
    canvas.height = 96;
    const texture = new THREE.CanvasTexture(canvas);
    const panel = new THREE.Mesh(new THREE.PlaneGeometry(0.5, 0.094),
                                 new THREE.MeshBasicMaterial({ map: texture, transparent: true }));
    panel.position.set(0, 1.45, -0.9);
    panel.visible = false;
    panel.userData = { canvas, texture, text: [] };
    this.scene.add(panel);
    return panel;
  }

  setHud(lines) {
    const { canvas, texture } = this.hud.userData;
    this.hud.userData.text = lines;
    const context = canvas.getContext('2d');
    context.fillStyle = 'rgba(14, 16, 20, 0.8)';
    context.fillRect(0, 0, canvas.width, canvas.height);
    context.fillStyle = '#dde3ea';
    context.font = '28px sans-serif';
    lines.slice(0, 2).forEach((line, i) => context.fillText(line, 16, 38 + i * 40));
    texture.needsUpdate = true;
    this.dirty = true;
  }

  // Camera yaw about the base's +z, for camera-relative mouse motion.
  cameraYaw() {
    return this.orbit.yaw + Math.PI;
  }

  _attachOrbit() {
    let drag = null;
    this.canvas.addEventListener('pointerdown', (e) => {
      if (e.shiftKey) return;   // shift+drag moves the robot (desktop_input.js)
      drag = { x: e.clientX, y: e.clientY };
    });
    window.addEventListener('pointerup', () => { drag = null; });
    window.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.orbit.yaw -= (e.clientX - drag.x) * 0.008;
      this.orbit.pitch = Math.min(1.5, Math.max(-0.2, this.orbit.pitch + (e.clientY - drag.y) * 0.008));
      drag = { x: e.clientX, y: e.clientY };
      this.dirty = true;
    });
    this.canvas.addEventListener('wheel', (e) => {
      e.preventDefault();
      this.dirty = true;
      this.orbit.distance = Math.min(5, Math.max(0.3, this.orbit.distance * Math.exp(e.deltaY * 0.001)));
    }, { passive: false });
  }

  _placeCamera() {
    const { yaw, pitch, distance, target } = this.orbit;
    // Orbit in base coordinates, then convert to three's y-up world (x, z, -y).
    const x = target[0] + distance * Math.cos(pitch) * Math.cos(yaw);
    const y = target[1] + distance * Math.cos(pitch) * Math.sin(yaw);
    const z = target[2] + distance * Math.sin(pitch);
    this.camera.position.set(x, z, -y);
    this.camera.lookAt(target[0], target[2], -target[1]);
  }

  resize() {
    const width = this.canvas.clientWidth || 640;
    const height = this.canvas.clientHeight || 480;
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  applyState(state) {
    this.dirty = true;
    if (this.robot) this.robot.setQpos(state.qpos);
    setPose(this.eeMarker, state.ee_pose);
    for (const [name, pose] of Object.entries(state.objects)) {
      if (!this.objects.has(name)) this._addObject(name);
      setPose(this.objects.get(name), pose);
    }
  }

  _addObject(name) {
    const holder = new THREE.Group();
    holder.name = `object:${name}`;
    const marker = new THREE.Mesh(new THREE.BoxGeometry(0.04, 0.04, 0.04),
                                  new THREE.MeshBasicMaterial({ color: 0x8899aa, wireframe: true }));
    holder.add(marker);
    this.objects.set(name, holder);
    this.base.add(holder);
    // Objects of the object set have meshes; task fixtures keep the wireframe marker.
    fetch(`/web/api/objects/${encodeURIComponent(name)}.json`).then(async (response) => {
      if (!response.ok) return;
      const info = await response.json();
      const geometry = await fetchMesh(info.mesh);
      const [r, g, b] = info.color;
      holder.remove(marker);
      holder.add(new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({
        color: new THREE.Color(r, g, b), roughness: 0.5 })));
      this.dirty = true;
    }).catch(() => {});
  }

  render() {
    this.dirty = false;
    this.renderCount = (this.renderCount || 0) + 1;
    this._placeCamera();
    this.renderer.render(this.scene, this.camera);
  }
}
