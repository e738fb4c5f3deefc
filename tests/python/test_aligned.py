"""The aligned world model (occwm.model.aligned) and its training cache (occwm.train.aligned_cache):

- the cache's fast warp equals the reference warp's histogram (occwm.model.geo.warp_features)
  within float32 rounding;
- the untrained model (zero output layer) forecasts exactly the history vote's rule, and so does
  its ablation (world=False) with any weights;
- the streaming path (`step`) reproduces the teacher-forced one step by step, with trained-like
  (random, non-zero) weights;
- the world model's output matters once its output layer is non-zero;
- a short training run writes a model file that loads and resumes.
"""
import json
import subprocess

import numpy as np
import pytest
import torch

from occwm.model.aligned import AlignedConfig, AlignedWorld
from occwm.model.config import WorldModelConfig
from occwm.model.geo import source_coords, warp_features
from occwm.train.aligned_cache import ENTRIES, one_hot_codes, pool_xy, warp_hist

TINY_WORLD = WorldModelConfig(dim=8, enc_layers=1, mid_blocks=1, dec_layers=1, num_heads=2, ffn_dim=16,
                              pose_hidden=8, mid_groups=2)
SMALL_GRID = AlignedConfig(num_classes=13, grid=(8, 6, 4))


def pose(yaw, t):
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = t
    return m


def test_fast_warp_equals_reference_histogram():
    rng = np.random.default_rng(3)
    lab = rng.integers(0, 12, (20, 18, 10)).astype(np.uint8)
    lab[rng.random(lab.shape) < 0.4] = 255
    g0, g1 = pose(0.1, [1.0, 2.0, 0.0]), pose(0.35, [1.21, 2.13, 0.03])
    _, soft, _ = warp_features(lab, source_coords(g0, g1, lab.shape, 0.08))
    fast = warp_hist(one_hot_codes(lab, 12), g0, g1, lab.shape, 0.08)
    assert fast.shape == soft.shape
    assert float((fast - soft).abs().max()) < 1e-4


def test_cache_entries_follow_the_protocols():
    nxt = [e for e in ENTRIES if e[0] == e[1]]
    assert [e[0] for e in nxt] == list(range(16))
    assert all(e[2] == list(range(max(0, e[0] - 15), e[0] + 1)) for e in nxt)
    ar = ENTRIES[16:]
    assert [e[0] for e in ar] == [6, 7, 8, 9, 10] and all(e[1] == 5 and e[2] == list(range(6)) for e in ar)


def inputs(seed, b=1, t=4, acfg=SMALL_GRID):
    g = torch.Generator().manual_seed(seed)
    k, (nx, ny, nz) = acfg.num_classes, acfg.grid
    vote = torch.rand(b, t, k, nx, ny, nz, generator=g)
    vote = vote / vote.sum(2, keepdim=True)
    pooled = torch.rand(b, t, 2 * (k + 2), nx // 2, ny // 2, nz, generator=g)
    poses = torch.randn(b, t, 18, generator=g) * 0.1
    return pooled, vote, poses


def vote_rule(vote, empty_scale=0.8):
    v = vote.clone()
    v[:, :, 0] *= empty_scale
    return v.argmax(2)


def test_untrained_model_is_the_history_vote():
    torch.manual_seed(0)
    m = AlignedWorld(TINY_WORLD, SMALL_GRID).eval()
    pooled, vote, poses = inputs(1)
    with torch.no_grad():
        out = m(pooled, vote, poses)
    assert torch.equal(out.argmax(2), vote_rule(vote))


def randomize(m):
    torch.manual_seed(5)
    with torch.no_grad():
        for p in m.parameters():
            p.add_(torch.randn_like(p) * 0.2)


def test_ablation_is_the_vote_with_any_weights_and_the_world_model_matters():
    m = AlignedWorld(TINY_WORLD, SMALL_GRID).eval()
    randomize(m)
    pooled, vote, poses = inputs(2)
    with torch.no_grad():
        abl = m(pooled, vote, poses, world=False)
        full = m(pooled, vote, poses)
    assert torch.equal(abl.argmax(2), vote_rule(vote))
    assert float((full.argmax(2) != abl.argmax(2)).float().mean()) > 0.05


def test_streaming_equals_teacher_forced():
    m = AlignedWorld(TINY_WORLD, SMALL_GRID).eval()
    randomize(m)
    pooled, vote, poses = inputs(3, t=5)
    with torch.no_grad():
        full = m(pooled, vote, poses)
        state = m.init_state(1)
        for t in range(5):
            y = m.step(state, pooled[:, t], vote[:, t], poses[:, t])
            assert float((y - full[:, t]).abs().max()) < 1e-4


def test_pool_and_decode_share_the_voxel_layout():
    """unpool(pool(x)) keeps each voxel in its own cell: a decoded cell's logits land on the
    2 x 2 voxels pool_xy averaged."""
    acfg = SMALL_GRID
    m = AlignedWorld(TINY_WORLD, acfg)
    h = torch.zeros(1, 4, 3, TINY_WORLD.dim)
    with torch.no_grad():
        m.norm.weight.fill_(1.0)
        m.unpool.weight.zero_()
        m.unpool.bias.copy_(torch.arange(acfg.out_features, dtype=torch.float32))
    out = m.decode(h)[0]  # (K, X, Y, Z)
    k, nz = acfg.num_classes, acfg.grid[2]
    # bias index = ((px * p + py) * Z + z) * K + c, the same for every cell
    for x, y, z, c in [(0, 0, 0, 0), (3, 2, 1, 5), (7, 5, 3, 12)]:
        px, py = x % 2, y % 2
        assert float(out[c, x, y, z]) == ((px * 2 + py) * nz + z) * k + c
    v = torch.arange(8 * 6 * 4, dtype=torch.float32).view(1, 8, 6, 4)
    p = pool_xy(v)
    assert float(p[0, 1, 2, 3]) == float(v[0, 2:4, 4:6, 3].mean())


@pytest.fixture(scope="module")
def tiny_cache(tmp_path_factory, occwm_bin):
    root = tmp_path_factory.mktemp("aligned")
    data = root / "data"
    subprocess.run([str(occwm_bin), "synth", "--split", "tiny", "--seed", "21", "--frames", "17",
                    "--out", str(data), "--quiet", "--threads", "1"], check=True)
    from occwm.train.aligned_cache import build
    for split in ("train", "val"):
        build(data, split, root / "cache" / f"gt-{split}", 13, max_scenes=1)
    return root


def test_training_writes_a_model_file_and_resumes(tiny_cache):
    from occwm.train.train_aligned import load_model, main
    out = tiny_cache / "run"
    common = ["--data", str(tiny_cache / "cache"), "--tracks", "gt", "--out", str(out), "--steps", "3",
              "--world", json.dumps({"dim": 8, "enc_layers": 1, "mid_blocks": 1, "dec_layers": 1,
                                     "num_heads": 2, "ffn_dim": 16, "pose_hidden": 8, "mid_groups": 2}),
              "--ckpt-every", "2", "--log-every", "1", "--warmup-steps", "1"]
    main(common + ["--stop-at", "2"])
    main(common + ["--resume"])
    m = load_model(out / "aligned.pt")
    assert m.acfg.num_classes == 13
    log = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log if "loss" in r] == [1, 2, 3]
    assert any("val_gt_next_iou" in r for r in log)


def test_kernel_golden_vectors_regenerate_identically(tmp_path):
    """tests/golden/aligned/kernels.safetensors is what occwm.golden_aligned writes, byte for byte
    (the C++ kernels are checked against it: tests/cpp/test_aligned_kernels.cpp)."""
    from pathlib import Path

    from occwm.golden_aligned import write
    repo = Path(__file__).resolve().parents[2]
    assert write(tmp_path).read_bytes() == (repo / "tests" / "golden" / "aligned" / "kernels.safetensors").read_bytes()


@pytest.mark.parametrize("prior_known", [False, True])
def test_fusion_starts_as_nothing_and_streams(prior_known):
    acfg = AlignedConfig(num_classes=13, grid=(8, 6, 4), fusion_hidden=4, prior_known=prior_known)
    torch.manual_seed(0)
    m = AlignedWorld(TINY_WORLD, acfg).eval()
    pooled, vote, poses = inputs(4, acfg=acfg)
    # Partly known voxels: the class mass is the share of frames that knew the voxel (0 = none).
    vote = vote * (torch.randint(0, 17, vote[:, :, :1].shape, generator=torch.Generator().manual_seed(9)) / 16.0)
    with torch.no_grad():
        assert torch.equal(m(pooled, vote, poses).argmax(2), vote_rule(vote))
    randomize(m)
    with torch.no_grad():
        full = m(pooled, vote, poses)
        state = m.init_state(1)
        for t in range(pooled.shape[1]):
            y = m.step(state, pooled[:, t], vote[:, t], poses[:, t])
            assert float((y - full[:, t]).abs().max()) < 1e-4


@pytest.mark.parametrize("prior_known", [False, True])
def test_export_round_trips(tmp_path, prior_known):
    from occwm.export_aligned import export, load_export
    acfg = AlignedConfig(num_classes=13, grid=(8, 6, 4), fusion_hidden=4, prior_known=prior_known)
    m = AlignedWorld(TINY_WORLD, acfg).eval()
    randomize(m)
    export(m, tmp_path / "e", "tiny")
    back = load_export(tmp_path / "e")
    pooled, vote, poses = inputs(6, acfg=acfg)
    with torch.no_grad():
        assert torch.equal(m(pooled, vote, poses), back(pooled, vote, poses))


def test_init_widens_the_fusion_with_live_units_and_the_same_function():
    """--init across fusion_hidden 4 -> 8 (resize_into): the widened model computes what the
    narrow one did, and the new hidden units get gradients (their input weights are fresh, not
    zero), so a wider fusion can learn."""
    from occwm.train.train_aligned import resize_into
    narrow_cfg = AlignedConfig(num_classes=13, grid=(8, 6, 4), fusion_hidden=4, prior_known=True)
    wide_cfg = AlignedConfig(num_classes=13, grid=(8, 6, 4), fusion_hidden=8, prior_known=True)
    torch.manual_seed(0)
    narrow = AlignedWorld(TINY_WORLD, narrow_cfg).eval()
    randomize(narrow)
    wide = AlignedWorld(TINY_WORLD, wide_cfg).eval()
    src = narrow.state_dict()
    resized = resize_into(wide.state_dict(), src)
    assert sorted(n.split(" ")[0] for n in resized) == ["fuse_in.bias", "fuse_in.weight", "fuse_out.weight"]
    wide.load_state_dict(src)
    assert float(wide.fuse_in.weight[4:].abs().sum()) > 0  # live: fresh weights
    assert float(wide.fuse_out.weight[:, 4:].abs().sum()) == 0  # no effect yet
    pooled, vote, poses = inputs(3, acfg=wide_cfg)
    with torch.no_grad():
        assert float((wide(pooled, vote, poses) - narrow(pooled, vote, poses)).abs().max()) < 1e-5
    wide(pooled, vote, poses).square().mean().backward()
    assert float(wide.fuse_out.weight.grad[:, 4:].abs().sum()) > 0
