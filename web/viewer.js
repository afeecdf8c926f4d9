// A small WebGL view of a baked .glb: its triangles in world space with what an unlit glTF
// viewer shows at their vertices (base colour factor × texture × COLOR_0, linear, shown in
// sRGB), single-sided materials' back faces culled, orbiting
// around the point the preview camera looks at. No library: a baked file is positions,
// colours and indices, and the page must not fetch anything from another host.

const GLB_MAGIC = 0x46546c67;
const CHUNK_JSON = 0x4e4f534a;
const CHUNK_BIN = 0x004e4942;
const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4, MAT4: 16 };
// componentType → [typed array, bytes, divisor for a normalized value]
const TYPES = {
  5120: [Int8Array, 1, 127],
  5121: [Uint8Array, 1, 255],
  5122: [Int16Array, 2, 32767],
  5123: [Uint16Array, 2, 65535],
  5125: [Uint32Array, 4, 4294967295],
  5126: [Float32Array, 4, 1],
};

/** The JSON and binary chunks of a .glb. */
function chunks(buffer) {
  const view = new DataView(buffer);
  if (buffer.byteLength < 20 || view.getUint32(0, true) !== GLB_MAGIC) {
    throw new Error("the result is not a .glb file");
  }
  let json = null;
  let bin = null;
  for (let at = 12; at + 8 <= buffer.byteLength;) {
    const length = view.getUint32(at, true);
    const type = view.getUint32(at + 4, true);
    const body = new Uint8Array(buffer, at + 8, Math.min(length, buffer.byteLength - at - 8));
    if (type === CHUNK_JSON && !json) json = JSON.parse(new TextDecoder().decode(body));
    if (type === CHUNK_BIN && !bin) bin = body;
    at += 8 + length;
  }
  if (!json) throw new Error("the .glb has no JSON chunk");
  return { json, bin: bin || new Uint8Array(0) };
}

/** Accessor `index` as `{values, n}`: numbers (normalized integers scaled to [0, 1] or
 *  [−1, 1]; doubles, so that any 32-bit index is exact), `n` to a vertex. */
function readAccessor(doc, bin, index) {
  const a = doc.accessors[index];
  const n = COMPONENTS[a.type];
  const [Type, size, divisor] = TYPES[a.componentType];
  const out = new Float64Array(a.count * n);
  if (a.bufferView === undefined) return { values: out, n };
  const bv = doc.bufferViews[a.bufferView];
  const stride = bv.byteStride || size * n;
  const base = bin.byteOffset + (bv.byteOffset || 0) + (a.byteOffset || 0);
  const view = new DataView(bin.buffer);
  const get = {
    5120: (o) => view.getInt8(o),
    5121: (o) => view.getUint8(o),
    5122: (o) => view.getInt16(o, true),
    5123: (o) => view.getUint16(o, true),
    5125: (o) => view.getUint32(o, true),
    5126: (o) => view.getFloat32(o, true),
  }[a.componentType];
  const scale = a.normalized && Type !== Float32Array ? 1 / divisor : 1;
  for (let i = 0; i < a.count; i++) {
    for (let k = 0; k < n; k++) {
      out[i * n + k] = get(base + i * stride + k * size) * scale;
    }
  }
  return { values: out, n };
}

/** Column-major 4×4 matrices. */
function multiply(a, b) {
  const out = new Float64Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = s;
    }
  }
  return out;
}

function localMatrix(node) {
  if (node.matrix) return Float64Array.from(node.matrix);
  const [tx, ty, tz] = node.translation || [0, 0, 0];
  const [x, y, z, w] = node.rotation || [0, 0, 0, 1];
  const [sx, sy, sz] = node.scale || [1, 1, 1];
  return Float64Array.from([
    (1 - 2 * (y * y + z * z)) * sx, 2 * (x * y + z * w) * sx, 2 * (x * z - y * w) * sx, 0,
    2 * (x * y - z * w) * sy, (1 - 2 * (x * x + z * z)) * sy, 2 * (y * z + x * w) * sy, 0,
    2 * (x * z + y * w) * sz, 2 * (y * z - x * w) * sz, (1 - 2 * (x * x + y * y)) * sz, 0,
    tx, ty, tz, 1,
  ]);
}

function determinant3(m) {
  return m[0] * (m[5] * m[10] - m[9] * m[6])
    - m[4] * (m[1] * m[10] - m[9] * m[2])
    + m[8] * (m[1] * m[6] - m[5] * m[2]);
}

/** Vertex-index triples of a primitive in `mode` (4 triangles, 5 strip, 6 fan), as glTF
 * assembles them; `null` for points and lines. */
function assemble(mode, idx) {
  const out = [];
  if (mode === 4) {
    for (let t = 0; t + 2 < idx.length; t += 3) out.push([idx[t], idx[t + 1], idx[t + 2]]);
  } else if (mode === 5) {
    for (let t = 0; t + 2 < idx.length; t++) {
      out.push(t % 2 === 0 ? [idx[t], idx[t + 1], idx[t + 2]] : [idx[t], idx[t + 2], idx[t + 1]]);
    }
  } else if (mode === 6) {
    for (let t = 1; t + 1 < idx.length; t++) out.push([idx[t], idx[t + 1], idx[0]]);
  } else {
    return null;
  }
  return out;
}

const toLinear = (c) => (c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4));

/** The decoded pixels (RGBA bytes, width, height) of every image a material's base colour
 * texture uses, by image index; an image that does not decode is left out. */
async function baseColorImages(doc, bin) {
  const out = new Map();
  for (const m of doc.materials || []) {
    const info = (m.pbrMetallicRoughness || {}).baseColorTexture;
    const texture = info && (doc.textures || [])[info.index];
    const index = texture ? texture.source : undefined;
    const image = index !== undefined ? doc.images[index] : undefined;
    if (!image || image.bufferView === undefined || out.has(index)) continue;
    const bv = doc.bufferViews[image.bufferView];
    const bytes = new Uint8Array(bin.buffer, bin.byteOffset + (bv.byteOffset || 0), bv.byteLength);
    try {
      const bitmap = await createImageBitmap(new Blob([bytes], { type: image.mimeType }));
      const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
      const g = canvas.getContext("2d");
      g.drawImage(bitmap, 0, 0);
      out.set(index, { pixels: g.getImageData(0, 0, bitmap.width, bitmap.height).data, width: bitmap.width, height: bitmap.height });
    } catch (_) {
      // Not an image the browser decodes: the factor alone shows.
    }
  }
  return out;
}

/**
 * The triangles of a baked .glb in world space, de-indexed: `{single, double}`, each
 * `{positions, colors}` (Float32Array, 3 per vertex), split by whether the material is
 * double-sided; and the number of triangles. A vertex's colour is what an unlit glTF viewer
 * shows: base colour factor × base colour texture (read at the vertex) × COLOR_0.
 */
export async function parseGlb(buffer) {
  const { json: doc, bin } = chunks(buffer);
  const images = await baseColorImages(doc, bin);
  const batches = { single: { p: [], c: [] }, double: { p: [], c: [] } };
  let triangles = 0;
  const scene = (doc.scenes || [])[doc.scene || 0] || { nodes: [] };
  const stack = (scene.nodes || []).map((n) => [n, Float64Array.from([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])]);
  while (stack.length) {
    const [index, parent] = stack.pop();
    const node = doc.nodes[index];
    const world = multiply(parent, localMatrix(node));
    const flip = determinant3(world) < 0;
    const mesh = node.mesh !== undefined ? doc.meshes[node.mesh] : null;
    for (const prim of mesh ? mesh.primitives : []) {
      if (prim.attributes.POSITION === undefined) continue;
      const pos = readAccessor(doc, bin, prim.attributes.POSITION);
      const col = prim.attributes.COLOR_0 !== undefined
        ? readAccessor(doc, bin, prim.attributes.COLOR_0) : null;
      const count = pos.values.length / 3;
      const idx = prim.indices !== undefined
        ? readAccessor(doc, bin, prim.indices).values
        : Float64Array.from({ length: count }, (_, i) => i);
      const tris = assemble(prim.mode ?? 4, idx);
      if (!tris) continue;
      const material = prim.material !== undefined ? doc.materials[prim.material] : {};
      const pbr = material.pbrMetallicRoughness || {};
      const factor = pbr.baseColorFactor || [1, 1, 1, 1];
      const info = pbr.baseColorTexture;
      const texture = info && (doc.textures || [])[info.index];
      const image = texture ? images.get(texture.source) : undefined;
      const uvName = `TEXCOORD_${info ? info.texCoord || 0 : 0}`;
      const uv = image && prim.attributes[uvName] !== undefined
        ? readAccessor(doc, bin, prim.attributes[uvName]) : null;
      const shown = (v, k) => {
        let c = factor[k] * (col ? col.values[v * col.n + k] : 1);
        if (uv) {
          const wrap = (x, n) => ((Math.floor(x * n) % n) + n) % n;
          const x = wrap(uv.values[v * 2], image.width);
          const y = wrap(uv.values[v * 2 + 1], image.height);
          c *= toLinear(image.pixels[(y * image.width + x) * 4 + k] / 255);
        }
        return c;
      };
      const batch = material.doubleSided ? batches.double : batches.single;
      for (const t of tris) {
        const corners = flip ? [t[0], t[2], t[1]] : t;
        if (corners.some((v) => v >= count)) throw new Error("an index beyond its positions");
        for (const v of corners) {
          const x = pos.values[v * 3];
          const y = pos.values[v * 3 + 1];
          const z = pos.values[v * 3 + 2];
          batch.p.push(
            world[0] * x + world[4] * y + world[8] * z + world[12],
            world[1] * x + world[5] * y + world[9] * z + world[13],
            world[2] * x + world[6] * y + world[10] * z + world[14],
          );
          batch.c.push(shown(v, 0), shown(v, 1), shown(v, 2));
        }
        triangles++;
      }
    }
    for (const child of node.children || []) stack.push([child, world]);
  }
  const pack = (b) => ({ positions: new Float32Array(b.p), colors: new Float32Array(b.c) });
  return { single: pack(batches.single), double: pack(batches.double), triangles };
}

const VERTEX = `
attribute vec3 position;
attribute vec3 color;
uniform mat4 transform;
varying vec3 linear;
void main() {
  linear = color;
  gl_Position = transform * vec4(position, 1.0);
}`;

// COLOR_0 is linear light; the screen wants sRGB.
const FRAGMENT = `
precision mediump float;
varying vec3 linear;
void main() {
  vec3 c = clamp(linear, 0.0, 1.0);
  vec3 low = c * 12.92;
  vec3 high = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
  gl_FragColor = vec4(mix(low, high, step(vec3(0.0031308), c)), 1.0);
}`;

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const unit = (a) => scale(a, 1 / Math.hypot(a[0], a[1], a[2]));

/** `v` turned by `angle` about the unit axis `k` (Rodrigues). */
function rotate(v, k, angle) {
  const c = Math.cos(angle);
  const s = Math.sin(angle);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

export class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error("this browser has no WebGL");
    this.gl = gl;
    const program = gl.createProgram();
    for (const [type, source] of [[gl.VERTEX_SHADER, VERTEX], [gl.FRAGMENT_SHADER, FRAGMENT]]) {
      const shader = gl.createShader(type);
      gl.shaderSource(shader, source);
      gl.compileShader(shader);
      if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
        throw new Error(`shader: ${gl.getShaderInfoLog(shader)}`);
      }
      gl.attachShader(program, shader);
    }
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
      throw new Error(`shader program: ${gl.getProgramInfoLog(program)}`);
    }
    this.program = program;
    this.attributes = {
      position: gl.getAttribLocation(program, "position"),
      color: gl.getAttribLocation(program, "color"),
    };
    this.transform = gl.getUniformLocation(program, "transform");
    this.batches = [];
    this.pending = false;
    this.listen();
  }

  /** Shows a parsed .glb (see `parseGlb`) from `framing` (the service's /camera answer). */
  show(scene, framing) {
    const gl = this.gl;
    for (const b of this.batches) {
      gl.deleteBuffer(b.positions);
      gl.deleteBuffer(b.colors);
    }
    this.batches = [];
    for (const [batch, cull] of [[scene.single, true], [scene.double, false]]) {
      if (!batch.positions.length) continue;
      const positions = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, positions);
      gl.bufferData(gl.ARRAY_BUFFER, batch.positions, gl.STATIC_DRAW);
      const colors = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, colors);
      gl.bufferData(gl.ARRAY_BUFFER, batch.colors, gl.STATIC_DRAW);
      this.batches.push({ positions, colors, count: batch.positions.length / 3, cull });
    }
    this.framing = framing;
    this.reset();
  }

  /** Back to the preview's camera, orbiting about the point on its axis nearest the scene's centre. */
  reset() {
    const f = this.framing;
    if (!f) return;
    const forward = unit(f.camera.forward);
    const along = dot(sub(f.centre, f.camera.eye), forward);
    const distance = along > 0 ? along : f.radius;
    this.target = add(f.camera.eye, scale(forward, distance));
    this.offset = sub(f.camera.eye, this.target);
    this.up = unit(f.camera.up);
    this.yfov = f.camera.yfov;
    this.radius = f.radius;
    this.draw();
  }

  /** Turns the view `yaw` about its up and `pitch` about its right (radians). */
  orbit(yaw, pitch) {
    this.offset = rotate(this.offset, this.up, -yaw);
    const right = unit(cross(this.up, this.offset));
    this.offset = rotate(this.offset, right, pitch);
    this.up = unit(rotate(this.up, right, pitch));
    this.draw();
  }

  zoom(factor) {
    const length = Math.hypot(...this.offset);
    const next = Math.min(Math.max(length * factor, this.radius * 1e-3), this.radius * 100);
    this.offset = scale(this.offset, next / length);
    this.draw();
  }

  draw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.render();
    });
  }

  render() {
    const gl = this.gl;
    const canvas = this.canvas;
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    const height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    gl.viewport(0, 0, width, height);
    gl.clearColor(0.07, 0.07, 0.08, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!this.target) return;
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(this.program);
    gl.uniformMatrix4fv(this.transform, false, this.matrix(width / height));
    for (const b of this.batches) {
      if (b.cull) gl.enable(gl.CULL_FACE);
      else gl.disable(gl.CULL_FACE);
      gl.bindBuffer(gl.ARRAY_BUFFER, b.positions);
      gl.enableVertexAttribArray(this.attributes.position);
      gl.vertexAttribPointer(this.attributes.position, 3, gl.FLOAT, false, 0, 0);
      gl.bindBuffer(gl.ARRAY_BUFFER, b.colors);
      gl.enableVertexAttribArray(this.attributes.color);
      gl.vertexAttribPointer(this.attributes.color, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.TRIANGLES, 0, b.count);
    }
  }

  /** Projection × view, column-major, for WebGL. Near and far planes are set by the
   *  scene's radius (relative, so the unit does not matter). */
  matrix(aspect) {
    const eye = add(this.target, this.offset);
    const back = unit(this.offset);
    const right = unit(cross(this.up, back));
    const up = cross(back, right);
    const distance = Math.hypot(...this.offset);
    const far = distance + 2 * this.radius;
    const near = Math.max(distance - 2 * this.radius, far * 1e-4);
    const f = 1 / Math.tan(this.yfov / 2);
    const view = [
      right[0], up[0], back[0], 0,
      right[1], up[1], back[1], 0,
      right[2], up[2], back[2], 0,
      -dot(right, eye), -dot(up, eye), -dot(back, eye), 1,
    ];
    const projection = [
      f / aspect, 0, 0, 0,
      0, f, 0, 0,
      0, 0, (far + near) / (near - far), -1,
      0, 0, (2 * far * near) / (near - far), 0,
    ];
    return new Float32Array(multiply(projection, view));
  }

  listen() {
    const canvas = this.canvas;
    let last = null;
    canvas.addEventListener("pointerdown", (e) => {
      last = [e.clientX, e.clientY];
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!last || !this.target) return;
      const turn = Math.PI / Math.max(canvas.clientHeight, 1);
      this.orbit((e.clientX - last[0]) * turn, (e.clientY - last[1]) * turn);
      last = [e.clientX, e.clientY];
    });
    const end = () => { last = null; };
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
    canvas.addEventListener("wheel", (e) => {
      if (!this.target) return;
      e.preventDefault();
      this.zoom(Math.exp(e.deltaY * 0.001));
    }, { passive: false });
    canvas.addEventListener("keydown", (e) => {
      if (!this.target) return;
      const step = Math.PI / 36;
      const keys = {
        ArrowLeft: () => this.orbit(-step, 0),
        ArrowRight: () => this.orbit(step, 0),
        ArrowUp: () => this.orbit(0, -step),
        ArrowDown: () => this.orbit(0, step),
        "+": () => this.zoom(1 / 1.15),
        "=": () => this.zoom(1 / 1.15),
        "-": () => this.zoom(1.15),
        Home: () => this.reset(),
      };
      if (keys[e.key]) {
        e.preventDefault();
        keys[e.key]();
      }
    });
    new ResizeObserver(() => this.draw()).observe(canvas);
  }
}
