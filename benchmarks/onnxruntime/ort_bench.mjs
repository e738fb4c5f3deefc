// The ONNX Runtime side of `occwm bench`: times the graphs benchmarks/onnx_export.py wrote, on
// the inputs it wrote, after checking their outputs against the PyTorch reference outputs it wrote.
//
//   node benchmarks/onnxruntime/ort_bench.mjs --dir DIR --threads 1 --warmup 3 --reps 20 --json OUT
//
// Two engines, both with the CPU execution provider, graph optimisation level "all", the given
// intra-op threads, one inter-op thread, sequential execution:
// - onnxruntime: full window: predict = forecast_full.onnx over the 16-frame window (as the PyTorch
//   full-window path); rollout6 = 6 forecasts, the window sliding over the fed-back codes.
// - onnxruntime_streaming: predict = step.onnx with the state as graph inputs and outputs (its
//   next state is kept, as the runtime's observe keeps its predict's step); rollout6 = 6 steps
//   from the same state, each feeding its codes back, the state not kept.
// observe = tokenizer.onnx on one frame for both. A warm-up precedes every timed operation.
import fs from 'node:fs';
import path from 'node:path';
import process from 'node:process';
import ort from 'onnxruntime-node';

function parseArgs(argv) {
  const a = {threads: 1, warmup: 3, reps: 20, json: ''};
  for (let i = 0; i < argv.length; i += 2) {
    const k = argv[i].replace(/^--/, ''), v = argv[i + 1];
    if (v === undefined) throw new Error(`--${k} needs a value`);
    a[k] = ['threads', 'warmup', 'reps'].includes(k) ? Number.parseInt(v, 10) : v;
  }
  if (!a.dir) throw new Error('--dir DIR (from benchmarks/onnx_export.py) is required');
  return a;
}

const kTypes = {uint8: [Uint8Array, 'uint8'], int64: [BigInt64Array, 'int64'], float32: [Float32Array, 'float32'],
                float64: [Float64Array, 'float64']};

function loadArrays(dir, manifest) {
  const arrays = {};
  for (const [name, spec] of Object.entries(manifest.arrays)) {
    const buf = fs.readFileSync(path.join(dir, spec.file));
    const [Ctor, type] = kTypes[spec.dtype];
    const copy = new Uint8Array(buf.byteLength);
    copy.set(buf);
    arrays[name] = {data: new Ctor(copy.buffer), dims: spec.shape, type};
  }
  return arrays;
}

// Rows [from, from + n) of an array whose first axis is the frame axis: one row as a batch of
// one ([1, ...]), several as one batch of n frames ([1, n, ...]).
function rows(a, from, n) {
  const rest = a.dims.slice(1);
  const per = rest.reduce((x, y) => x * y, 1);
  const data = a.data.subarray(from * per, (from + n) * per);
  return new ort.Tensor(a.type, data, n === 1 ? [1, ...rest] : [1, n, ...rest]);
}

function percentiles(ms) {
  const s = [...ms].sort((x, y) => x - y);
  const q = (p) => {
    const idx = (s.length - 1) * p, lo = Math.floor(idx), hi = Math.ceil(idx);
    return s[lo] + (s[hi] - s[lo]) * (idx - lo);
  };
  return {p50: q(0.5), p90: q(0.9), p99: q(0.99), min: s[0], max: s[s.length - 1],
          mean: s.reduce((x, y) => x + y, 0) / s.length, n: s.length};
}

async function timed(fn, warmup, reps) {
  for (let i = 0; i < warmup; ++i) await fn();
  const ms = [];
  for (let i = 0; i < reps; ++i) {
    const t0 = process.hrtime.bigint();
    await fn();
    ms.push(Number(process.hrtime.bigint() - t0) / 1e6);
  }
  return percentiles(ms);
}

function agreement(got, want) {
  let same = 0;
  for (let i = 0; i < want.data.length; ++i) same += got.data[i] === want.data[i] ? 1 : 0;
  return same / want.data.length;
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  const manifest = JSON.parse(fs.readFileSync(path.join(args.dir, 'manifest.json'), 'utf8'));
  const A = loadArrays(args.dir, manifest);
  const H = manifest.history;
  const options = {executionProviders: ['cpu'], graphOptimizationLevel: 'all',
                   intraOpNumThreads: args.threads, interOpNumThreads: 1, executionMode: 'sequential'};
  const tokenizer = await ort.InferenceSession.create(path.join(args.dir, 'tokenizer.onnx'), options);
  const config = {onnxruntime: ort.env.versions?.common ?? 'unknown', node: process.version,
                  execution_provider: 'cpu', graph_optimization: 'all', intra_op_threads: args.threads,
                  inter_op_threads: 1, opset: manifest.opset, history: H};
  const w = args.warmup, n = args.reps, w6 = Math.max(1, Math.floor(w / 2)), n6 = Math.max(3, Math.floor(n / 3));
  const observe = () => tokenizer.run({labels: rows(A.labels, H, 1)});
  if (manifest.kind === 'geo') return benchGeo(args, manifest, A, options, config, observe, w, n, w6, n6);
  const full = await ort.InferenceSession.create(path.join(args.dir, 'forecast_full.onnx'), options);
  const step = await ort.InferenceSession.create(path.join(args.dir, 'step.onnx'), options);
  const nState = manifest.state.length;
  const poseFeed = (i) => rows(A.poses, i, 1);

  // Full window ------------------------------------------------------------------------------
  const window0 = rows(A.tokens, 0, H);
  const forecastFull = (tokens, from) =>
    full.run({tokens, poses: rows(A.poses, from, H)});
  const fullCheck = await forecastFull(window0, 0);
  const fullRollout = async (k) => {
    let win = new BigInt64Array(A.tokens.data.subarray(0, H * A.tokens.dims[1] * A.tokens.dims[2]));
    const hw = A.tokens.dims[1] * A.tokens.dims[2];
    for (let i = 0; i < k; ++i) {
      const out = await forecastFull(new ort.Tensor('int64', win, [1, H, ...A.tokens.dims.slice(1)]), i);
      const next = new BigInt64Array(win.length);
      next.set(win.subarray(hw));
      next.set(out.codes.data, win.length - hw);
      win = next;
    }
  };

  // Streaming --------------------------------------------------------------------------------
  const stateFeed = (state) => Object.fromEntries(state.map((t, i) => [`state_${i}`, t]));
  const runStep = (state, tokenFrame, poseRow) =>
    step.run({token_frame: tokenFrame, pose: poseFeed(poseRow), ...stateFeed(state)});
  const nextState = (out) => Array.from({length: nState}, (_, i) => out[`next_state_${i}`]);
  let state = Array.from({length: nState}, (_, i) => {
    const a = A[`init_state_${i}`];
    return new ort.Tensor('float32', a.data, a.dims);
  });
  for (let t = 0; t < H - 1; ++t) state = nextState(await runStep(state, rows(A.tokens, t, 1), t));
  const streamCheck = await runStep(state, rows(A.tokens, H - 1, 1), H - 1);
  state = nextState(streamCheck);
  // Steady state from here on: the K/V caches hold W frames. Each timed predict keeps its state.
  let frame = H;
  const streamPredict = async () => {
    const out = await runStep(state, rows(A.tokens, frame % (A.poses.dims[0]), 1), frame % A.poses.dims[0]);
    state = nextState(out);
    frame += 1;
  };
  const streamRollout = async (k) => {
    let s = state, tokenFrame = rows(A.tokens, H, 1);
    for (let i = 0; i < k; ++i) {
      const out = await runStep(s, tokenFrame, H + i);
      s = nextState(out);
      tokenFrame = out.codes;
    }
  };

  const check = (out, prefix) => ({
    codes_agree: agreement(out.codes, A[`ref_${prefix}_codes`]),
    classes_agree: agreement(out.classes, A[`ref_${prefix}_classes`]),
    against: prefix === 'full' ? 'PyTorch forward_full over the window' :
                                 'PyTorch RoboOccWorld.step from a fresh state',
  });
  const result = {
    onnxruntime: {...config, path: 'full window each step', check: check(fullCheck, 'full')},
    onnxruntime_streaming: {...config, path: 'streaming step, state as graph inputs/outputs',
                            check: check(streamCheck, 'stream')},
  };
  for (const [name, r] of Object.entries(result))
    process.stderr.write(`ort_bench: ${name} check: codes ${(100 * r.check.codes_agree).toFixed(3)} %, ` +
                         `classes ${(100 * r.check.classes_agree).toFixed(3)} % agree with ${r.check.against}\n`);

  const obs = await timed(observe, w, n);
  result.onnxruntime.observe_ms = obs;
  result.onnxruntime.predict_ms = await timed(() => forecastFull(window0, 0), w, n);
  result.onnxruntime.rollout_step_ms = await timed(() => fullRollout(1), w, n);
  result.onnxruntime.rollout6_ms = await timed(() => fullRollout(6), w6, n6);
  result.onnxruntime_streaming.observe_ms = obs;
  result.onnxruntime_streaming.predict_ms = await timed(streamPredict, w, n);
  result.onnxruntime_streaming.rollout_step_ms = await timed(() => streamRollout(1), w, n);
  result.onnxruntime_streaming.rollout6_ms = await timed(() => streamRollout(6), w6, n6);
  const text = JSON.stringify(result, null, 2) + '\n';
  if (args.json) fs.writeFileSync(args.json, text);
  else process.stdout.write(text);
}

// A geometry-head model: predict = geo.onnx (the warp of the 16 history frames into the next grid
// and the head); rollout = one such forecast per pose from the same observed history (the head
// does not feed its forecasts back); no streaming state exists, so there is no streaming engine.
async function benchGeo(args, manifest, A, options, config, observe, w, n, w6, n6) {
  const geo = await ort.InferenceSession.create(path.join(args.dir, 'geo.onnx'), options);
  const labels = new ort.Tensor('uint8', A.geo_labels.data, A.geo_labels.dims);
  const g2w = new ort.Tensor('float64', new Float64Array(A.geo_grid_to_world.data), A.geo_grid_to_world.dims);
  const nextG2w = (i) => new ort.Tensor('float64', A.geo_next_grid_to_world.data.subarray(16 * i, 16 * (i + 1)), [4, 4]);
  const forecast = (i) => geo.run({labels, grid_to_world: g2w, next_grid_to_world: nextG2w(i)});
  const out = await forecast(0);
  const check = {classes_agree: agreement(out.classes, A.ref_geo_classes),
                 against: 'PyTorch geometry head (warp of the history, head)'};
  process.stderr.write(`ort_bench: onnxruntime check: classes ${(100 * check.classes_agree).toFixed(3)} % agree with ${check.against}\n`);
  const rollout = async (k) => { for (let i = 0; i < k; ++i) await forecast(i); };
  const r = {...config, path: 'geometry head: warp of the history + head each step', check};
  r.observe_ms = await timed(observe, w, n);
  r.predict_ms = await timed(() => forecast(0), w, n);
  r.rollout_step_ms = await timed(() => rollout(1), w, n);
  r.rollout6_ms = await timed(() => rollout(6), w6, n6);
  const result = {onnxruntime: r, onnxruntime_streaming: {skipped:
    'geometry-head model: its forecast is the warp of the history and the head, no state to stream'}};
  const text = JSON.stringify(result, null, 2) + '\n';
  if (args.json) fs.writeFileSync(args.json, text);
  else process.stdout.write(text);
}

main().catch((e) => {
  process.stderr.write(`ort_bench: ${e.stack || e}\n`);
  process.exit(1);
});
