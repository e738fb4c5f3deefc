"""The aligned world model (variant `roboocc-aligned`): HSTA + CCSA over the history aligned to
the next pose, deciding the forecast on top of the history vote.

The next pose is known when a forecast is asked for. At step t (forecast of frame t+1) every
observed frame of the history is warped into frame t+1's grid (occwm.model.geo's warp); two
code histograms per voxel come out of it, each over K classes, unknown and outside (K + 2):
- the vote: the mean of the last `history` frames' trilinear histograms (history-vote's input);
- the newest frame's own histogram (what changed last: people, new views).

    pooled  = mean over 2 x 2 voxels in x, y of [vote, newest]     (2 (K + 2), 30, 30, Z)
    x_t     = W_in flatten_z(pooled) + b                            (C, 30, 30) per step
    h       = encoder -> middle -> decoder (the paper's HSTA / CCSA layers, world_model.py,
              over the sequence of steps, CCSA conditioned on the pose t -> t+1)
    u       = W_out LayerNorm(h) + b                                (2 * 2 * Z * K per cell)
    logits  = unpool(u) + prior_scale * log(vote_classes * [empty_scale, 1, ..., 1] + prior_eps)
              (with a gate: prior_scale * log(...) + (1 - m)^gate_power (unpool(u) + fusion))

W_out starts at zero, so the untrained model forecasts what history-vote does (the vote's
argmax, empty x empty_scale; a voxel no frame knows has equal logits: empty, the lowest
class); training learns what the vote cannot give: space no frame saw
(scene completion from layout), the vote's own errors where perception erred consistently, what
moves. The vote is an input of the world model and the residual's base, not an override: the
world model's logits decide every voxel. The prior is the vote's log (a Bayesian fusion's
form): a linear prior (prior_scale x vote, as roboocc-geo's soft prior) made the vote's own
cross-entropy high (0.77 on a gt val scene at scale 4, against 0.15 for the log), and training
then traded accuracy for calibration (docs/results-mini.md, "aligned" designs).

Streaming (`step`) runs the same modules one step at a time with world_model.StreamState, as
RoboOccWorld.step does: the runtime's blueprint.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
import torch.nn as nn

from .config import WorldModelConfig
from .hsta import CausalConv3d
from .ccsa import CausalStateAttention
from .world_model import Middle, Stack, StreamState, channels_first, channels_last


@dataclass
class AlignedConfig:
    """The aligned world model's own numbers (the layers' are WorldModelConfig's)."""

    num_classes: int = 13  # K: the standard table + person (the people track's)
    grid: tuple = (60, 60, 36)
    pool: int = 2  # BEV cell = pool x pool voxels (the paper's 30 x 30 token grid)
    history: int = 16  # frames in the vote
    empty_scale: float = 0.8  # the vote's empty weight in the prior (history-vote's rule)
    prior_eps: float = 0.01  # the prior is log(vote + prior_eps)
    prior_scale_init: float = 2.0
    # Per-voxel fusion of the world model's decoded logits with the vote's log prior: a 1x1x1
    # MLP [decoded (K), prior (K)] -> fusion_hidden -> K, added to the logits (0 = none). The
    # decoded logits alone are a 2 x 2-cell column decoded by one linear: where the vote is
    # confident they blur it; the MLP can learn when to trust which.
    fusion_hidden: int = 0
    # The prior over the known mass: log(vote * w / m + prior_eps), m = the vote's class mass
    # (the share of history frames that knew the voxel); the fusion MLP then also sees m. Off:
    # log(vote * w + prior_eps), whose strength falls with m, so a voxel one frame of 16 saw
    # is a weak prior the decoded logits override (design B lost 7.5 mIoU to history-vote on
    # the voxels the vote knows, view track).
    prior_known: bool = False
    # Voxel context in the fusion (design D): after fuse_in, per dilation d a separable block
    # h = ReLU(h + pointwise(depthwise_3x3x3,d(h))) at full resolution (the geometry head's
    # block), its pointwise zero-initialised (the block starts as the identity). () = none.
    fusion_dilations: tuple = ()
    # The world model's residual (decoded + fusion) gated by what no history frame knew:
    # logits = s prior + (1 - m)^gate_power (decoded + fusion), m the vote's class mass clamped
    # to [0, 1]; 0 = no gate (the residual everywhere, designs A-F). Where every frame of the
    # history saw the voxel the vote decides; where none did the world model does; between,
    # the residual fades. Design C lost class detail where the vote is right (the voxels at
    # class boundaries, high m and split classes): the gate keeps it there.
    gate_power: float = 0.0

    def __post_init__(self) -> None:
        self.grid = tuple(self.grid)
        self.fusion_dilations = tuple(int(d) for d in self.fusion_dilations)
        if self.fusion_dilations and self.fusion_hidden <= 0:
            raise ValueError("aligned: fusion_dilations need fusion_hidden > 0")
        if any(not 1 <= d <= 8 for d in self.fusion_dilations):
            raise ValueError("aligned: fusion dilations must be 1..8")
        if self.grid[0] % self.pool or self.grid[1] % self.pool:
            raise ValueError("aligned: grid x, y must be multiples of pool")
        if not 1 <= self.history <= 64:
            raise ValueError(f"aligned: history must be 1..64 frames, got {self.history}")
        if not 0.0 < self.prior_eps <= 1.0:
            raise ValueError(f"aligned: prior_eps must be in (0, 1], got {self.prior_eps}")
        if not 0.0 <= self.gate_power <= 8.0:
            raise ValueError(f"aligned: gate_power must be in [0, 8], got {self.gate_power}")
        if not 2 <= self.num_classes <= 32:
            raise ValueError(f"aligned: {self.num_classes} classes, expected 2..32")

    @property
    def codes(self) -> int:
        return self.num_classes + 2  # classes, unknown, outside

    @property
    def in_features(self) -> int:
        return 2 * self.codes * self.grid[2]

    @property
    def out_features(self) -> int:
        return self.pool * self.pool * self.grid[2] * self.num_classes

    @property
    def fusion_in(self) -> int:
        return 2 * self.num_classes + (1 if self.prior_known else 0)

    @property
    def cells(self) -> tuple:
        return self.grid[0] // self.pool, self.grid[1] // self.pool


def unpool_cells(u: torch.Tensor, acfg: AlignedConfig) -> torch.Tensor:
    """Cell outputs (..., X', Y', pool * pool * Z * K), entry ((px * pool + py) * Z + z) * K + c
    the logit of class c at voxel (x' pool + px, y' pool + py, z) -> (..., K, X, Y, Z)."""
    p, nz, k = acfg.pool, acfg.grid[2], acfg.num_classes
    *lead, nx, ny, _ = u.shape
    u = u.reshape(*lead, nx, ny, p, p, nz, k)
    n = len(lead)
    # (..., X', p, Y', p, Z, K) -> (..., K, X, Y, Z)
    u = u.permute(*range(n), n + 5, n, n + 2, n + 1, n + 3, n + 4)
    return u.reshape(*lead, k, nx * p, ny * p, nz)


def known_mass(vote: torch.Tensor) -> torch.Tensor:
    """vote (..., K, X, Y, Z) -> its class mass m (..., 1, X, Y, Z): the share of the history's
    frames that knew the voxel."""
    return vote.sum(-4, keepdim=True)


def residual_gate(known: torch.Tensor, power: float) -> torch.Tensor:
    """m (..., 1, X, Y, Z) -> the residual's gate (1 - clamp(m, 0, 1))^power."""
    return (1.0 - known.clamp(0.0, 1.0)) ** power


def log_prior(vote: torch.Tensor, acfg: AlignedConfig) -> torch.Tensor:
    """vote (..., K, X, Y, Z) class histogram -> the prior term: log of the vote, its empty
    share scaled, [over its class mass m (prior_known; m = 0: the vote itself, 0),] plus
    prior_eps."""
    scale = torch.ones(acfg.num_classes, dtype=vote.dtype, device=vote.device)
    scale[0] = acfg.empty_scale
    p = vote * scale.view(-1, 1, 1, 1)
    if acfg.prior_known:
        m = known_mass(vote)
        p = p / torch.where(m > 0, m, torch.ones_like(m))
    return torch.log(p + acfg.prior_eps)


class AlignedWorld(nn.Module):
    def __init__(self, wcfg: WorldModelConfig, acfg: AlignedConfig):
        super().__init__()
        self.cfg, self.acfg = wcfg, acfg
        self.embed = nn.Linear(acfg.in_features, wcfg.dim)
        self.encoder = Stack(wcfg, wcfg.enc_layers, temporal_first=False)
        self.middle = Middle(wcfg)
        self.decoder = Stack(wcfg, wcfg.dec_layers, temporal_first=True)
        self.norm = nn.LayerNorm(wcfg.dim, eps=wcfg.norm_eps)
        self.unpool = nn.Linear(wcfg.dim, acfg.out_features)
        self.prior_scale = nn.Parameter(torch.tensor(float(acfg.prior_scale_init)))
        if acfg.fusion_hidden > 0:
            from .geo import Pointwise
            self.fuse_in = Pointwise(acfg.fusion_in, acfg.fusion_hidden)
            h = acfg.fusion_hidden
            self.fuse_convs = nn.ModuleList(
                nn.Conv3d(h, h, 3, padding=d, dilation=d, groups=h, bias=False)
                for d in acfg.fusion_dilations)
            self.fuse_points = nn.ModuleList(Pointwise(h, h) for _ in acfg.fusion_dilations)
            self.fuse_out = Pointwise(acfg.fusion_hidden, acfg.num_classes)
        for name, m in self.named_modules():
            if isinstance(m, (CausalConv3d, CausalStateAttention)):
                m.state_key = name
        self.initialize_weights()

    def initialize_weights(self) -> None:
        from .ccsa import CCSA
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)
            if isinstance(m, CCSA):  # adaLN-Zero, as in RoboOccWorld
                nn.init.zeros_(m.modulation.weight)
                nn.init.zeros_(m.modulation.bias)
        nn.init.zeros_(self.unpool.weight)  # untrained: the history vote
        nn.init.zeros_(self.unpool.bias)
        if self.acfg.fusion_hidden > 0:
            nn.init.normal_(self.fuse_in.weight, std=(2.0 / self.fuse_in.weight.shape[1]) ** 0.5)
            nn.init.zeros_(self.fuse_in.bias)
            for c in self.fuse_convs:
                nn.init.normal_(c.weight, std=(2.0 / 27) ** 0.5 * 0.5)
            for pt in self.fuse_points:  # a block starts as the identity
                nn.init.zeros_(pt.weight)
                nn.init.zeros_(pt.bias)
            nn.init.zeros_(self.fuse_out.weight)  # untrained: adds nothing
            nn.init.zeros_(self.fuse_out.bias)

    # -- pieces ---------------------------------------------------------------------------------

    def embed_cells(self, pooled: torch.Tensor) -> torch.Tensor:
        """pooled (..., 2 (K + 2), X', Y', Z) in [0, 1] -> (..., X', Y', C)."""
        *lead, c, nx, ny, nz = pooled.shape
        x = pooled.permute(*range(len(lead)), len(lead) + 1, len(lead) + 2, len(lead), len(lead) + 3)
        return self.embed(x.reshape(*lead, nx, ny, c * nz))

    def decode(self, h: torch.Tensor) -> torch.Tensor:
        """h (..., X', Y', C) -> full-resolution logits (..., K, X, Y, Z)."""
        return unpool_cells(self.unpool(self.norm(h)), self.acfg)

    def combine(self, decoded: torch.Tensor, prior: torch.Tensor,
                known: Optional[torch.Tensor] = None) -> torch.Tensor:
        """decoded, prior (..., K, X, Y, Z), known (..., 1, X, Y, Z) (the vote's class mass m)
        -> the logits: s prior + g (decoded [+ fusion of decoded, prior (and m)]), g = (1 -
        m)^gate_power (1 without a gate)."""
        gated = self.acfg.gate_power > 0
        resid = decoded if gated else decoded + self.prior_scale * prior  # C's order of sums
        if self.acfg.fusion_hidden > 0:
            lead = decoded.shape[:-4]
            parts = [decoded, prior] + ([known] if self.acfg.prior_known else [])
            x = torch.cat(parts, -4).reshape((-1, self.acfg.fusion_in) + decoded.shape[-3:])
            h = torch.relu(self.fuse_in(x))
            for conv, pt in zip(self.fuse_convs, self.fuse_points):
                h = torch.relu(h + pt(conv(h)))
            f = self.fuse_out(h)
            resid = resid + f.reshape(lead + f.shape[1:])
        if not gated:
            return resid
        return self.prior_scale * prior + residual_gate(known, self.acfg.gate_power) * resid

    def known(self, vote: torch.Tensor) -> torch.Tensor:
        return known_mass(vote)

    def prior(self, vote: torch.Tensor) -> torch.Tensor:
        return log_prior(vote, self.acfg)

    # -- teacher-forced / training path ---------------------------------------------------------

    def forward(self, pooled: torch.Tensor, vote: torch.Tensor, poses: torch.Tensor,
                world: bool = True, steps: Optional[list] = None) -> torch.Tensor:
        """pooled (B, T, 2 (K + 2), X', Y', Z), vote (B, T', K, X, Y, Z), poses (B, T, 18)
        -> logits (B, T', K, X, Y, Z) of the T' = T steps, or of `steps` only (indices into
        0..T-1, increasing; vote then holds those steps only: training decodes a subset, the
        world model still runs every step). world=False: the ablation (the world model's
        output removed: the vote through the same prior)."""
        prior = self.prior(vote)
        if not world:
            return self.prior_scale * prior
        x = channels_first(self.embed_cells(pooled))  # (B, C, T, X', Y')
        x = self.encoder(x, poses)
        x = self.middle(x)
        x = self.decoder(x, poses)
        h = channels_last(x)  # (B, T, X', Y', C)
        if steps is not None:
            h = h[:, steps]
        return self.combine(self.decode(h), prior, self.known(vote))

    # -- streaming path -------------------------------------------------------------------------

    def init_state(self, batch: int = 1) -> StreamState:
        p = self.unpool.weight
        state = StreamState()
        for m in self.modules():
            if isinstance(m, CausalConv3d) and m.time_pad > 0:
                state.cache[m.state_key] = m.init_state(batch, self.acfg.cells, p.device, p.dtype)
            elif isinstance(m, CausalStateAttention):
                state.cache[m.state_key] = m.init_state(batch, self.acfg.cells, p.device, p.dtype)
        return state

    def step(self, state: Optional[StreamState], pooled: torch.Tensor, vote: torch.Tensor,
             pose: torch.Tensor) -> torch.Tensor:
        """One step: pooled (B, 2 (K + 2), X', Y', Z), vote (B, K, X, Y, Z), pose (B, 18)
        -> logits (B, K, X, Y, Z); `state` advances in place (None: the ablation)."""
        if self.training:
            raise RuntimeError("step() needs eval mode")
        prior = self.prior(vote)
        if state is None:
            return self.prior_scale * prior
        x = self.embed_cells(pooled).permute(0, 3, 1, 2)  # (B, C, X', Y')
        x = self.encoder.step(x, pose, state.cache)
        x = self.middle.step(x)
        x = self.decoder.step(x, pose, state.cache)
        state.frame += 1
        return self.combine(self.decode(x.permute(0, 2, 3, 1)), prior, self.known(vote))
