// RST_STREAM with NO_ERROR in the middle of a place, at the HTTP/2 level,
// then a resume (issue 12: a cancel is not a half-close; RELIABILITY §13.6).
// Run by tests/scripting/http2_rst_test.cc against a real topos-server.
//
// Usage: node http2_rst_no_error.mjs HOST:PORT PROTO_DIR ROUNDS
// Two ways to end the stream, alternating by round:
//   raw   hand-written HTTP/2 frames on a TCP socket: the Navigate stream's
//         HEADERS and DATA, then RST_STREAM(NO_ERROR) and nothing else (no
//         END_STREAM): a reset alone;
//   node  Node's http2 client, stream.close(NGHTTP2_NO_ERROR), which ends
//         the stream (END_STREAM) and then sends RST_STREAM(NO_ERROR).
// Each round opens a session, sends place 0 (20 frames), 6 transition frames
// and 10 frames of place 1, waits for frame 36's result, ends the stream as
// above and keeps the connection open for 500 ms (past the server's 200 ms
// half-close grace), then resumes with the token over grpc-js, sends the
// rest and half-closes. Passing: the session resumed at frame 36, the first
// place closed after the resume starts at or before 36 (not cut), and at
// the end the map holds exactly the places whose PlaceLearned reached the
// robot. Prints one line per round and "cut N of ROUNDS"; exit 0 when
// nothing was cut or lost.
import net from 'node:net';
import http2 from 'node:http2';
import grpc from '@grpc/grpc-js';
import loader from '@grpc/proto-loader';
import { walk } from './synthetic_walk.mjs';

const [target, protoDir, roundsArg] = process.argv.slice(2);
const rounds = Number(roundsArg || 8);
const def = loader.loadSync('topos/v1/topos_service.proto', {
  includeDirs: [protoDir, '/usr/include'], keepCase: true, longs: String, defaults: true, oneofs: true,
});
const navigate = def['topos.v1.Topos'].Navigate;  // path, requestSerialize, responseDeserialize
const topos = grpc.loadPackageDefinition(def).topos.v1;
const client = new topos.Topos(target, grpc.credentials.createInsecure());
const MAP = 'maps/http2-rst';
const CUT = 36;
const fail = (why) => { console.log(`FAIL ${why}`); process.exit(1); };
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// gRPC's length-prefixed messages.
function grpcMessage(request) {
  const body = navigate.requestSerialize(request);
  const prefix = Buffer.alloc(5);
  prefix.writeUInt32BE(body.length, 1);
  return Buffer.concat([prefix, body]);
}
function messageReader(onEvent) {
  let pending = Buffer.alloc(0);
  return (chunk) => {
    pending = Buffer.concat([pending, chunk]);
    while (pending.length >= 5 && pending.length >= 5 + pending.readUInt32BE(1)) {
      const size = pending.readUInt32BE(1);
      onEvent(navigate.responseDeserialize(pending.subarray(5, 5 + size)));
      pending = pending.subarray(5 + size);
    }
  };
}

// A minimal HTTP/2 client connection (RFC 9113): enough to run Navigate
// streams and reset them. Headers are sent as HPACK literals without
// indexing; the server's header blocks are not decoded (only its DATA is
// read). Honours the server's flow-control windows for what it sends.
class RawConnection {
  static async open(hostPort) {
    const [host, port] = hostPort.split(':');
    const socket = net.connect(Number(port), host);
    await new Promise((resolve, reject) => { socket.once('connect', resolve); socket.once('error', reject); });
    return new RawConnection(socket, hostPort);
  }
  constructor(socket, authority) {
    this.socket = socket;
    this.authority = authority;
    this.nextStream = 1;
    this.streams = new Map();  // id -> { onData, window, queue }
    this.connectionWindow = 65535;
    this.initialWindow = 65535;
    this.input = Buffer.alloc(0);
    socket.on('data', (chunk) => this.receive(chunk));
    socket.on('error', () => {});
    socket.write('PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n');
    const settings = Buffer.alloc(6);  // SETTINGS_INITIAL_WINDOW_SIZE = 2^30
    settings.writeUInt16BE(0x4, 0);
    settings.writeUInt32BE(1 << 30, 2);
    this.frame(0x4, 0, 0, settings);
    const increment = Buffer.alloc(4);
    increment.writeUInt32BE((1 << 30) - 65535, 0);
    this.frame(0x8, 0, 0, increment);  // WINDOW_UPDATE for the connection
  }
  frame(type, flags, stream, payload = Buffer.alloc(0)) {
    const header = Buffer.alloc(9);
    header.writeUIntBE(payload.length, 0, 3);
    header.writeUInt8(type, 3);
    header.writeUInt8(flags, 4);
    header.writeUInt32BE(stream, 5);
    this.socket.write(Buffer.concat([header, payload]));
  }
  openStream(path, onData) {
    const id = this.nextStream;
    this.nextStream += 2;
    const literal = (name, value) => {
      const n = Buffer.from(name), v = Buffer.from(value);
      return Buffer.concat([Buffer.from([0x00, n.length]), n, Buffer.from([v.length]), v]);
    };
    const block = Buffer.concat([
      literal(':method', 'POST'), literal(':scheme', 'http'), literal(':path', path),
      literal(':authority', this.authority), literal('content-type', 'application/grpc'),
      literal('te', 'trailers'),
    ]);
    this.streams.set(id, { onData, window: this.initialWindow, queue: [] });
    this.frame(0x1, 0x4, id, block);  // HEADERS, END_HEADERS
    return id;
  }
  send(id, bytes) {
    this.streams.get(id).queue.push(bytes);
    this.flush();
  }
  flush() {
    for (const [id, s] of this.streams) {
      while (s.queue.length > 0) {
        const next = s.queue[0];
        const size = Math.min(next.length, 16384);
        if (size > s.window || size > this.connectionWindow) break;
        this.frame(0x0, 0, id, next.subarray(0, size));  // DATA, no END_STREAM
        s.window -= size;
        this.connectionWindow -= size;
        if (size === next.length) s.queue.shift(); else s.queue[0] = next.subarray(size);
      }
    }
  }
  reset(id, code) {
    const payload = Buffer.alloc(4);
    payload.writeUInt32BE(code, 0);
    this.frame(0x3, 0, id, payload);  // RST_STREAM
    this.streams.delete(id);
  }
  receive(chunk) {
    this.input = Buffer.concat([this.input, chunk]);
    while (this.input.length >= 9) {
      const length = this.input.readUIntBE(0, 3);
      if (this.input.length < 9 + length) return;
      const type = this.input.readUInt8(3), flags = this.input.readUInt8(4);
      const stream = this.input.readUInt32BE(5) & 0x7fffffff;
      const payload = this.input.subarray(9, 9 + length);
      this.input = this.input.subarray(9 + length);
      if (type === 0x0) {  // DATA (padding: the server sends none)
        this.streams.get(stream)?.onData(payload);
      } else if (type === 0x4 && !(flags & 0x1)) {  // SETTINGS, not an ACK
        for (let k = 0; k + 6 <= payload.length; k += 6) {
          if (payload.readUInt16BE(k) !== 0x4) continue;
          const window = payload.readUInt32BE(k + 2);
          for (const s of this.streams.values()) s.window += window - this.initialWindow;
          this.initialWindow = window;
        }
        this.frame(0x4, 0x1, 0);
      } else if (type === 0x6 && !(flags & 0x1)) {  // PING: answer it
        this.frame(0x6, 0x1, 0, Buffer.from(payload));
      } else if (type === 0x8) {  // WINDOW_UPDATE
        const increment = payload.readUInt32BE(0) & 0x7fffffff;
        if (stream === 0) this.connectionWindow += increment;
        else if (this.streams.has(stream)) this.streams.get(stream).window += increment;
      } else if (type === 0x3 || (type === 0x1 && (flags & 0x1))) {  // the server ended it
        this.streams.delete(stream);
      }
      this.flush();
    }
  }
  close() { this.socket.destroy(); }
}

// One round's first stream: opens a session, sends frames 1..CUT, and once
// frame CUT's result is in, ends the stream with `mode`. Resolves with the
// resume token and the names of the places learned on it.
async function cutMidPlace(mode, raw, robot, frames) {
  let token = '';
  const learned = [];
  let end;
  const done = new Promise((resolve) => { end = resolve; });
  const onEvent = (e) => {
    if (e.session_opened) token = e.session_opened.resume_token;
    if (e.frame_error) fail(`frame ${e.frame_error.sequence_number} refused: ${e.frame_error.message}`);
    if (e.place_learned && !e.replayed) learned.push(e.place_learned.place);
    if (e.frame_result && Number(e.frame_result.sequence_number) === CUT) end();
  };
  const open = { open: { map: MAP, robot_id: robot } };
  if (mode === 'raw') {
    const id = raw.openStream(navigate.path, messageReader(onEvent));
    raw.send(id, grpcMessage(open));
    for (let k = 0; k < CUT; ++k) raw.send(id, grpcMessage({ frame: frames[k] }));
    await done;
    raw.reset(id, http2.constants.NGHTTP2_NO_ERROR);
    await sleep(500);
  } else {
    const session = http2.connect(`http://${target}`);
    session.on('error', () => {});
    const stream = session.request({
      ':method': 'POST', ':path': navigate.path, 'content-type': 'application/grpc', te: 'trailers',
    });
    stream.on('error', () => {});
    stream.on('data', messageReader(onEvent));
    stream.write(grpcMessage(open));
    for (let k = 0; k < CUT; ++k) stream.write(grpcMessage({ frame: frames[k] }));
    await done;
    stream.close(http2.constants.NGHTTP2_NO_ERROR);
    await sleep(500);
    session.close();
  }
  return { token, learned };
}

// The resume over grpc-js: ABORTED while the reset stream still stores its
// state, so it is retried.
async function resume(robot, token, frames) {
  for (let attempt = 0; attempt < 500; ++attempt) {
    const events = [];
    const status = await new Promise((resolve) => {
      const call = client.Navigate();
      call.on('data', (e) => events.push(e));
      call.on('error', () => {});
      call.on('status', resolve);
      call.write({ open: { map: MAP, robot_id: robot, resume_token: token } });
      for (let k = CUT; k < frames.length; ++k) call.write({ frame: frames[k] });
      call.end();
    });
    if (status.code === grpc.status.ABORTED) {
      await sleep(20);
      continue;
    }
    if (status.code !== grpc.status.OK) fail(`resume ended ${status.code} ${status.details}`);
    const detected = events.find((e) => e.place_detected);
    return {
      position: Number(events[0]?.session_opened?.last_processed_sequence_number ?? -1),
      first: detected ? Number(detected.place_detected.first_sequence_number) : 0,
      learned: events.filter((e) => e.place_learned && !e.replayed).map((e) => e.place_learned.place),
    };
  }
  fail('the session stayed attached');
}

const unary = (method, request) =>
  new Promise((resolve, reject) => client[method](request, (e, r) => (e ? reject(e) : resolve(r))));
const map = await unary('CreateMap', { map_id: 'http2-rst', map: {} }).catch((e) => fail(`CreateMap: ${e.details}`));
const frames = walk(map.descriptor_fingerprint);
const raw = await RawConnection.open(target);
const announced = new Set();
let cut = 0;
for (let round = 0; round < rounds; ++round) {
  const mode = round % 2 === 0 ? 'raw' : 'node';
  const robot = `http2-${round}`;
  const first = await cutMidPlace(mode, raw, robot, frames);
  if (!first.token) fail(`round ${round}: no SessionOpened`);
  const after = await resume(robot, first.token, frames);
  for (const name of [...first.learned, ...after.learned]) announced.add(name);
  const bad = !(after.first > 0 && after.first <= CUT);
  cut += bad;
  console.log(`round ${round} (${mode}): resumed at ${after.position}, first place after the resume ` +
              `starts at ${after.first}` + (bad ? ' <- the open place was closed at the reset' : ''));
  if (after.position !== CUT) fail(`resumed at ${after.position}, not ${CUT}`);
}
raw.close();
const listed = await unary('ListPlaces', { parent: MAP, page_size: 1000 }).catch((e) => fail(`ListPlaces: ${e.details}`));
const stored = listed.places.map((p) => p.name).sort();
const expected = [...announced].sort();
console.log(`places announced ${expected.length}, stored ${stored.length}`);
if (JSON.stringify(stored) !== JSON.stringify(expected)) {
  fail(`the map holds ${JSON.stringify(stored)}, the robots were told ${JSON.stringify(expected)}`);
}
console.log(`cut ${cut} of ${rounds}`);
process.exit(cut === 0 ? 0 : 1);
