"""torch.distributed through torchrun, kept explicit.

    /usr/bin/python3 -m torch.distributed.run --nproc_per_node 2 -m occwm.train.train_world ...

torchrun sets RANK / WORLD_SIZE / LOCAL_RANK; without them everything here is a no-op and the
trainers run as one plain process. Backend: nccl when the process trains on CUDA, gloo on CPU.

Why no DistributedDataParallel: the trainers call sub-modules directly (the tokenizer loop runs
encode, quantize and decode separately so it can keep the encoder output for the dead-code
restart), which DDP's forward-hook bookkeeping does not support. Instead, after each backward,
`all_reduce_mean_` averages the gradients (one flattened buffer per dtype, so one collective per
step) and the floating buffers (BatchNorm running statistics, the codebook usage EMA), which
keeps every rank's model, optimizer and buffers identical step for step. `check_in_sync` verifies
that at the end of a run. Sharding is done by the trainers' EpochSampler (a DistributedSampler
equivalent indexed by global step, which is what makes resume exact).
"""
from __future__ import annotations

import datetime
import os
from dataclasses import dataclass
from typing import Iterable, List

import torch
import torch.distributed as dist


@dataclass
class DistInfo:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def pick_device(pref: str, local_rank: int = 0) -> torch.device:
    """'auto' -> cuda:<local_rank> when CUDA is available, else cpu; 'cpu' / 'cuda' / 'cuda:N' as given."""
    if pref == "auto":
        pref = "cuda" if torch.cuda.is_available() else "cpu"
    if pref == "cuda":
        return torch.device("cuda", local_rank)
    return torch.device(pref)


def setup(device_pref: str = "auto", timeout_s: float = 1800.0) -> DistInfo:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = pick_device(device_pref, local_rank)
    if device.type == "cuda":
        torch.cuda.set_device(device)
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        dist.init_process_group(backend, timeout=datetime.timedelta(seconds=timeout_s))
    return DistInfo(rank, world, local_rank, device)


def cleanup() -> None:
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def barrier(info: DistInfo) -> None:
    if info.enabled:
        dist.barrier()


def all_reduce_mean_(tensors: Iterable[torch.Tensor], info: DistInfo) -> None:
    """In place: every tensor becomes its mean over the ranks. One collective per dtype."""
    if not info.enabled:
        return
    by_dtype = {}
    for t in tensors:
        by_dtype.setdefault(t.dtype, []).append(t)
    for ts in by_dtype.values():
        flat = torch.cat([t.reshape(-1) for t in ts])
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        flat /= info.world_size
        offset = 0
        for t in ts:
            n = t.numel()
            t.copy_(flat[offset:offset + n].view_as(t))
            offset += n


def broadcast_(tensors: Iterable[torch.Tensor], info: DistInfo, src: int = 0) -> None:
    if info.enabled:
        for t in tensors:
            dist.broadcast(t, src)


def sync_gradients_and_buffers(model: torch.nn.Module, info: DistInfo) -> None:
    """Average gradients and floating-point buffers over the ranks (see the module docstring)."""
    if not info.enabled:
        return
    grads = []
    for p in model.parameters():
        if p.requires_grad:
            if p.grad is None:  # a parameter unused this step still takes part, as zeros
                p.grad = torch.zeros_like(p)
            grads.append(p.grad)
    all_reduce_mean_(grads, info)
    all_reduce_mean_([b for b in model.buffers() if b.is_floating_point()], info)


def all_gather_object(obj, info: DistInfo) -> List[object]:
    if not info.enabled:
        return [obj]
    out = [None] * info.world_size
    dist.all_gather_object(out, obj)
    return out


def reduce_scalars(values: dict, info: DistInfo) -> dict:
    """Mean over the ranks of a dict of floats (for logging)."""
    if not info.enabled or not values:
        return values
    keys = list(values)  # every rank builds the dict in the same order
    t = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64,
                     device=info.device if info.device.type == "cuda" else "cpu")
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return {k: float(v) / info.world_size for k, v in zip(keys, t.tolist())}


@torch.no_grad()
def check_in_sync(model: torch.nn.Module, info: DistInfo) -> None:
    """Raise if the ranks' parameters differ (they must be bit-identical by construction)."""
    if not info.enabled:
        return
    local = torch.stack([p.double().sum() for p in model.parameters()]).cpu()
    sums = all_gather_object(local, info)
    for r, s in enumerate(sums):
        if not torch.equal(s, sums[0]):
            raise RuntimeError(f"rank {r}'s parameters differ from rank 0's: distributed training diverged")
