"""Configuration of the RoboOccWorld reference model: tokenizer, world model, presets, variants.

A config is a plain dataclass passed whole to the module that uses it; every number the C++
runtime needs to rebuild the graph lives here (the exporter writes `to_dict()` into the model
file), so trainer and runtime cannot disagree.

Presets are one-line factories in `PRESETS`; variants (the paper's ablations and the
OccWorld-style baseline) are a field of WorldModelConfig, set with `with_variant`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable, Dict, Optional, Tuple

# World model variants. The 2 x 2 ablation grid of paper Table 4:
#   spatio-temporal block:  HSTA (causal 3D convs)  or per-frame spatial aggregation (2D)
#   temporal block:         CCSA (pose-conditioned) or plain causal temporal self-attention
VARIANTS: Dict[str, Tuple[bool, bool]] = {
    # name:        (uses HSTA, uses CCSA)
    "roboocc": (True, True),     # the paper's model
    "ccsa-only": (False, True),  # Table 4 row "CCSA only"
    "hsta-only": (True, False),  # Table 4 row "HSTA only"
    "occworld": (False, False),  # OccWorld-style baseline = Table 4 row "- -"
}

POSE_ENCODING = "rel_cam_grid_9d_x2"  # see pose.py
POSE_DIM = 18


@dataclass
class TokenizerConfig:
    """Stage 1, the occupancy scene tokenizer (VQ-VAE).

    The paper fixes the grid, the 2x downsampling and the 512 x 64 codebook; widths and depths
    are the project's choice (OccWorld-like for `paper`, narrower for `small`).
    """

    grid: Tuple[int, int, int] = (60, 60, 36)  # (X, Y, Z), Z = height
    num_classes: int = 12  # 0 empty + 11 semantic; the decoder predicts only these
    unknown_label: int = 255  # input label mapped to the extra "unknown" input embedding
    class_embed_dim: int = 8  # D: per-voxel class embedding, folded with height into channels
    decoder_voxel_dim: int = 8  # D': per-voxel feature the decoder emits before the classifier
    channels: Tuple[int, int] = (128, 256)  # conv widths at full (60x60) and half (30x30) res
    num_res_blocks: int = 2  # residual blocks per resolution, encoder and decoder alike
    num_groups: int = 8  # GroupNorm groups (per-sample statistics: batch-independent)
    codebook_size: int = 512
    code_dim: int = 64
    commitment_beta: float = 0.25  # VQ-VAE commitment weight
    usage_decay: float = 0.99  # EMA decay of the per-code usage counter
    dead_code_threshold: float = 0.03  # EMA assignments per batch below which a code is dead

    @property
    def num_input_embeddings(self) -> int:
        return self.num_classes + 1  # + "unknown"


@dataclass
class WorldModelConfig:
    """Stage 2, the world model over token embeddings O_Z (B, C, T, 30, 30)."""

    variant: str = "roboocc"
    codebook_size: int = 512  # output classes of the head = tokenizer codes
    code_dim: int = 64  # width of the (frozen) codebook vectors fed in
    dim: int = 64  # C: width of the stream; the paper's O_Z has the codebook's 64 channels
    enc_layers: int = 6
    mid_blocks: int = 2
    dec_layers: int = 6
    num_heads: int = 4
    ffn_dim: int = 256
    pose_dim: int = POSE_DIM
    pose_hidden: int = 64  # width of the pose tokens T_P
    pose_encoding: str = POSE_ENCODING
    long_kernel: Tuple[int, int, int] = (7, 1, 1)  # (t, x, y) of both long-term convs
    short_kernels: Tuple[Tuple[int, int, int], Tuple[int, int, int]] = ((3, 7, 7), (3, 3, 3))
    attn_window: int = 16  # frames a query attends to (itself included); bounds the KV cache
    temporal_bias: str = "alibi"  # "alibi" (causal, shift-invariant) or "none"
    mid_groups: int = 8  # GroupNorm groups of the middle ResNet blocks
    norm_eps: float = 1e-6

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; expected one of {list(VARIANTS)}")
        if self.dim % self.num_heads:
            raise ValueError("dim must be divisible by num_heads")
        if self.temporal_bias not in ("alibi", "none"):
            raise ValueError(f"unknown temporal_bias {self.temporal_bias!r}")
        if self.attn_window < 1:
            raise ValueError("attn_window must be >= 1")
        self.long_kernel = tuple(self.long_kernel)
        self.short_kernels = tuple(tuple(k) for k in self.short_kernels)

    @property
    def uses_hsta(self) -> bool:
        return VARIANTS[self.variant][0]

    @property
    def uses_ccsa(self) -> bool:
        return VARIANTS[self.variant][1]

    @property
    def uses_pose(self) -> bool:
        return self.uses_ccsa


GEO_NUM_CODES = 14  # warp codes: 0..11 the source class, 12 unknown source, 13 outside the grid


@dataclass
class GeoHeadConfig:
    """The geometry-grounded head of variant roboocc-geo (occwm.model.geo, docs/model.md).
    `token_input`: the token model's forecast (argmax class of its decoded tokens) is an input."""

    embed_dim: int = 8
    hidden: int = 16
    dilations: Tuple[int, ...] = (1, 2, 4)  # one residual block per entry
    kernel: int = 3
    # "separable": depthwise k^3 conv (dilated) -> pointwise C x C; "dense": a full k^3 conv.
    block: str = "separable"
    token_input: bool = False
    prior_scale_init: float = 4.0
    # The warp's source frames: the last `history` frames seen (1 = the last frame only).
    history: int = 1
    # The prior added to the logits: "nearest", one-hot of the pose-warp class of the last frame;
    # "soft", the trilinear class histogram fused over the history, its empty share scaled by
    # `empty_scale`.
    prior: str = "nearest"
    empty_scale: float = 1.0
    # Where the head's logits decide: "all" voxels, or only "unknown" ones (no known source in
    # the history: the prior alone decides the others).
    head_region: str = "all"
    # A rollout feeds its own forecasts back as the next step's last frame (True), or fuses the
    # observed frames only, warped to each pose (False).
    rollout_feedback: bool = True

    def __post_init__(self) -> None:
        self.dilations = tuple(self.dilations)
        if self.block not in ("separable", "dense"):
            raise ValueError(f"unknown geo head block {self.block!r}")
        if not 1 <= self.history <= 64:
            raise ValueError(f"geo head history must be 1..64 frames, got {self.history}")
        if self.prior not in ("nearest", "soft"):
            raise ValueError(f"unknown geo head prior {self.prior!r}")
        if self.head_region not in ("all", "unknown"):
            raise ValueError(f"unknown geo head region {self.head_region!r}")
        if not 0.0 < self.empty_scale <= 1.0:
            raise ValueError(f"geo head empty_scale must be in (0, 1], got {self.empty_scale}")
        if self.prior == "nearest" and self.empty_scale != 1.0:
            raise ValueError("geo head empty_scale applies to the soft prior only")
        if self.rollout_feedback and self.history != 1:
            raise ValueError("geo head rollout_feedback needs history 1 (a history head's rollout "
                             "fuses the observed frames)")

    @property
    def in_channels(self) -> int:
        return self.embed_dim * (2 if self.token_input else 1) + GEO_NUM_CODES + 3


@dataclass
class ModelConfig:
    """Both stages together; this is what a preset returns and what the model file records."""

    name: str = "paper"
    tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)
    world_model: WorldModelConfig = field(default_factory=WorldModelConfig)
    geo_head: Optional[GeoHeadConfig] = None  # roboocc-geo: the geometry-grounded head

    @property
    def variant(self) -> str:
        """The model's variant name: the world model's, with "-geo" when it has a geometry head."""
        return self.world_model.variant + ("-geo" if self.geo_head is not None else "")

    def __post_init__(self) -> None:
        t, w = self.tokenizer, self.world_model
        if (t.codebook_size, t.code_dim) != (w.codebook_size, w.code_dim):
            raise ValueError("world model codebook shape must match the tokenizer's")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if self.geo_head is None:
            del d["geo_head"]  # the paper variants' configs stay exactly as before
        return d

    @staticmethod
    def from_dict(d: dict) -> "ModelConfig":
        return ModelConfig(
            name=d["name"],
            tokenizer=TokenizerConfig(**_tuples(d["tokenizer"])),
            world_model=WorldModelConfig(**_tuples(d["world_model"])),
            geo_head=GeoHeadConfig(**_tuples(d["geo_head"])) if d.get("geo_head") else None,
        )


def config_from_dict(cls, d: dict):
    """A config dataclass from its JSON form (lists back to the tuples the dataclasses want)."""
    return cls(**_tuples(d))


def _tuples(d: dict) -> dict:
    # JSON round trips turn tuples into lists; the dataclasses want tuples back.
    return {k: tuple(_tuples_any(x) for x in v) if isinstance(v, list) else v for k, v in d.items()}


def _tuples_any(x):
    return tuple(x) if isinstance(x, list) else x


def with_variant(cfg: ModelConfig, variant: str) -> ModelConfig:
    """The same preset with another world-model variant (tokenizer unchanged)."""
    return dataclasses.replace(cfg, world_model=dataclasses.replace(cfg.world_model, variant=variant))


# The paper: 6 + 2 + 6 layers, C = 64 (the codebook width; the paper's O_Z keeps it), codebook
# 512 x 64. Heads, FFN width and tokenizer widths are not in the paper: OccWorld-like choices.
# `small`: sized for the whole two-stage training on the `mini` benchmark in about 90 minutes on
# two CPU cores (see docs/model.md for the measurement behind it).
PRESETS: Dict[str, Callable[[], ModelConfig]] = {
    "paper": lambda: ModelConfig("paper", TokenizerConfig(), WorldModelConfig()),
    "small": lambda: ModelConfig(
        "small",
        TokenizerConfig(class_embed_dim=4, decoder_voxel_dim=4, channels=(32, 64), num_res_blocks=1),
        WorldModelConfig(dim=32, enc_layers=2, mid_blocks=2, dec_layers=2, num_heads=2, ffn_dim=64,
                         pose_hidden=32),
    ),
}


def get_config(preset: str = "paper", variant: str = "roboocc") -> ModelConfig:
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; expected one of {list(PRESETS)}")
    return with_variant(PRESETS[preset](), variant)
