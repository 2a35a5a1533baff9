// BCF 2.1 (buildingSMART BIM Collaboration Format) of clearance rows, built
// in the page: a stored (uncompressed) zip with bcf.version and a topic per
// pair (markup.bcf, viewpoint.bcfv, snapshot.png). The layout follows the C++
// writer (client/src/bcf.cpp, docs/architecture.md §10): package (x, y, z) is
// BCF (x, -z, y), the objects are selected components with their source ids.

const CRC_TABLE = (() => {
  const t = new Uint32Array(256);
  for (let n = 0; n < 256; ++n) {
    let c = n;
    for (let k = 0; k < 8; ++k) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    t[n] = c >>> 0;
  }
  return t;
})();

export function crc32(bytes) {
  let c = 0xffffffff;
  for (let i = 0; i < bytes.length; ++i) c = CRC_TABLE[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

// files: [{name, data: Uint8Array}] -> zip bytes (method 0, no data descriptors).
export function zipStore(files) {
  const enc = new TextEncoder();
  const parts = [], central = [];
  let offset = 0;
  for (const f of files) {
    const name = enc.encode(f.name);
    const crc = crc32(f.data);
    const local = new DataView(new ArrayBuffer(30));
    local.setUint32(0, 0x04034b50, true);
    local.setUint16(4, 20, true);
    local.setUint16(8, 0, true);      // stored
    local.setUint32(14, crc, true);
    local.setUint32(18, f.data.length, true);
    local.setUint32(22, f.data.length, true);
    local.setUint16(26, name.length, true);
    parts.push(new Uint8Array(local.buffer), name, f.data);
    const c = new DataView(new ArrayBuffer(46));
    c.setUint32(0, 0x02014b50, true);
    c.setUint16(4, 20, true);
    c.setUint16(6, 20, true);
    c.setUint32(16, crc, true);
    c.setUint32(20, f.data.length, true);
    c.setUint32(24, f.data.length, true);
    c.setUint16(28, name.length, true);
    c.setUint32(42, offset, true);
    central.push(new Uint8Array(c.buffer), name);
    offset += 30 + name.length + f.data.length;
  }
  const centralSize = central.reduce((n, p) => n + p.length, 0);
  const end = new DataView(new ArrayBuffer(22));
  end.setUint32(0, 0x06054b50, true);
  end.setUint16(8, files.length, true);
  end.setUint16(10, files.length, true);
  end.setUint32(12, centralSize, true);
  end.setUint32(16, offset, true);
  const all = [...parts, ...central, new Uint8Array(end.buffer)];
  const out = new Uint8Array(all.reduce((n, p) => n + p.length, 0));
  let at = 0;
  for (const p of all) { out.set(p, at); at += p.length; }
  return out;
}

const esc = (s) => String(s).replace(/[<>&'"]/g, (c) => ({ '<': '&lt;', '>': '&gt;', '&': '&amp;', "'": '&apos;', '"': '&quot;' })[c]);
const bcfPoint = (p) => [p[0], -p[2], p[1]];
const xyz = (tag, p) => `<${tag}><X>${p[0]}</X><Y>${p[1]}</Y><Z>${p[2]}</Z></${tag}>`;

// A stable GUID from a string (FNV-1a over the names), RFC 4122 layout.
export function guidOf(text) {
  const hex = [];
  let h = 0x811c9dc5;
  for (let round = 0; round < 4; ++round) {
    for (let i = 0; i < text.length; ++i) h = Math.imul(h ^ text.charCodeAt(i), 0x01000193) >>> 0;
    h = Math.imul(h ^ round, 0x01000193) >>> 0;
    hex.push(h.toString(16).padStart(8, '0'));
  }
  const s = hex.join('');
  return `${s.slice(0, 8)}-${s.slice(8, 12)}-4${s.slice(13, 16)}-8${s.slice(17, 20)}-${s.slice(20, 32)}`;
}

// rows: [{a, b, distance_m, witness_a, witness_b, kind}], names: id -> {name, source_id}
// camera(row) -> {position, target, up, fov_y_deg}; snapshot: PNG bytes or null (used for every topic).
export function buildBcf(rows, names, camera, snapshot) {
  const enc = new TextEncoder();
  const files = [{ name: 'bcf.version', data: enc.encode(
    '<?xml version="1.0" encoding="UTF-8"?>\n<Version VersionId="2.1"><DetailedVersion>2.1</DetailedVersion></Version>\n') }];
  const date = new Date().toISOString().replace(/\.\d+Z$/, 'Z');
  for (const r of rows) {
    const na = names(r.a), nb = names(r.b);
    const guid = guidOf(`${na.name}\u0000${nb.name}`);
    const vp = guidOf(`${guid}/viewpoint`);
    const title = `${na.name} vs ${nb.name}: ${(r.distance_m * 1000).toFixed(1)} mm (${r.kind})`;
    files.push({ name: `${guid}/markup.bcf`, data: enc.encode(`<?xml version="1.0" encoding="UTF-8"?>
<Markup><Topic Guid="${guid}" TopicType="Clash" TopicStatus="Open"><Title>${esc(title)}</Title>
<Labels>${esc(r.kind)}</Labels><CreationDate>${date}</CreationDate><CreationAuthor>ssdf-web</CreationAuthor></Topic>
<Viewpoints Guid="${vp}"><Viewpoint>viewpoint.bcfv</Viewpoint>${snapshot ? '<Snapshot>snapshot.png</Snapshot>' : ''}</Viewpoints></Markup>
`) });
    const c = camera(r);
    const dir = [0, 1, 2].map((i) => c.target[i] - c.position[i]);
    // IfcGuid only where the source model gave one (IFC imports).
    const comp = (o, id) => `<Component${o.source_id ? ` IfcGuid="${esc(o.source_id)}"` : ''} AuthoringToolId="${id}"/>`;
    files.push({ name: `${guid}/viewpoint.bcfv`, data: enc.encode(`<?xml version="1.0" encoding="UTF-8"?>
<VisualizationInfo Guid="${vp}"><Components><Selection>${comp(na, r.a)}${comp(nb, r.b)}</Selection></Components>
<PerspectiveCamera>${xyz('CameraViewPoint', bcfPoint(c.position))}${xyz('CameraDirection', bcfPoint(dir))}${xyz('CameraUpVector', bcfPoint(c.up))}<FieldOfView>${c.fov_y_deg}</FieldOfView></PerspectiveCamera>
<Lines><Line>${xyz('StartPoint', bcfPoint(r.witness_a))}${xyz('EndPoint', bcfPoint(r.witness_b))}</Line></Lines></VisualizationInfo>
`) });
    if (snapshot) files.push({ name: `${guid}/snapshot.png`, data: snapshot });
  }
  return zipStore(files);
}
