// grpc-js `call.cancel()` in the middle of a place, then a resume: the
// robot's open place must still be open (issue 12: a cancel is not a
// half-close). Run by tests/scripting/grpcjs_cancel_test.cc.
//
// Usage: node grpcjs_cancel.mjs HOST:PORT PROTO_DIR ROUNDS
// Each round: open a session, send place 0 (20 frames), 6 transition frames
// and 10 frames of place 1, wait for frame 36's result, call.cancel(); then
// resume with the token, send the rest and half-close. The first place
// closed after the resume must start at or before frame 36. Prints one line
// per round and "cut N of ROUNDS"; exit 0 when N is 0, 1 otherwise.
import grpc from '@grpc/grpc-js';
import loader from '@grpc/proto-loader';
import { walk } from './synthetic_walk.mjs';

const [target, protoDir, roundsArg] = process.argv.slice(2);
const rounds = Number(roundsArg || 10);
const def = loader.loadSync('topos/v1/topos_service.proto', {
  includeDirs: [protoDir, '/usr/include'], keepCase: true, longs: String, defaults: true, oneofs: true,
});
const topos = grpc.loadPackageDefinition(def).topos.v1;
const client = new topos.Topos(target, grpc.credentials.createInsecure());
const CUT = 36;

const unary = (method, request) =>
  new Promise((resolve, reject) => client[method](request, (e, r) => (e ? reject(e) : resolve(r))));
const fail = (why) => { console.log(`FAIL ${why}`); process.exit(1); };

async function cancelMidPlace(robot, frames) {
  let token = '';
  await new Promise((resolve) => {
    const call = client.Navigate();
    call.on('data', (e) => {
      if (e.session_opened) token = e.session_opened.resume_token;
      if (e.frame_error) fail(`frame ${e.frame_error.sequence_number} refused: ${e.frame_error.message}`);
      if (e.frame_result && Number(e.frame_result.sequence_number) === CUT) call.cancel();
    });
    call.on('error', () => {});
    call.on('status', () => resolve());
    call.write({ open: { map: 'maps/grpcjs-cancel', robot_id: robot } });
    for (let k = 0; k < CUT; ++k) call.write({ frame: frames[k] });
  });
  return token;
}

async function resume(robot, token, frames) {
  // ABORTED while the cancelled stream still stores its state.
  for (let attempt = 0; attempt < 500; ++attempt) {
    const events = [];
    const status = await new Promise((resolve) => {
      const call = client.Navigate();
      call.on('data', (e) => events.push(e));
      call.on('error', () => {});
      call.on('status', resolve);
      call.write({ open: { map: 'maps/grpcjs-cancel', robot_id: robot, resume_token: token } });
      for (let k = CUT; k < frames.length; ++k) call.write({ frame: frames[k] });
      call.end();
    });
    if (status.code === grpc.status.ABORTED) {
      await new Promise((r) => setTimeout(r, 20));
      continue;
    }
    if (status.code !== grpc.status.OK) fail(`resume ended ${status.code} ${status.details}`);
    const detected = events.find((e) => e.place_detected);
    return {
      position: Number(events[0]?.session_opened?.last_processed_sequence_number ?? -1),
      first: detected ? Number(detected.place_detected.first_sequence_number) : 0,
    };
  }
  fail('the session stayed attached');
}

const map = await unary('CreateMap', { map_id: 'grpcjs-cancel', map: {} }).catch((e) => fail(`CreateMap: ${e.details}`));
const frames = walk(map.descriptor_fingerprint);
let cut = 0;
for (let round = 0; round < rounds; ++round) {
  const robot = `grpcjs-${round}`;
  const token = await cancelMidPlace(robot, frames);
  if (!token) fail('no SessionOpened');
  const { position, first } = await resume(robot, token, frames);
  const bad = !(first > 0 && first <= CUT);
  cut += bad;
  console.log(`round ${round}: resumed at ${position}, first place after the resume starts at ${first}` +
              (bad ? ' <- the open place was closed at the cancel' : ''));
  if (position !== CUT) fail(`resumed at ${position}, not ${CUT}`);
}
console.log(`cut ${cut} of ${rounds}`);
process.exit(cut === 0 ? 0 : 1);
