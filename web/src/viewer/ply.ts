// PLY reader for the native model's mesh.ply (common/mesh/ply.h writes binary little-endian;
// ascii and big-endian are read too, as the C++ reader does). Per vertex x y z, optional
// nx ny nz (area-weighted face normals when absent) and w0..w{B-1}; faces are vertex_indices
// lists, fan-triangulated.

export interface MeshData {
  numVertices: number;
  numTriangles: number;
  positions: Float32Array; // 3 per vertex, model units
  normals: Float32Array; // 3 per vertex, unit shading normals
  // Weight properties found (w0..w{B-1}); 0 means none, read as B = 1 with weight 1.
  numWeights: number;
  weights: Float32Array; // max(numWeights, 1) per vertex, vertex-major
  indices: Uint32Array; // 3 per triangle
}

type ScalarType = 'int8' | 'uint8' | 'int16' | 'uint16' | 'int32' | 'uint32' | 'float32' | 'float64';

const kTypeNames: Record<string, ScalarType> = {
  char: 'int8', int8: 'int8', uchar: 'uint8', uint8: 'uint8',
  short: 'int16', int16: 'int16', ushort: 'uint16', uint16: 'uint16',
  int: 'int32', int32: 'int32', uint: 'uint32', uint32: 'uint32',
  float: 'float32', float32: 'float32', double: 'float64', float64: 'float64',
};
const kTypeSize: Record<ScalarType, number> = {
  int8: 1, uint8: 1, int16: 2, uint16: 2, int32: 4, uint32: 4, float32: 4, float64: 8,
};

interface Property {
  name: string;
  type: ScalarType; // of the value, or of the entries for a list
  countType: ScalarType | null; // lists only
}

interface Element {
  name: string;
  count: number;
  properties: Property[];
}

interface Header {
  encoding: 'ascii' | 'binary_little_endian' | 'binary_big_endian';
  elements: Element[];
  bodyOffset: number; // first byte after "end_header\n"
}

// Reads one scalar at a time from the body, whatever the encoding.
interface ScalarReader {
  read(type: ScalarType): number;
}

class BinaryReader implements ScalarReader {
  private offset: number;
  constructor(
    private readonly view: DataView,
    start: number,
    private readonly little: boolean,
  ) {
    this.offset = start;
  }
  read(type: ScalarType): number {
    const o = this.offset;
    if (o + kTypeSize[type] > this.view.byteLength) throw new RangeError('end of file');
    this.offset += kTypeSize[type];
    const v = this.view;
    switch (type) {
      case 'int8': return v.getInt8(o);
      case 'uint8': return v.getUint8(o);
      case 'int16': return v.getInt16(o, this.little);
      case 'uint16': return v.getUint16(o, this.little);
      case 'int32': return v.getInt32(o, this.little);
      case 'uint32': return v.getUint32(o, this.little);
      case 'float32': return v.getFloat32(o, this.little);
      case 'float64': return v.getFloat64(o, this.little);
    }
  }
}

class AsciiReader implements ScalarReader {
  private readonly tokens: string[];
  private next = 0;
  constructor(text: string) {
    this.tokens = text.split(/\s+/).filter((t) => t.length > 0);
  }
  read(): number {
    if (this.next >= this.tokens.length) throw new RangeError('end of file');
    const v = Number(this.tokens[this.next++]);
    if (!Number.isFinite(v)) throw new RangeError(`"${this.tokens[this.next - 1]}" is not a number`);
    return v;
  }
}

function headerEnd(bytes: Uint8Array): number {
  const marker = 'end_header';
  const limit = Math.min(bytes.length, 1 << 16);
  for (let i = 0; i + marker.length < limit; ++i) {
    let match = true;
    for (let k = 0; k < marker.length && match; ++k) match = bytes[i + k] === marker.charCodeAt(k);
    if (!match) continue;
    let end = i + marker.length;
    if (bytes[end] === 13) ++end; // \r\n
    if (bytes[end] === 10) return end + 1;
  }
  return -1;
}

function parseHeader(buffer: ArrayBuffer, file: string): Header {
  const bytes = new Uint8Array(buffer);
  const fail = (line: number, msg: string): never => {
    throw new Error(`${file}: PLY header line ${line}: ${msg}`);
  };
  if (bytes.length < 4 || String.fromCharCode(...bytes.subarray(0, 3)) !== 'ply') {
    throw new Error(`${file}: not a PLY file (it must start with "ply"); pass the result's mesh.ply`);
  }
  const bodyOffset = headerEnd(bytes);
  if (bodyOffset < 0) throw new Error(`${file}: PLY header has no "end_header" line`);
  const lines = new TextDecoder('latin1').decode(bytes.subarray(0, bodyOffset)).split(/\r?\n/);
  let encoding: Header['encoding'] | null = null;
  const elements: Element[] = [];
  lines.forEach((raw, i) => {
    const words = raw.trim().split(/\s+/);
    const n = i + 1;
    switch (words[0]) {
      case 'ply': case 'comment': case 'obj_info': case 'end_header': case '':
        return;
      case 'format':
        if (words[1] !== 'ascii' && words[1] !== 'binary_little_endian' && words[1] !== 'binary_big_endian') {
          fail(n, `unknown format '${words[1]}'; expected ascii, binary_little_endian or binary_big_endian`);
        }
        encoding = words[1] as Header['encoding'];
        return;
      case 'element': {
        const count = Number(words[2]);
        if (words.length !== 3 || !Number.isInteger(count) || count < 0) {
          fail(n, "expected 'element <name> <count>'");
        }
        elements.push({ name: words[1], count, properties: [] });
        return;
      }
      case 'property': {
        if (elements.length === 0) fail(n, 'property before any element');
        const el = elements[elements.length - 1];
        if (words.length === 5 && words[1] === 'list') {
          const countType = kTypeNames[words[2]];
          const type = kTypeNames[words[3]];
          if (!countType || countType.startsWith('float')) {
            fail(n, `list count type '${words[2]}' is not an integer PLY type (e.g. uchar)`);
          }
          if (!type) fail(n, `unknown type '${words[3]}'`);
          el.properties.push({ name: words[4], type, countType });
        } else if (words.length === 3) {
          const type = kTypeNames[words[1]];
          if (!type) {
            fail(n, `unknown type '${words[1]}'; expected char, uchar, short, ushort, int, uint, float ` +
              'or double');
          }
          el.properties.push({ name: words[2], type, countType: null });
        } else {
          fail(n, "expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
        }
        return;
      }
      default:
        fail(n, `unknown keyword '${words[0]}'`);
    }
  });
  if (!encoding) throw new Error(`${file}: PLY header has no 'format' line`);
  return { encoding, elements, bodyOffset };
}

function makeReader(buffer: ArrayBuffer, header: Header): ScalarReader {
  if (header.encoding === 'ascii') {
    return new AsciiReader(new TextDecoder('latin1').decode(new Uint8Array(buffer, header.bodyOffset)));
  }
  return new BinaryReader(new DataView(buffer), header.bodyOffset, header.encoding === 'binary_little_endian');
}

// Where each vertex attribute sits among the vertex element's properties (-1 when absent).
interface VertexLayout {
  position: number[];
  normal: number[] | null;
  weights: number[];
}

function vertexLayout(el: Element, file: string): VertexLayout {
  const index = (name: string) => el.properties.findIndex((p) => p.name === name);
  if (el.properties.some((p) => p.countType !== null)) {
    throw new Error(`${file}: vertex element has a list property; expected scalars only`);
  }
  const position = ['x', 'y', 'z'].map(index);
  if (position.includes(-1)) throw new Error(`${file}: vertex element lacks x, y or z`);
  const nrm = ['nx', 'ny', 'nz'].map(index);
  const weights: number[] = [];
  while (index(`w${weights.length}`) >= 0) weights.push(index(`w${weights.length}`));
  const extra = el.properties.filter((p) => /^w\d+$/.test(p.name)).length;
  if (extra !== weights.length) {
    throw new Error(`${file}: weight properties must be w0..w{B-1} without gaps`);
  }
  if (weights.length > 8) throw new Error(`${file}: ${weights.length} weights; the viewer shows at most 8 bases`);
  return { position, normal: nrm.includes(-1) ? null : nrm, weights };
}

function readVertices(el: Element, layout: VertexLayout, reader: ScalarReader, mesh: MeshData) {
  const row = new Float64Array(el.properties.length);
  const nw = Math.max(layout.weights.length, 1);
  for (let v = 0; v < el.count; ++v) {
    for (let p = 0; p < row.length; ++p) row[p] = reader.read(el.properties[p].type);
    for (let c = 0; c < 3; ++c) {
      mesh.positions[3 * v + c] = row[layout.position[c]];
      if (layout.normal) mesh.normals[3 * v + c] = row[layout.normal[c]];
    }
    for (let b = 0; b < layout.weights.length; ++b) mesh.weights[nw * v + b] = row[layout.weights[b]];
    if (layout.weights.length === 0) mesh.weights[v] = 1;
  }
}

function readFaces(el: Element, reader: ScalarReader, numVertices: number, file: string): Uint32Array {
  const listIndex = el.properties.findIndex(
    (p) => (p.name === 'vertex_indices' || p.name === 'vertex_index') && p.countType !== null,
  );
  if (listIndex < 0) throw new Error(`${file}: face element has no 'vertex_indices' list`);
  const out: number[] = [];
  const poly: number[] = [];
  for (let f = 0; f < el.count; ++f) {
    for (let p = 0; p < el.properties.length; ++p) {
      const prop = el.properties[p];
      if (prop.countType === null) {
        reader.read(prop.type);
        continue;
      }
      const n = reader.read(prop.countType);
      poly.length = 0;
      for (let k = 0; k < n; ++k) poly.push(reader.read(prop.type));
      if (p !== listIndex) continue;
      if (n < 3) throw new Error(`${file}: face ${f} has ${n} vertices; faces need >= 3`);
      for (const i of poly) {
        if (!(i >= 0 && i < numVertices)) {
          throw new Error(`${file}: face ${f} refers to vertex ${i}; there are ${numVertices}`);
        }
      }
      for (let k = 1; k + 1 < n; ++k) out.push(poly[0], poly[k], poly[k + 1]);
    }
  }
  return Uint32Array.from(out);
}

function skipElement(el: Element, reader: ScalarReader) {
  for (let r = 0; r < el.count; ++r) {
    for (const p of el.properties) {
      const n = p.countType === null ? 1 : reader.read(p.countType);
      for (let k = 0; k < n; ++k) reader.read(p.type);
    }
  }
}

export function parsePly(buffer: ArrayBuffer, file = 'mesh.ply'): MeshData {
  const header = parseHeader(buffer, file);
  const vertexEl = header.elements.find((e) => e.name === 'vertex');
  const faceEl = header.elements.find((e) => e.name === 'face');
  if (!vertexEl || vertexEl.count === 0) throw new Error(`${file}: no vertices (element vertex)`);
  if (!faceEl || faceEl.count === 0) throw new Error(`${file}: no faces (element face); the viewer needs a triangle mesh`);
  const layout = vertexLayout(vertexEl, file);
  const nv = vertexEl.count;
  const mesh: MeshData = {
    numVertices: nv,
    numTriangles: 0,
    positions: new Float32Array(3 * nv),
    normals: new Float32Array(3 * nv),
    numWeights: layout.weights.length,
    weights: new Float32Array(Math.max(layout.weights.length, 1) * nv),
    indices: new Uint32Array(0),
  };
  const reader = makeReader(buffer, header);
  let current = '';
  try {
    for (const el of header.elements) {
      current = el.name;
      if (el === vertexEl) readVertices(el, layout, reader, mesh);
      else if (el === faceEl) mesh.indices = readFaces(el, reader, nv, file);
      else skipElement(el, reader);
    }
  } catch (e) {
    if (!(e instanceof RangeError)) throw e;
    throw new Error(
      `${file}: the body ends inside element '${current}' (${e.message}): the header declares ` +
        `${nv} vertices and ${faceEl.count} faces; the file is truncated or not ${header.encoding}`,
    );
  }
  mesh.numTriangles = mesh.indices.length / 3;
  checkFinite(mesh, file);
  if (layout.normal) normaliseNormals(mesh, file);
  else computeNormals(mesh);
  return mesh;
}

function checkFinite(mesh: MeshData, file: string) {
  for (let i = 0; i < mesh.positions.length; ++i) {
    if (!Number.isFinite(mesh.positions[i]) || !Number.isFinite(mesh.normals[i])) {
      throw new Error(`${file}: vertex ${Math.floor(i / 3)} has a non-finite position or normal`);
    }
  }
  const nw = mesh.weights.length / mesh.numVertices;
  for (let i = 0; i < mesh.weights.length; ++i) {
    if (!(mesh.weights[i] >= 0) || !Number.isFinite(mesh.weights[i])) {
      const v = Math.floor(i / nw);
      throw new Error(`${file}: vertex ${v} has weight w${i % nw} = ${mesh.weights[i]}; weights must be >= 0`);
    }
  }
}

function normaliseNormals(mesh: MeshData, file: string) {
  const n = mesh.normals;
  for (let i = 0; i < n.length; i += 3) {
    const len = Math.hypot(n[i], n[i + 1], n[i + 2]);
    if (!(len > 1e-12)) throw new Error(`${file}: vertex ${i / 3} has a zero normal`);
    n[i] /= len;
    n[i + 1] /= len;
    n[i + 2] /= len;
  }
}

// Area-weighted vertex normals from the faces' winding (counter-clockwise = outside).
function computeNormals(mesh: MeshData) {
  const p = mesh.positions;
  const n = mesh.normals;
  const idx = mesh.indices;
  for (let t = 0; t < idx.length; t += 3) {
    const [a, b, c] = [3 * idx[t], 3 * idx[t + 1], 3 * idx[t + 2]];
    const e1 = [p[b] - p[a], p[b + 1] - p[a + 1], p[b + 2] - p[a + 2]];
    const e2 = [p[c] - p[a], p[c + 1] - p[a + 1], p[c + 2] - p[a + 2]];
    const cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    for (const v of [a, b, c]) for (let k = 0; k < 3; ++k) n[v + k] += cr[k];
  }
  for (let i = 0; i < n.length; i += 3) {
    const len = Math.hypot(n[i], n[i + 1], n[i + 2]);
    if (len > 0) for (let k = 0; k < 3; ++k) n[i + k] /= len;
    else n[i + 2] = 1; // a vertex of no face (or of degenerate ones only)
  }
}

// Fraction of triangles whose winding (counter-clockwise) agrees with their vertices' normals.
export function windingAgreement(mesh: MeshData): number {
  const p = mesh.positions;
  const n = mesh.normals;
  const idx = mesh.indices;
  let agree = 0;
  for (let t = 0; t < idx.length; t += 3) {
    const [a, b, c] = [3 * idx[t], 3 * idx[t + 1], 3 * idx[t + 2]];
    const e1 = [p[b] - p[a], p[b + 1] - p[a + 1], p[b + 2] - p[a + 2]];
    const e2 = [p[c] - p[a], p[c + 1] - p[a + 1], p[c + 2] - p[a + 2]];
    let dot = 0;
    for (let k = 0; k < 3; ++k) {
      const cr = e1[(k + 1) % 3] * e2[(k + 2) % 3] - e1[(k + 2) % 3] * e2[(k + 1) % 3];
      dot += cr * (n[a + k] + n[b + k] + n[c + k]);
    }
    if (dot > 0) ++agree;
  }
  return idx.length > 0 ? agree / (idx.length / 3) : 1;
}

// Reverses every triangle's winding so that front faces are the side the normals point to.
export function flipWinding(mesh: MeshData) {
  const idx = mesh.indices;
  for (let t = 0; t < idx.length; t += 3) [idx[t + 1], idx[t + 2]] = [idx[t + 2], idx[t + 1]];
}
