// The SSDF wire protocol in the browser (docs/architecture.md §7, §11): the
// same frames as over TCP, one frame per binary WebSocket message. Header
// layout: protocol/include/protocol/frame.hpp; payloads: the FlatBuffers
// tables of protocol/schema/ssdf.fbs through the code flatc --ts generates at
// build time ("ssdf/wire/..." resolves into that generated folder).
import * as flatbuffers from 'flatbuffers';
import { Hello } from 'ssdf/wire/hello';
import { Welcome } from 'ssdf/wire/welcome';
import { Error as WireError } from 'ssdf/wire/error';
import { SceneInfoRequest } from 'ssdf/wire/scene-info-request';
import { SceneInfo } from 'ssdf/wire/scene-info';
import { Camera } from 'ssdf/wire/camera';
import { Vec3 } from 'ssdf/wire/vec3';
import { RenderRequest } from 'ssdf/wire/render-request';
import { RenderResult } from 'ssdf/wire/render-result';
import { ClearanceRequest } from 'ssdf/wire/clearance-request';
import { ClearanceProgress } from 'ssdf/wire/clearance-progress';
import { ClearanceResult } from 'ssdf/wire/clearance-result';
import { Cancel } from 'ssdf/wire/cancel';

export const MAGIC = 0x46445353;
export const HEADER_SIZE = 40;
export const VERSION = 2;
export const MSG = {
  Hello: 1, Welcome: 2, Error: 3, SceneInfoRequest: 10, SceneInfo: 11, RenderRequest: 12, RenderResult: 13,
  PointQuery: 17, PointQueryResult: 18, Cancel: 19, CancelResult: 20, ClearanceRequest: 23,
  ClearanceProgress: 24, ClearanceResult: 25,
};
// protocol::Output bits.
export const OUT = { distance: 1, nearest: 2, color: 4, visible: 8, depth: 16, witness: 32, errorBound: 64 };
export const BLOB_KIND = { visible: 1, depth: 2, witness: 3, errorBound: 4 };
export const ERROR_NAMES = [
  'None', 'BadMagic', 'VersionMismatch', 'FrameTooLarge', 'Truncated', 'VerifierFailed', 'InvalidValue',
  'UnknownMessage', 'UnknownObject', 'Unauthenticated', 'BadToken', 'Unsupported', 'Superseded', 'Cancelled',
  'DeadlineExceeded', 'QueueFull', 'TooManySessions', 'ShuttingDown', 'Internal', 'BadFlags',
  'DuplicateRequestId', 'NotFound', 'DataError',
];

function frame(type, requestId, payload) {
  const out = new Uint8Array(HEADER_SIZE + payload.length);
  const v = new DataView(out.buffer);
  v.setUint32(0, MAGIC, true);
  v.setUint16(4, VERSION, true);
  v.setUint16(6, type, true);
  v.setUint32(8, 0, true);
  v.setUint32(12, payload.length, true);
  v.setBigUint64(16, BigInt(requestId), true);
  out.set(payload, HEADER_SIZE);  // blob lengths and table length stay 0: requests carry none
  return out;
}

function finish(b, root) {
  b.finish(root);
  return b.asUint8Array();
}

export function encodeHello(id, token, clientName) {
  const b = new flatbuffers.Builder(256);
  const t = b.createString(token || '');
  const n = b.createString(clientName);
  return frame(MSG.Hello, id, finish(b, Hello.createHello(b, 1, VERSION, t, n)));
}

export function encodeSceneInfoRequest(id) {
  const b = new flatbuffers.Builder(16);
  SceneInfoRequest.startSceneInfoRequest(b);
  return frame(MSG.SceneInfoRequest, id, finish(b, SceneInfoRequest.endSceneInfoRequest(b)));
}

function addCamera(b, c) {
  Camera.startCamera(b);
  Camera.addPosition(b, Vec3.createVec3(b, ...c.position));
  Camera.addTarget(b, Vec3.createVec3(b, ...c.target));
  Camera.addUp(b, Vec3.createVec3(b, ...c.up));
  Camera.addFovYDeg(b, c.fov_y_deg);
  Camera.addNear(b, c.near);
  Camera.addFar(b, c.far);
  Camera.addWidth(b, c.width);
  Camera.addHeight(b, c.height);
  return Camera.endCamera(b);
}

// r: {camera, kernel, samples, radius_m, query_set, environment_set, outputs,
//     refine, progressive, guard_px, threshold_m, directed_cone}
export function encodeRender(id, r) {
  const b = new flatbuffers.Builder(512);
  const cam = addCamera(b, r.camera);
  const kernel = b.createString(r.kernel);
  const q = RenderRequest.createQuerySetVector(b, r.query_set || []);
  const e = RenderRequest.createEnvironmentSetVector(b, r.environment_set || []);
  RenderRequest.startRenderRequest(b);
  RenderRequest.addCamera(b, cam);
  RenderRequest.addKernel(b, kernel);
  RenderRequest.addSamples(b, r.samples);
  RenderRequest.addRadiusM(b, r.radius_m);
  RenderRequest.addQuerySet(b, q);
  RenderRequest.addEnvironmentSet(b, e);
  RenderRequest.addOutputs(b, r.outputs);
  RenderRequest.addRefine(b, !!r.refine);
  RenderRequest.addProgressive(b, !!r.progressive);
  RenderRequest.addGuardPx(b, r.guard_px || 0);
  RenderRequest.addThresholdM(b, r.threshold_m || 0);
  RenderRequest.addDirectedCone(b, !!r.directed_cone);
  return frame(MSG.RenderRequest, id, finish(b, RenderRequest.endRenderRequest(b)));
}

export function encodeClearance(id, c) {
  const b = new flatbuffers.Builder(128);
  const a = ClearanceRequest.createSetAVector(b, c.set_a || []);
  const s = ClearanceRequest.createSetBVector(b, c.set_b || []);
  ClearanceRequest.startClearanceRequest(b);
  ClearanceRequest.addThresholdM(b, c.threshold_m);
  ClearanceRequest.addTouchingM(b, c.touching_m || 0);
  ClearanceRequest.addSetA(b, a);
  ClearanceRequest.addSetB(b, s);
  ClearanceRequest.addIncludeTouching(b, true);
  return frame(MSG.ClearanceRequest, id, finish(b, ClearanceRequest.endClearanceRequest(b)));
}

export function encodeCancel(id, target) {
  const b = new flatbuffers.Builder(32);
  return frame(MSG.Cancel, id, finish(b, Cancel.createCancel(b, BigInt(target))));
}

const v3 = (v) => (v ? [v.x(), v.y(), v.z()] : [0, 0, 0]);

function cameraOf(c) {
  return {
    position: v3(c.position()), target: v3(c.target()), up: c.up() ? v3(c.up()) : [0, 1, 0],
    fov_y_deg: c.fovYDeg(), near: c.near(), far: c.far(), width: c.width(), height: c.height(),
  };
}

// One received frame -> {type, id, ...decoded fields}. Throws on a frame that
// does not parse (the caller drops the connection).
export function decodeFrame(buf) {
  const bytes = new Uint8Array(buf);
  if (bytes.length < HEADER_SIZE) throw new Error(`frame of ${bytes.length} bytes has no header`);
  const v = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (v.getUint32(0, true) !== MAGIC) throw new Error('bad magic');
  const type = v.getUint16(6, true);
  const flags = v.getUint32(8, true);
  const payloadLength = v.getUint32(12, true);
  const id = Number(v.getBigUint64(16, true));
  const blobLen = [v.getUint32(24, true), v.getUint32(28, true), v.getUint32(32, true)];
  const tableLength = v.getUint32(36, true);
  if (HEADER_SIZE + payloadLength + blobLen[0] + blobLen[1] + blobLen[2] + tableLength !== bytes.length)
    throw new Error('frame lengths do not add up');
  const bb = new flatbuffers.ByteBuffer(bytes.subarray(HEADER_SIZE, HEADER_SIZE + payloadLength));
  let at = HEADER_SIZE + payloadLength;
  // Views into the message where they are 4-byte aligned (Float32Array and
  // Uint32Array need it), copies where not: a 400x400 answer with the
  // per-pixel truth is about 4.6 MB, and copying it sits on the page's latency.
  const part = (from, n) => (((bytes.byteOffset + from) & 3) === 0 ? bytes.subarray(from, from + n) : bytes.slice(from, from + n));
  const blobs = blobLen.map((n) => {
    const s = part(at, n);
    at += n;
    return s;
  });
  const table = {};
  if (flags & 1) {
    const count = v.getUint32(at, true);
    let data = at + 4 + 8 * count;
    for (let i = 0; i < count; ++i) {
      const kind = v.getUint16(at + 4 + 8 * i, true);
      const n = v.getUint32(at + 8 + 8 * i, true);
      table[kind] = part(data, n);
      data += n;
    }
  }
  const out = { type, id };
  switch (type) {
    case MSG.Welcome: {
      const w = Welcome.getRootAsWelcome(bb);
      Object.assign(out, { version: w.version(), server: w.serverName(), maxWidth: w.maxWidth(), maxHeight: w.maxHeight() });
      break;
    }
    case MSG.Error: {
      const e = WireError.getRootAsError(bb);
      Object.assign(out, { code: e.code(), codeName: ERROR_NAMES[e.code()] || String(e.code()), message: e.message() });
      break;
    }
    case MSG.SceneInfo: {
      const s = SceneInfo.getRootAsSceneInfo(bb);
      const objects = [];
      for (let i = 0; i < s.objectsLength(); ++i) {
        const o = s.objects(i);
        objects.push({ id: o.id(), name: o.name() || '', kind: o.kind() || '', triangles: Number(o.triangles()),
          bounds_min: v3(o.boundsMin()), bounds_max: v3(o.boundsMax()), source_id: o.sourceId() || '' });
      }
      Object.assign(out, {
        objects, bounds_min: v3(s.boundsMin()), bounds_max: v3(s.boundsMax()), triangles: Number(s.triangles()),
        default_camera: s.defaultCamera() ? cameraOf(s.defaultCamera()) : null,
        default_camera_source: s.defaultCameraSource() || '', source_format: s.sourceFormat() || '',
      });
      break;
    }
    case MSG.RenderResult: {
      const r = RenderResult.getRootAsRenderResult(bb);
      const f32 = (u8) => (u8 && u8.length ? new Float32Array(u8.buffer, u8.byteOffset, u8.length / 4) : null);
      const u32 = (u8) => (u8 && u8.length ? new Uint32Array(u8.buffer, u8.byteOffset, u8.length / 4) : null);
      Object.assign(out, {
        width: r.width(), height: r.height(), colorHeight: r.colorHeight(), complete: r.complete(),
        refined: r.refined(), frames: r.framesAccumulated(), queueMs: r.queueMs(), renderMs: r.renderMs(),
        stats: r.statsJson() || '', errorBound: r.errorBoundM(),
        distance: f32(blobs[0]), nearest: u32(blobs[1]), png: blobs[2],
        visible: u32(table[BLOB_KIND.visible]), depth: f32(table[BLOB_KIND.depth]),
        witness: f32(table[BLOB_KIND.witness]),
      });
      break;
    }
    case MSG.ClearanceProgress: {
      const p = ClearanceProgress.getRootAsClearanceProgress(bb);
      Object.assign(out, { done: Number(p.chunkPairsDone()), total: Number(p.chunkPairsTotal()), found: Number(p.pairsFound()) });
      break;
    }
    case MSG.ClearanceResult: {
      const c = ClearanceResult.getRootAsClearanceResult(bb);
      const pairs = [];
      for (let i = 0; i < c.pairsLength(); ++i) {
        const p = c.pairs(i);
        pairs.push({ a: p.a(), b: p.b(), distance_m: p.distanceM(), witness_a: v3(p.witnessA()),
          witness_b: v3(p.witnessB()), kind: ['clearance', 'touching', 'hard'][p.kind()] || 'clearance' });
      }
      Object.assign(out, { pairs, complete: c.complete(), cancelled: c.cancelled(), thresholdM: c.thresholdM() });
      break;
    }
    default:
      break;
  }
  return out;
}

// A request/answer connection over one WebSocket.
export class Connection {
  constructor(url) {
    this.url = url;
    this.nextId = 1;
    this.pending = new Map();  // id -> {resolve, reject, onProgress}
    this.onclose = null;
  }

  open(token, clientName = 'ssdf-web') {
    return new Promise((resolve, reject) => {
      const ws = new WebSocket(this.url);
      ws.binaryType = 'arraybuffer';
      this.ws = ws;
      ws.onopen = () => {
        this.request((id) => encodeHello(id, token, clientName)).then(resolve, reject);
      };
      ws.onerror = () => reject(new Error(`cannot connect to ${this.url}`));
      ws.onclose = (ev) => {
        const why = new Error(`connection closed${ev.reason ? ': ' + ev.reason : ''}`);
        for (const p of this.pending.values()) p.reject(why);
        this.pending.clear();
        if (this.onclose) this.onclose(why);
      };
      ws.onmessage = (ev) => this.receive(ev.data);
    });
  }

  receive(data) {
    const receivedAt = performance.now();
    let m;
    try {
      m = decodeFrame(data);
      m.receivedAt = receivedAt;
      m.decodedAt = performance.now();
    } catch (e) {
      this.ws.close(1002, 'bad frame');
      return;
    }
    if (m.type === MSG.Error && m.id === 0) {  // a connection-level refusal
      for (const p of this.pending.values()) p.reject(Object.assign(new Error(m.message), m));
      this.pending.clear();
      return;
    }
    const p = this.pending.get(m.id);
    if (!p) return;
    if (m.type === MSG.ClearanceProgress) {
      if (p.onProgress) p.onProgress(m);
      return;
    }
    this.pending.delete(m.id);
    if (m.type === MSG.Error) p.reject(Object.assign(new Error(`${m.codeName}: ${m.message}`), m));
    else p.resolve(m);
  }

  // encode(id) -> frame bytes; resolves with the decoded answer.
  request(encode, onProgress) {
    const id = this.nextId++;
    const promise = new Promise((resolve, reject) => this.pending.set(id, { resolve, reject, onProgress }));
    promise.id = id;
    this.ws.send(encode(id));
    return promise;
  }

  send(bytes) {
    this.ws.send(bytes);
  }
}
