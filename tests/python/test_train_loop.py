"""Training loops (occwm.train): loss falls, exact resume, torchrun with 2 CPU processes.

Data: `occwm synth --split tiny --frames 20` (4 train + 2 val scenes). Models: the `small`
preset shrunk further through --model-overrides so the whole file takes well under a minute.
"""
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm.train.common import load_model_file, torch_load  # noqa: E402
from occwm.train.train_tokenizer import TokenizerTrainConfig, train as train_tokenizer  # noqa: E402
from occwm.train.train_world import WorldTrainConfig, train as train_world  # noqa: E402

torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[2]
TINY_TOKENIZER = json.dumps({"tokenizer": {"class_embed_dim": 2, "decoder_voxel_dim": 2, "channels": [8, 16],
                                           "num_res_blocks": 1, "num_groups": 4}})
TINY_WORLD = json.dumps({"world_model": {"dim": 16, "enc_layers": 1, "mid_blocks": 1, "dec_layers": 1,
                                         "num_heads": 2, "ffn_dim": 32, "pose_hidden": 16, "mid_groups": 4}})


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory, run_occwm):
    out = tmp_path_factory.mktemp("tiny20")
    run_occwm("synth", "--split", "tiny", "--seed", "1", "--frames", "20", "--threads", "1", "--quiet", "--out", out,
              timeout=300)
    return out


def tok_cfg(data, out, **kw):
    base = dict(data=str(data), out=str(out), model_overrides=TINY_TOKENIZER, batch_size=2, lr=3e-3,
                warmup_steps=2, steps=20, log_every=5, ckpt_every=1000, eval_frames=4, threads=1)
    base.update(kw)
    return TokenizerTrainConfig(**base)


def world_cfg(data, tokenizer, out, **kw):
    base = dict(data=str(data), out=str(out), tokenizer=str(tokenizer), model_overrides=TINY_WORLD, window=5,
                batch_size=2, lr=3e-3, warmup_steps=2, steps=20, log_every=5, ckpt_every=1000, threads=1)
    base.update(kw)
    return WorldTrainConfig(**base)


@pytest.fixture(scope="module")
def trained_tokenizer(tiny_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("tok")
    res = train_tokenizer(tok_cfg(tiny_data, out))
    return out, res


def test_tokenizer_loss_falls_and_run_dir(trained_tokenizer):
    out, res = trained_tokenizer
    losses = res["losses"]
    assert len(losses) == 20 and all(map(lambda v: v == v, losses))
    assert sum(losses[-3:]) / 3 < sum(losses[:3]) / 3 - 0.1, losses
    for f in ("tokenizer.pt", "ckpt.pt", "config.json", "log.jsonl"):
        assert (out / f).is_file(), f
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["stage"] == "tokenizer" and cfg["train"]["steps"] == 20 and cfg["total_steps"] == 20
    assert cfg["model"]["tokenizer"]["channels"] == [8, 16]
    records = [json.loads(ln) for ln in (out / "log.jsonl").read_text().splitlines()]
    train_recs = [r for r in records if r["kind"] == "train"]
    assert [r["step"] for r in train_recs] == [5, 10, 15, 20]
    assert {"loss", "ce", "lovasz", "embed", "perplexity", "codes_used", "dead_codes", "steps_per_s"} <= set(train_recs[-1])
    assert any(r["kind"] == "val" and 0 <= r["recon_iou"] <= 100 for r in records)
    mf = load_model_file(out / "tokenizer.pt", "tokenizer")  # weights_only loadable
    assert mf["step"] == 20 and len(mf["hash"]) == 64


def test_existing_run_needs_resume(trained_tokenizer, tiny_data):
    out, _ = trained_tokenizer
    with pytest.raises(SystemExit):
        train_tokenizer(tok_cfg(tiny_data, out))


def _same_state(a: torch.nn.Module, b: torch.nn.Module):
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k
    for (na, ba), (nb, bb) in zip(a.named_buffers(), b.named_buffers()):
        assert na == nb and torch.equal(ba, bb), na


def test_tokenizer_resume_is_exact(tiny_data, tmp_path):
    # restart_every 3 so that dead-code restarts (and the non-persistent usage EMA) take part;
    # dead_code_threshold high so that codes are declared dead within these few steps.
    over = json.loads(TINY_TOKENIZER)
    over["tokenizer"]["dead_code_threshold"] = 0.995  # unused for one step = dead
    kw = dict(steps=8, restart_every=3, model_overrides=json.dumps(over), val_split="")
    full = train_tokenizer(tok_cfg(tiny_data, tmp_path / "full", **kw))
    train_tokenizer(tok_cfg(tiny_data, tmp_path / "part", stop_at=5, **kw))
    assert torch_load(tmp_path / "part" / "ckpt.pt", trusted=True)["step"] == 5
    resumed = train_tokenizer(tok_cfg(tiny_data, tmp_path / "part", resume=True, **kw))
    assert resumed["step"] == 8
    assert resumed["losses"] == full["losses"][5:]
    _same_state(full["model"], resumed["model"])
    ck_full = torch_load(tmp_path / "full" / "ckpt.pt", trusted=True)
    ck_res = torch_load(tmp_path / "part" / "ckpt.pt", trusted=True)
    for k, v in ck_full["optimizer"]["state"].items():
        for name in v:
            assert torch.equal(v[name], ck_res["optimizer"]["state"][k][name])
    recs = [json.loads(ln) for ln in (tmp_path / "part" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in recs] == sorted(r["step"] for r in recs)  # truncated at the checkpoint
    assert [r["step"] for r in recs if r["kind"] == "restart"] == [3, 6]  # restarts took part


def test_world_loss_falls_and_cache(trained_tokenizer, tiny_data, tmp_path):
    tok_dir, _ = trained_tokenizer
    res = train_world(world_cfg(tiny_data, tok_dir / "tokenizer.pt", tmp_path / "w"))
    losses = res["losses"]
    assert sum(losses[-3:]) / 3 < sum(losses[:3]) / 3 - 0.1, losses
    caches = sorted((tok_dir / "token_cache").glob("tokens-*.pt"))
    assert len(caches) == 2  # train and val splits
    c = torch.load(caches[0], weights_only=True)
    assert c["tokens"][0].dtype == torch.int16 and c["tokens"][0].shape == (20, 30, 30)
    assert c["poses"][0].shape == (19, 18)
    mf = load_model_file(tmp_path / "w" / "world.pt", "world_model")
    tok = load_model_file(tok_dir / "tokenizer.pt", "tokenizer")
    assert mf["tokenizer_hash"] == tok["hash"]
    assert torch.equal(mf["state_dict"]["input_embed.codebook"], tok["state_dict"]["codebook.embedding.weight"])
    recs = [json.loads(ln) for ln in (tmp_path / "w" / "log.jsonl").read_text().splitlines()]
    val = [r for r in recs if r["kind"] == "val"][-1]
    assert 0 <= val["val_acc"] <= 1 and val["val_windows"] == 2


@pytest.mark.parametrize("variant", ["roboocc", "occworld"])
def test_world_resume_is_exact(trained_tokenizer, tiny_data, tmp_path, variant):
    tok = trained_tokenizer[0] / "tokenizer.pt"
    kw = dict(steps=6, variant=variant, val_split="")
    full = train_world(world_cfg(tiny_data, tok, tmp_path / "full", **kw))
    train_world(world_cfg(tiny_data, tok, tmp_path / "part", stop_at=3, **kw))
    resumed = train_world(world_cfg(tiny_data, tok, tmp_path / "part", resume=True, **kw))
    assert resumed["losses"] == full["losses"][3:]
    _same_state(full["model"], resumed["model"])  # BatchNorm running statistics included


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def torchrun(module: str, args: list, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO / "tools" / "python"), OMP_NUM_THREADS="1")
    # --redirects 1 --tee 1: torchrun of PyTorch 1.13 under Python 3.11 crashes on its default
    # "--redirects 0" (Std.from_str misses the zero flag); tee'ing stdout avoids that path and
    # is harmless on 2.x. Output lines then carry a "[default<rank>]:" prefix.
    cmd = ["/usr/bin/python3", "-m", "torch.distributed.run", "--nproc_per_node", "2",
           "--master_addr", "127.0.0.1", "--master_port", str(free_port()), "--redirects", "1", "--tee", "1",
           "--log_dir", str(Path(args[args.index("--out") + 1]).parent / "torchrun-logs"), "-m", module, *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=str(REPO))
    assert r.returncode == 0, f"{' '.join(cmd)}\nstdout:\n{r.stdout[-4000:]}\nstderr:\n{r.stderr[-4000:]}"
    return r


def test_torchrun_two_cpu_processes(trained_tokenizer, tiny_data, tmp_path):
    # Stage 1 with a dead-code restart (rank 0 decides, broadcast), stage 2 with the token
    # cache built by rank 0; both end with the ranks-in-sync check of distributed.py.
    over = json.loads(TINY_TOKENIZER)
    over["tokenizer"]["dead_code_threshold"] = 0.995  # unused for one step = dead
    r = torchrun("occwm.train.train_tokenizer",
                 ["--data", str(tiny_data), "--out", str(tmp_path / "tok"), "--model-overrides", json.dumps(over),
                  "--steps", "4", "--batch-size", "1", "--restart-every", "2", "--log-every", "2",
                  "--eval-frames", "2"])
    assert "2 process(es)" in r.stdout and "restarted" in r.stdout
    assert r.stdout.count("done:") == 1  # only rank 0 prints
    r = torchrun("occwm.train.train_world",
                 ["--data", str(tiny_data), "--tokenizer", str(tmp_path / "tok" / "tokenizer.pt"),
                  "--out", str(tmp_path / "w"), "--model-overrides", TINY_WORLD, "--window", "5",
                  "--steps", "3", "--log-every", "1"])
    assert "global batch 2" in r.stdout
    assert (tmp_path / "w" / "world.pt").is_file()
    lines = (tmp_path / "w" / "log.jsonl").read_text().splitlines()
    assert [json.loads(ln)["step"] for ln in lines if json.loads(ln)["kind"] == "train"] == [1, 2, 3]


def test_geo_head_resume_is_exact(tiny_data, tmp_path):
    """The geometry head's trainer runs the same loop (common.train_loop): stopped at step 2 and
    resumed, it ends with the weights of an uninterrupted run, and logs each step once."""
    from occwm.train.train_geo import load_head, main as train_geo

    def args(out, *extra):
        return ["--data", str(tiny_data), "--out", str(out), "--steps", "4", "--batch-size", "1",
                "--head", json.dumps({"hidden": 4}), "--ckpt-every", "2", "--log-every", "1",
                "--warmup-steps", "1", "--threads", "1", "--val-split", "", *extra]

    train_geo(args(tmp_path / "a"))
    train_geo(args(tmp_path / "b", "--stop-at", "2"))
    assert not (tmp_path / "b" / "done.json").exists()
    train_geo(args(tmp_path / "b", "--resume"))
    assert (tmp_path / "b" / "done.json").exists()
    a = load_head(tmp_path / "a" / "geo.pt").state_dict()
    b = load_head(tmp_path / "b" / "geo.pt").state_dict()
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    recs = [json.loads(x) for x in (tmp_path / "b" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in recs if r.get("kind") == "train"] == [1, 2, 3, 4]
