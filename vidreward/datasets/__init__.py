"""Source adapters, video decoding, and the frame-shard reader/writer."""

from vidreward.datasets.shards import FrameShards

__all__ = ["FrameShards"]
