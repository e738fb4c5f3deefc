"""RoboOccWorld reference model: tokenizer (VQ-VAE), world model (HSTA + CCSA), losses, poses.

See docs/model.md for the decisions taken where the paper is silent.
"""
from .config import (PRESETS, VARIANTS, ModelConfig, TokenizerConfig, WorldModelConfig,
                     get_config, with_variant)
from .pose import POSE_DIM, POSE_ENCODING, encode_pose, sequence_poses
from .quantizer import VectorQuantizer
from .tokenizer import OccTokenizer
from .world_model import RoboOccWorld, StreamState

__all__ = [
    "PRESETS", "VARIANTS", "ModelConfig", "TokenizerConfig", "WorldModelConfig", "get_config",
    "with_variant", "POSE_DIM", "POSE_ENCODING", "encode_pose", "sequence_poses",
    "VectorQuantizer", "OccTokenizer", "RoboOccWorld", "StreamState",
]
